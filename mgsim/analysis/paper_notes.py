"""The typos and inconsistencies found in the paper, with their corrections (report text).

Checked by hand against the equations and, where a number is involved, by mgsim (the
reproduction report prints those numbers beside this list). Equation numbers are the paper's;
"our copy" is the text in the project workspace, whose typesetting may add errors of its own
(marked "in our copy").
"""

ROWS: tuple[tuple[str, str, str], ...] = (
    (
        ("eq (4)"),
        ("`1/C_s (i_aq − i_lq − i_lq)`"),
        (
            "`1/C_f,i (i_aq − i_lq − i_Lq)`: the filter capacitance, and the "
            "second current is the load's"
        ),
    ),
    (
        ("eq (2), (16)"),
        ("dotted `i` inside the right-hand side; `L_f1` in (16) (in our copy)"),
        ("plain states; `L_f,i`"),
    ),
    (
        ("eq (5)"),
        ("`1/L_l,ii`"),
        ("`1/L_l,ij`"),
    ),
    (
        ("eq (7)"),
        ("second line `v_od,i* = V* sin δ*`"),
        ("`v_oq,i* = V* sin δ*`"),
    ),
    (
        ("eq (8)"),
        ("`di_l/dt = A_l i_l + e_vdq`"),
        (
            "`+ e_vdq / L_l,ij` (from (5)-(6)); as printed (8) and (11) are not "
            "dimensionally consistent: (11) bounds a voltage by `(r/L) i_B` [A/s]"
        ),
    ),
    (
        ("eq (9)-(10)"),
        ("`(1/2) iᵀ di/dt + (1/2) iᵀ di/dt`; bound `−(1/3)(r/L)‖i‖² + (3L/r)‖e‖²`"),
        (
            "`(1/2) iᵀ di/dt + (1/2) (di/dt)ᵀ i`; the bound is a valid (loose) "
            "Young's inequality for (8) as printed. With the corrected (8), "
            "`dH/dt ≤ −(r/L)‖i‖² + ‖i‖‖e‖/L`, which gives `‖i‖ ≤ ‖e‖/r`: (11) "
            "becomes `‖e_vdq,ij‖ ≤ r_l,ij i_lB,ij`. For Table I's L12 and a 1 pu "
            "bound (10 kVA, 380 V) that is 3.2 V = 0.0105 pu: the buses must "
            "agree to 1 % — why the line currents are so sensitive"
        ),
    ),
    (
        ("eq (13)-(14)"),
        ('`B_vod,i` defined, `B_od,i⁻¹` used; sum `Σ_j^n` with "n_i the total number of DGs"'),
        ("the same `B = 1/C_f,i`; the sum runs over the communication neighbours of i"),
    ),
    (
        ("eq (14)"),
        ("consensus term `+ Σ a_ij (e_i − e_j)`"),
        (
            "read as `−` (`consensus_sign: minus`): with `+` the term pushes the "
            "errors apart (difference modes at `−K_v + a λ(L)`), unstable once "
            "`a_ij λ_max(L) > K_v`; section 2 shows both"
        ),
    ),
    (
        ("eq (14), Table I"),
        ("a_ij ≤ 1 with K_v = 250 and no unit for a_ij"),
        (
            "as printed (1/s) the term is < 1 % of the feedback and cannot make "
            "Table III's spread; mgsim scales it by K_v by default "
            "(`a_ij_scale`); section 2 shows both"
        ),
    ),
    (
        ("eq (16)-(17)"),
        ("`f(e_iad)` contains `− i*_ad` (in our copy)"),
        (
            "`− d i*_ad/dt`; how a sampled controller gets it is not said "
            "(`di_ref_dt`: analytic, backward difference, omit; and mgsim's variant, "
            "two-sample difference, section 7)"
        ),
    ),
    (
        ("Table I"),
        ('`C_f1..3 = 20 uF`, description "Filter inductance"'),
        ('"Filter capacitance"'),
    ),
    (
        ("Table I"),
        ("K_vd = 250 (outer voltage loop), K_id = 25 (inner current loop)"),
        (
            "not a typo, but the inner loop is 10× slower than the outer one; "
            "with feedback linearization the loops decouple, so the load-step "
            "response is set by K_i = 25/s unless d i*/dt carries the step "
            "(section 2)"
        ),
    ),
    (
        ("Table I / text"),
        ("no per-unit base"),
        ("mgsim: 10 kVA, 380 V (flagged in the scenarios); section 6 shows what changes with it"),
    ),
    (
        ("section IV-A"),
        ("P_G* after the step 0.58, 0.51, 0.64 pu"),
        (
            "the paper's own rule gives K_u = 1.72/2.7 = 0.63704 and 0.5733, "
            "0.5096, 0.6370 pu (0.57, 0.51, 0.64 rounded)"
        ),
    ),
    (
        ("section IV-A"),
        ("angles before 0.006, 0.08, 0.0002 rad; after 0.001, 0.008, 0.06 rad"),
        (
            "a DC power flow with the slack (DG3) at 0 rad gives 2.1e-4, −2.1e-4,"
            " 0 before and −5.2e-4, −2.7e-4, 0 after (b = x/(r²+x²)); the printed"
            ' "before" set is impossible for any positive susceptances (section '
            "3) and the slack angle is not 0"
        ),
    ),
    (
        ("Table III / text"),
        (
            'text: "voltage increases by 0.3 %", "line current reduced as much as'
            ' 20 %"; conclusion "20 %"'
        ),
        (
            "Table III gives 0.005 → 0.008 pu (+0.003 pu, i.e. 0.3 % of 1 pu, but"
            " +60 % of the PI's deviation) and 0.68 → 0.46 pu (−32 %); the a_ij ="
            " 0 row the text discusses is not in the table"
        ),
    ),
    (
        ("section IV-B, Table IV"),
        ('"the rest of system settings are same as the previous cases"'),
        (
            "Table I has three filters for six DGs; loads 3-6 are given only as "
            "curves (Fig 7); the horizon is not legible; mgsim's choices are "
            "flagged in `six_dg_inverter.yaml`"
        ),
    ),
    (
        ("section IV-A"),
        ('PI "well-tuned using Ziegler-Nichols"'),
        (
            "the PI structure (feed-forward, decoupling, gain units) is not "
            "given; with full feed-forward the Table II loop is unstable here "
            "(section 2), mgsim uses 0.95"
        ),
    ),
)
"""(where, as printed, correction / what mgsim does) per item."""


def _table() -> str:
    lines = ["| # | where | as printed | correction / what mgsim does |", "|---|---|---|---|"]
    lines += [f"| {k} | {a} | {b} | {c} |" for k, (a, b, c) in enumerate(ROWS, start=1)]
    return "\n".join(lines) + "\n"


INCONSISTENCIES = _table()
"""The list as a Markdown table."""
