"""The reproduction report's later sections: secondary control, 6-DG, eigenvalues, base,
the variant, the paper's errata (see :mod:`mgsim.analysis.sections`)."""

from __future__ import annotations

from mgsim.analysis import report as rp
from mgsim.analysis.changes import BOUND, verdict
from mgsim.analysis.paper_notes import INCONSISTENCIES
from mgsim.analysis.sections import default_of
from mgsim.analysis.study import BD, Study, by_a


def secondary(st: Study) -> str:
    """Section 3: secondary control (section IV-A)."""
    sec, lines = st.sec, st.lines
    return f"""## 3. Secondary control (section IV-A)

Slack: {sec.slack} (largest P_max, as the paper says). Utilization K_u = ΣP_L / ΣP_max =
1.62/2.7 = 0.6 before and 1.72/2.7 = {1.72 / 2.7:.5f} after the step.

{rp.secondary_table(sec)}

The printed angles cannot come from a DC power flow: before the step the injections are
+0.03, −0.03, 0 pu, so with the slack angle at 0 the flows into bus 3 must cancel,
b31 δ1 + b23 δ2 = 0, which forces δ1 and δ2 to opposite signs for any positive line
susceptances; the paper prints both positive and a non-zero slack angle (0.0002 rad). After
the step the largest printed angle is the slack's (0.06 rad). Their size (1e-2 rad) would need
lines ~100 times larger in pu than Table I's in any base where the filter carries ~1 pu.

DC line model (`secondary.power_flow.line_model`): the angles halve with b = 1/x (the lines
have r ≈ x, so b = x/(r²+x²) ≈ 1/(2x)); what it does to the final sharing error
(the DC power flow ignores losses, the slack takes them):

{rp.record_table(lines)}
"""


def six_dg(st: Study) -> str:
    """Section 4: the 6-DG case (section IV-B), with DG6 an inverter stand-in and with DG6
    the genset."""
    six = st.six
    return f"""## 4. The 6-DG case (section IV-B)

The first three rows have DG6 an inverter stand-in (`six_dg_inverter.yaml`), the last two the
paper's system, DG6 a synchronous-generator genset with its governor, exciter and stabilizer
(`six_dg.yaml`; peaks between samples are not computed with a genset, nan).

{rp.record_table([r for r, _ in six])}

![secondary control of the 6-DG case, like Fig 8](figures/fig8_six_dg.png)

![6-DG case with the inverter stand-in, like Fig 9](figures/fig9_six_dg.png)

{_genset_text(st)}
Loads 3-6 and the filters of DG4-DG6 are not in the paper (flagged in `six_dg.yaml`), nor
are the genset's data.
"""


def _genset_text(st: Study) -> str:
    """What the genset changes, from the runs with it (nothing if they failed)."""
    runs = [r for r, res in st.six_genset if res is not None]
    if not runs:
        return "The runs with the genset failed: " + "; ".join(
            str(r.error) for r, _ in st.six_genset
        )
    g, stand_in = runs[0], st.six_records[0]
    e = g.extra
    return f"""![6-DG case with the genset, like Fig 9](figures/fig9_six_dg_genset.png)

Fig 9(a) of the paper shows the system frequency with DG6 a synchronous generator. With the
genset (mgsim defaults) the rotor swings at {e["swing_hz"]:.3g} Hz with damping ratio
{e["swing_zeta"]:.3f} (the mode `mgsim eig` finds led by the rotor angle and speed), its speed
between {e["rotor_f_min"]:.4f} and {e["rotor_f_max"]:.4f} Hz; the buses' PLLs read
{e["bus_f_min"]:.4f} to {e["bus_f_max"]:.4f} Hz. The inverters hold their voltages in one dq
frame at 60 Hz, so the buses' frequency moves only in the phase transients: the machine swings
against an inverter-held network, not with a system frequency that load changes drag down.
Against the stand-in the genset changes the peak line current from
{stand_in.peak_line:.4f} to {g.peak_line:.4f} pu and the peak |v - v*| from
{stand_in.peak_v_dev:.4f} to {g.peak_v_dev:.4f} pu; the sharing error at the end is
{g.sharing_error:.4f} pu (stand-in {stand_in.sharing_error:.4f} pu).
"""


def eigenvalues(st: Study) -> str:
    """Section 5: what a_ij moves in the sampled loop's spectrum."""
    eig_default, ki = st.eig_default, st.ki
    slow0 = rp.slow_real_parts(eig_default[0][1])
    slow1 = rp.slow_real_parts(eig_default[-1][1])
    common = [rp.slow_real_parts(sp)[2] for _, sp in eig_default]
    common_change = (max(common) - min(common)) / abs(min(common))
    return f"""## 5. Eigenvalues: what a_ij moves

Sampled closed loop of three_dg (mgsim defaults) over a_ij; `mgsim eig scenarios/three_dg.yaml
--aij 0:1:0.1` draws the same loci. a_ij moves the slow pairs (modes 1-2: {slow0[0]:.3g}/s and
{slow0[1]:.3g}/s at a_ij = 0, {slow1[0]:.3g}/s and {slow1[1]:.3g}/s at a_ij = 1), with which the
line currents settle (Fig 5(c)), and leaves mode 3 at {common[0]:.3g}/s (it changes by
{100 * common_change:.2g} % over a_ij), with which the bus-voltage sag recovers (Fig 5(a)). The
slow modes scale with K_i, not with K_v: the slowest Re s is
{", ".join(f"{s_:.3g}/s at K_i = {k:g}" for k, s_ in ki)} (a_ij = 0.7): they are what sampling
leaves of the designed −K_i = −25/s current-error modes (docs/controllers.md follows them to
−25/s as T_s shrinks). The designed voltage-error modes −K_v (1 + a_ij λ(Lap)) (−250/s to
−1000/s) have no counterpart that a_ij moves in the sampled loop (table of every mode below).

{rp.slow_modes_table(eig_default)}

Every mode of the same loop at a_ij = 0 and 1 (a complex pair once, f = Im s / 2 pi):

{rp.moved_modes_table(eig_default[0], eig_default[-1])}

![eigenvalue loci over a_ij](figures/eig_aij.png)
"""


def per_unit_base(st: Study) -> str:
    """Section 6: how the headline numbers move with the per-unit base."""
    bases = st.bases
    sag_ratio = [default_of(b).peak_v_dev / float(str(b["sag_bound"])) for b in bases]
    return f"""## 6. The per-unit base

Loads and P_max are in pu, so a larger S_base (or a lower voltage) means larger currents in SI
through the same filters and lines: the lines and filters grow in pu (Z_base = V_LL²/S_base).
Two mechanisms follow. (1) The same pu load step discharges the same 20 uF capacitor more: the
sag scale Δi/(C_f K_v) in pu is Δi I_base/(C_f K_v V_base) ∝ S_base/V_LL², and the default
reading's sag follows it roughly (sag / Δi/(C_f K_v) = {min(sag_ratio):.2f} to
{max(sag_ratio):.2f} over the bases below). (2) A given pu voltage mismatch between buses
drives a line current ∝ 1/abs(z) in pu, so in small bases (tiny lines) a small sag still means a
large line current. The final flows are set by the pu power references and do not depend on the
base, so the variant's peak line current (which is its final flow) does not move. No base
brings the printed design near Table III (0.47 pu / 0.008 pu at a_ij = 0.7): its smallest
peak line current here is {min(default_of(b).peak_line for b in bases):.2f} pu. Cells: peak
line / peak abs(v - v*) [pu]:

{rp.base_table(bases)}
"""


def variant(st: Study) -> str:
    """Section 7: the two-sample variant, against a stated bound."""
    pi, d07, v07 = st.pi, by_a(st.default, 0.7), by_a(st.variant, 0.7)
    bd = st.sweeps[BD]
    six_default, _, six_var = st.six_records
    eig_variant, nyq_bd, nyq_var = st.eig_variant, st.nyq_bd, st.nyq_var
    bound, meets = BOUND, verdict
    return f"""## 7. Beyond the paper: a variant of the paper's d i*/dt

**Two-sample d i*/dt** (NOT from the paper): eq (17) with d i*/dt ≈ (i*_k − i*_(k−2)) / (2 T_s),
the controller storing the last two i*. Like the backward difference it feeds a step of i* (the
load current, the line currents) to the inverter at once, half in each of the two samples after
it; unlike it, it has a zero at the Nyquist frequency, which removes the high-gain path through
the stiff lines that makes backward difference diverge on six_dg. Everything else is Table I.

It is the scenario option `controller.di_ref_dt: two_sample_difference` (docs/controllers.md);
`scenarios/three_dg_variant.yaml` is three_dg.yaml with it set. mgsim's default stays
`analytic`, the paper's law as written. `mgsim eig scenarios/three_dg_variant.yaml` reproduces
the three_dg margins below and `mgsim run scenarios/three_dg_variant.yaml` its numbers; on any
scenario, `mgsim run SCENARIO --set controller.di_ref_dt=two_sample_difference` (and `mgsim eig`
with the same `--set`) gives the variant, e.g. the six_dg rows.

Stated bound: after the load step the line currents stay within {bound[0]} pu of their final
flow and abs(v - v*) ≤ {bound[1]} pu, at the samples and between them. Side by side
(a_ij = 0.7):

{rp.record_table([pi, d07, by_a(bd, 0.7), v07, six_default, six_var])}

Against the bound: the variant {meets(v07)} on three_dg and {meets(six_var)} on six_dg; the
PI {meets(pi)} (abs(v - v*) {pi.peak_v_dev:.4f} pu,
{pi.peak_v_dev_between:.4f} pu between samples), the printed design (mgsim defaults)
{meets(d07)} on three_dg and {meets(six_default)} on six_dg, and backward difference
{meets(by_a(bd, 0.7))} on three_dg and diverges on six_dg.

Margins from `mgsim eig`: three_dg variant max abs(lambda) = {v07.radius:.8f} (slowest
{v07.slowest:.3g}/s), six_dg {six_var.radius:.8f} (slowest {six_var.slowest:.3g}/s). The slowest
modes are the sampled remnants of K_i = 25/s, which no d i*/dt choice changes (table below).
The fast side is what the variant fixes: the largest abs(lambda) among the modes with
Re lambda < 0 (near the Nyquist frequency) on six_dg is {nyq_bd:.4f} with backward difference
(unstable) and {nyq_var:.4f} with the variant.

{rp.slow_modes_table(eig_variant)}
"""


def errata(st: Study) -> str:
    """Section 8: typos and inconsistencies in the paper."""
    del st
    return f"""## 8. Typos and inconsistencies in the paper

{INCONSISTENCIES}
"""
