"""The paper's experiments and the open choices, each a function returning plain records.

Every experiment runs shipped scenarios (``scenarios/``) with field overrides; nothing is
fitted to the paper's numbers. ``horizon`` [s] shortens every run (tests); ``None`` keeps the
scenario's own horizon (the report).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgsim.analysis.cases import SCENARIOS, TWO_SAMPLE, Case, Record, build_case, run_case
from mgsim.analysis.eigen import Spectrum, spectrum
from mgsim.api import build_model, load_scenario
from mgsim.physics.per_unit import per_unit_base
from mgsim.results import Results
from mgsim.scenario.control import ConsensusFBL
from mgsim.scenario.loader import parse_override
from mgsim.secondary import SecondaryController

A_IJ = (0.0, 0.3, 0.5, 0.7, 0.9, 1.0)
"""Consensus weights of Table III (0 added: no consensus term)."""

PAPER_TABLE3 = {
    "pi": (0.68, 0.005),
    0.3: (0.67, 0.008),
    0.5: (0.56, 0.008),
    0.7: (0.47, 0.008),
    0.9: (0.46, 0.008),
    1.0: (0.46, 0.008),
}
"""Table III as printed: (max line current, max bus-voltage deviation) [pu]."""

PI = Case("PI (Table II, feed-forward 0.95)", "three_dg_pi.yaml")
PROPOSED = Case("proposed, mgsim defaults", "three_dg.yaml")
VARIANT = Case("variant: two-sample difference", "three_dg.yaml", (TWO_SAMPLE,))
"""The report's variant (section 7): ``controller.di_ref_dt: two_sample_difference``, the
scenario option that ``scenarios/three_dg_variant.yaml`` sets."""

READINGS: tuple[Case, ...] = (
    PROPOSED,
    Case(
        "as printed: sign +, a_ij absolute",
        "three_dg.yaml",
        ("controller.consensus_sign=plus", "controller.a_ij_scale=absolute"),
    ),
    Case("sign + (a_ij relative)", "three_dg.yaml", ("controller.consensus_sign=plus",)),
    Case("a_ij absolute (sign -)", "three_dg.yaml", ("controller.a_ij_scale=absolute",)),
    Case(
        "d i*/dt backward difference",
        "three_dg.yaml",
        ("controller.di_ref_dt=backward_difference",),
    ),
    Case("d i*/dt omitted", "three_dg.yaml", ("controller.di_ref_dt=omit",)),
    Case("continuous control (analytic)", "three_dg.yaml", ("simulation.control=continuous",)),
    Case(
        "continuous control, backward difference",
        "three_dg.yaml",
        ("simulation.control=continuous", "controller.di_ref_dt=backward_difference"),
    ),
    VARIANT,
    Case("ablation: line currents analytic", "three_dg.yaml", (), "split"),
)
"""Readings of the proposed controller swept over :data:`A_IJ` (the first is mgsim's default;
the 'variant' row is ``di_ref_dt: two_sample_difference``, the 'ablation' row an
analysis-local law, :mod:`mgsim.analysis.variant`)."""

PI_READINGS: tuple[Case, ...] = (
    PI,
    PI.with_overrides("controller.feedforward=1.0", label="PI, full feed-forward 1.0"),
    PI.with_overrides("controller.feedforward=0.0", label="PI, no feed-forward"),
    PI.with_overrides("simulation.control=continuous", label="PI, continuous control"),
)
"""The PI baseline and its open choices."""


def aij_sweep(case: Case, horizon: float | None = None) -> list[Record]:
    """One record per Table III weight, ``controller.a_ij`` overridden."""
    return [run_case(case.with_overrides(f"controller.a_ij={a}"), horizon)[0] for a in A_IJ]


def table3(horizon: float | None = None) -> dict[str, list[Record]]:
    """Table III for every reading: label -> records (PI readings: one record each)."""
    out: dict[str, list[Record]] = {c.label: [run_case(c, horizon)[0]] for c in PI_READINGS}
    for case in READINGS:
        out[case.label] = aij_sweep(case, horizon)
    return out


@dataclass(frozen=True)
class SecondaryRecord:
    """Section IV-A's secondary-control numbers, ours beside the paper's.

    ``line_model`` -> (P_G* before, P_G* after, delta before, delta after) [pu, rad].
    """

    p_before: tuple[float, ...]
    p_after: tuple[float, ...]
    delta: dict[str, tuple[tuple[float, ...], tuple[float, ...]]]
    slack: str
    paper_p_before: tuple[float, ...] = (0.54, 0.48, 0.60)
    paper_p_after: tuple[float, ...] = (0.58, 0.51, 0.64)
    paper_delta_before: tuple[float, ...] = (0.006, 0.08, 0.0002)
    paper_delta_after: tuple[float, ...] = (0.001, 0.008, 0.06)


def secondary_numbers() -> SecondaryRecord:
    """P_G* and delta* of three_dg before and after the step, for both DC line models."""
    delta = {}
    p_before = p_after = ()
    slack = ""
    for lm in ("susceptance", "reactance_only"):
        sc = load_scenario(
            SCENARIOS / "three_dg.yaml",
            overrides=(parse_override(f"secondary.power_flow.line_model={lm}"),),
        )
        ctl = SecondaryController(sc)
        before = ctl.update(0.0, np.array([0.51, 0.51, 0.60]))
        after = ctl.update(0.5, np.array([0.61, 0.51, 0.60]))
        delta[lm] = (tuple(before.delta.tolist()), tuple(after.delta.tolist()))
        p_before, p_after = tuple(before.P_ref.tolist()), tuple(after.P_ref.tolist())
        slack = sc.dgs[ctl.slack].id
    return SecondaryRecord(p_before, p_after, delta, slack)


def line_model_study(horizon: float | None = None) -> list[Record]:
    """Final sharing error with each DC line model (the variant, which settles)."""
    out = []
    for lm in ("susceptance", "reactance_only"):
        for base in (PROPOSED, Case("variant", "three_dg.yaml", (TWO_SAMPLE,))):
            case = base.with_overrides(
                f"secondary.power_flow.line_model={lm}", label=f"{base.label}, DC {lm}"
            )
            out.append(run_case(case, horizon)[0])
    return out


BASES = (
    ("10 kVA", "380 V"),
    ("5 kVA", "380 V"),
    ("20 kVA", "380 V"),
    ("100 kVA", "380 V"),
    ("10 kVA", "208 V"),
    ("10 kVA", "480 V"),
)
"""Per-unit bases of the base study (the first is the shipped one)."""


def base_study(horizon: float | None = None) -> list[dict[str, object]]:
    """Headline numbers of PI, the default reading and the variant for each base."""
    rows: list[dict[str, object]] = []
    for s, v in BASES:
        ov = (f"base.s_base={s}", f"base.v_ll_rms={v}")
        pu = per_unit_base(_si(s), _si(v), 60.0)
        recs = [
            run_case(Case(c.label, c.scenario, c.overrides + ov, c.variant), horizon)[0]
            for c in (PI, PROPOSED, Case("variant", "three_dg.yaml", (TWO_SAMPLE,)))
        ]
        rows.append(
            {
                "base": f"{s}, {v}",
                "sag_bound": sag_estimate("three_dg.yaml", ov).bound_pu,
                "i_base": pu.i_base,
                "z_base": pu.z_base,
                "line_z_pu": abs(0.151 + 1j * pu.omega * 0.42e-3) / pu.z_base,
                "filter_x_pu": pu.omega * 4.21e-3 / pu.z_base,
                "records": recs,
            }
        )
    return rows


def _si(text: str) -> float:
    number, unit = text.split()
    return float(number) * (1e3 if unit.startswith("k") else 1.0)


def six_dg(horizon: float | None = None) -> list[tuple[Record, Results | None]]:
    """The 6-DG case with DG6 an inverter stand-in (mgsim's defaults, backward difference,
    the variant), then with DG6 the genset (defaults, the variant)."""
    cases = (
        Case("6-DG stand-in, mgsim defaults", "six_dg_inverter.yaml"),
        Case(
            "6-DG stand-in, backward difference",
            "six_dg_inverter.yaml",
            ("controller.di_ref_dt=backward_difference",),
        ),
        Case("6-DG stand-in, variant", "six_dg_inverter.yaml", (TWO_SAMPLE,)),
        Case("6-DG with its genset, mgsim defaults", "six_dg.yaml"),
        Case("6-DG with its genset, variant", "six_dg.yaml", (TWO_SAMPLE,)),
    )
    return [run_case(c, horizon) for c in cases]


def eig_aij(case: Case, values: tuple[float, ...] = A_IJ) -> list[tuple[float, Spectrum]]:
    """Spectra of a case over a_ij values (for the loci figure and table)."""
    return [
        (a, spectrum(build_case(case.with_overrides(f"controller.a_ij={a}")), 0.0)) for a in values
    ]


def scenario_base() -> tuple[str, str]:
    """The shipped base (s_base [VA], v_ll_rms [V]) as text."""
    sc = build_model(load_scenario(SCENARIOS / "three_dg.yaml")).plant.pu
    return f"{sc.s_base / 1e3:g} kVA", f"{np.sqrt(1.5) * sc.v_base:.0f} V"


def nyquist_radius(case: Case) -> float:
    """Largest ``|lambda|`` among the modes with ``Re lambda < 0`` (near Nyquist) [-]."""
    modes = spectrum(build_case(case)).modes
    return max((abs(m.lam) for m in modes if m.lam.real < 0), default=0.0)


def stability_threshold(case: Case, lo: float, hi: float, tol: float = 1e-3) -> float:
    """The a_ij [-] at which a case's sampled loop turns unstable, by bisection in
    ``[lo, hi]`` (stable at ``lo``, unstable at ``hi``; nan if not so bracketed)."""

    def stable(a: float) -> bool:
        return spectrum(build_case(case.with_overrides(f"controller.a_ij={a}"))).stable

    if not stable(lo) or stable(hi):
        return float("nan")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return 0.5 * (lo + hi)


def ki_sweep(
    case: Case, values: tuple[float, ...] = (10.0, 25.0, 50.0)
) -> list[tuple[float, float]]:
    """``(K_i [1/s], slowest Re s [1/s])`` of a case's sampled loop over K_i."""
    return [
        (k, spectrum(build_case(case.with_overrides(f"controller.K_i={k}"))).slowest)
        for k in values
    ]


@dataclass(frozen=True)
class SagEstimate:
    """The designed (continuous) loop's answer to a load-current step that d i*/dt misses.

    With ``e_i`` jumping by ``di`` and decaying at ``K_i`` and ``e_v' = -K_v e_v + e_i/C_f``
    (a_ij = 0), ``|e_v|`` peaks at ``di/(C_f (K_v - K_i)) (exp(-K_i t*) - exp(-K_v t*))``,
    ``t* = ln(K_v/K_i)/(K_v - K_i)``; ``di/(C_f K_v)`` is the quasi-static bound. All [pu].
    """

    step_pu: float
    bound_pu: float
    peak_pu: float


def sag_estimate(scenario: str = "three_dg.yaml", overrides: tuple[str, ...] = ()) -> SagEstimate:
    """:class:`SagEstimate` for the first load step of a scenario (its bus's DG filter)."""
    from mgsim.scenario.events import LoadStep

    model = build_case(Case("sag", scenario, overrides))
    sc = model.scenario
    step = next(e for e in sc.events if isinstance(e, LoadStep))
    bus = next(k for k, b in enumerate(sc.buses) if b.id == step.bus)
    load = sc.buses[bus].load
    assert load is not None
    di = abs(step.P - load.P)  # [pu] at 1 pu voltage
    dg = next(k for k, d in enumerate(sc.dgs) if d.bus == step.bus)
    spec = sc.controller
    if not isinstance(spec, ConsensusFBL):
        raise ValueError("the sag estimate is for the consensus_fbl controller")
    K_v, K_i = float(spec.K_v), float(spec.K_i)
    pu = model.plant.pu
    scale = di * pu.i_base / (float(model.plant.C_f[dg]) * pu.v_base)  # [pu/s]
    t_star = np.log(K_v / K_i) / (K_v - K_i)
    peak = scale / (K_v - K_i) * (np.exp(-K_i * t_star) - np.exp(-K_v * t_star))
    return SagEstimate(di, scale / K_v, float(peak))
