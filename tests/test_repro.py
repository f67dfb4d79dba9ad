"""``mgsim repro``: the report is generated from the experiments (short horizons here), and the
variant (``di_ref_dt: two_sample_difference``) behaves as the report says."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from mgsim.analysis.cases import TWO_SAMPLE, Case, build_case
from mgsim.analysis.eigen import spectrum
from mgsim.analysis.experiments import secondary_numbers
from mgsim.cli import app

runner = CliRunner()


@pytest.mark.slow
def test_repro_writes_the_report(tmp_path: Path) -> None:
    res = runner.invoke(app, ["repro", "-o", str(tmp_path), "--horizon", "0.6", "--no-figures"])
    assert res.exit_code == 0, res.output
    text = (tmp_path / "reproduction.md").read_text(encoding="utf-8")
    for needle in (
        "## 2. Table III, the paper's layout",
        "| 0.7 | 0.47 pu |",
        "## 8. Typos and inconsistencies in the paper",
        "Per-unit base",
        "two-sample",
        "`mgsim eig scenarios/three_dg_variant.yaml`",
        "--set controller.di_ref_dt=two_sample_difference",
        "where its own rule gives 0.5733",
    ):
        assert needle in text
    assert text.count("**PI controller**") == 1
    assert "0.5733 and 0.6370 are printed" not in text


def test_repro_rejects_a_short_horizon(tmp_path: Path) -> None:
    assert runner.invoke(app, ["repro", "-o", str(tmp_path), "--horizon", "0.1"]).exit_code == 2


def test_secondary_numbers_follow_the_paper_formula() -> None:
    s = secondary_numbers()
    assert np.allclose(s.p_before, [0.54, 0.48, 0.60])
    assert np.allclose(s.p_after, np.array([0.9, 0.8, 1.0]) * 1.72 / 2.7)
    before = s.delta["susceptance"][0]
    assert before[2] == 0.0 and before[0] * before[1] < 0  # slack at 0, opposite signs


def test_variant_is_stable_where_backward_difference_is_not() -> None:
    bd = build_case(
        Case("bd", "six_dg_inverter.yaml", ("controller.di_ref_dt=backward_difference",))
    )
    var = build_case(Case("v", "six_dg_inverter.yaml", (TWO_SAMPLE,)))
    assert spectrum(bd).radius > 1.1
    assert spectrum(var).radius < 1.0


def test_variant_at_rest_has_the_same_operating_point() -> None:
    from mgsim.api import simulate

    base = build_case(Case("d", "three_dg.yaml"), horizon=0.3)
    var = build_case(Case("v", "three_dg.yaml", (TWO_SAMPLE,)), horizon=0.3)
    a, b = simulate(base), simulate(var)
    scale = base.plant.scale
    assert np.max(np.abs(a.x[0] - b.x[0]) / scale) < 1e-9
    assert np.max(np.abs(b.x - b.x[0]) / scale) < 1e-9


def test_continuous_sag_matches_the_closed_form() -> None:
    """The continuous FBL loop at a_ij = 0: the engine's peak |v - v*| after the load step
    equals the closed form of e_i' = -K_i e_i, e_v' = -K_v e_v + e_i/C_f."""
    from mgsim.analysis.cases import run_case
    from mgsim.analysis.experiments import sag_estimate

    rec, _ = run_case(
        Case("c", "three_dg.yaml", ("simulation.control=continuous", "controller.a_ij=0")),
        horizon=0.6,
    )
    est = sag_estimate()
    assert abs(est.step_pu - 0.1) < 1e-12
    assert abs(rec.peak_v_dev - est.peak_pu) < 1e-3 * est.peak_pu


def test_moved_modes_table_lists_every_mode() -> None:
    from mgsim.analysis.experiments import PROPOSED, eig_aij
    from mgsim.analysis.report import moved_modes_table

    spectra = eig_aij(PROPOSED, (0.0, 1.0))
    text = moved_modes_table(spectra[0], spectra[1])
    assert text.count("\n") == 1 + sum(1 for m in spectra[0][1].modes if m.s.imag >= 0)
    assert "| 3 | -7.066" in text and "| 1.000 |" in text  # the mode a_ij leaves alone
