"""``mgsim run`` with ``simulation.model: switching`` and ``mgsim compare``, as a user runs
them: files, printed lines, located errors."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest
from support import SCENARIOS
from typer.testing import CliRunner

from mgsim.cli import app

RUNNER = CliRunner()
WINDOW = "simulation.switching.waveforms=[{start: 0.03 s, end: 0.05 s}]"


def test_run_writes_the_switching_group(tmp_path: Path) -> None:
    args = ["run", str(SCENARIOS / "three_dg_pi.yaml"), "-o", str(tmp_path), "--t-end", "0.05",
            "--set", "simulation.model=switching", "--set", WINDOW, "--no-plots"]  # fmt: skip
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "switching: two-level PWM bridges, min_max modulation" in result.output
    assert "THD i_a DG1" in result.output
    with h5py.File(tmp_path / "three_dg_pi.h5") as f:
        assert f.attrs["engine_path"] == "switching"
        g = f["switching"]
        assert g.attrs["carriers_per_sample"] == 1 and g.attrs["V_dc"] == 700.0
        assert g["overmodulation"].shape == (len(f["time"]), 3)
        w = g["window_0"]
        points = round(0.02 / 1e-4) * 40
        assert w["i_a"].shape == (points, 3, 3) and w["v_inv"].shape == (points, 3, 3)
        assert np.all(np.isfinite(w["thd_i_a"][()])) and w["t"].attrs["units"] == "s"
        assert "model: switching" in f["scenario_effective"][()].decode()


def test_averaged_run_has_no_switching_group(tmp_path: Path) -> None:
    args = ["run", str(SCENARIOS / "three_dg_pi.yaml"), "-o", str(tmp_path), "--t-end", "0.01",
            "--no-plots", "-q"]  # fmt: skip
    assert RUNNER.invoke(app, args).exit_code == 0
    with h5py.File(tmp_path / "three_dg_pi.h5") as f:
        assert "switching" not in f


def test_compare_writes_its_report(tmp_path: Path) -> None:
    args = ["compare", str(SCENARIOS / "three_dg_pi.yaml"), "-o", str(tmp_path), "--t-end",
            "0.6"]  # fmt: skip
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 0, result.output
    report = (tmp_path / "three_dg_pi_compare.md").read_text()
    assert "| i_a |" in report and "| peak line current [pu] |" in report
    assert "stay within" in report
    data = json.loads((tmp_path / "three_dg_pi_compare.json").read_text())
    assert data["runs"]["switching"]["failure"] == ""
    signals = {s["signal"]: s for s in data["signals"]}
    assert signals["v_o"]["max_difference"] < 0.02  # the PI loop follows at switch level
    assert (
        abs(signals["v_o"]["fundamental_switching"] - signals["v_o"]["fundamental_averaged"]) < 0.01
    )
    assert (tmp_path / "three_dg_pi_compare.png").stat().st_size > 10_000


def test_compare_refuses_what_switching_cannot_run(tmp_path: Path) -> None:
    args = ["compare", str(SCENARIOS / "three_dg_pi.yaml"), "-o", str(tmp_path), "--set",
            "simulation.switching.V_dc=400 V"]  # fmt: skip
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 2
    assert "simulation.switching.V_dc" in result.output and "raise V_dc" in result.output
    assert "Traceback" not in result.output
    assert not list(tmp_path.iterdir())


def test_a_sweep_of_switch_level_points_runs_each_at_switch_level(tmp_path: Path) -> None:
    """Switch-level points take the single-point engine (never the batched linear maps):
    each point's peak line current is `mgsim run`'s at switch level."""
    import csv

    from mgsim.assembly import build_model
    from mgsim.engine.run import simulate
    from mgsim.results import results_metrics
    from mgsim.scenario.loader import load_scenario, parse_override

    scenario = SCENARIOS / "three_dg_pi.yaml"
    sets = ["simulation.model=switching", "simulation.horizon=0.52"]
    axis = "simulation.switching.carriers_per_sample=1,2"
    settings = [a for s in sets for a in ("--set", s)]
    args = ["sweep", str(scenario), "--param", axis, *settings, "--no-plots", "-o", str(tmp_path)]
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 0, result.output
    rows = list(csv.DictReader((tmp_path / "summary.csv").read_text().splitlines()))
    for row, carriers in zip(rows, (1, 2), strict=True):
        overrides = (*sets, f"simulation.switching.carriers_per_sample={carriers}")
        sc = load_scenario(scenario, overrides=tuple(parse_override(s) for s in overrides))
        want = results_metrics(simulate(build_model(sc))).headline()["peak_line_current_pu"]
        assert float(row["peak_line_current_pu"]) == pytest.approx(want, rel=1e-9)


def test_the_switching_figure(tmp_path: Path) -> None:
    """``outputs.figures: [switching]`` draws the first waveform window; an averaged run
    says why it has none."""
    args = ["run", str(SCENARIOS / "three_dg_pi.yaml"), "-o", str(tmp_path), "--t-end", "0.05",
            "--set", "simulation.model=switching", "--set", WINDOW,
            "--set", "outputs.figures=[switching]"]  # fmt: skip
    result = RUNNER.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert (tmp_path / "three_dg_pi_switching.png").stat().st_size > 20_000
    averaged = ["run", str(SCENARIOS / "three_dg_pi.yaml"), "-o", str(tmp_path / "avg"),
                "--t-end", "0.05", "--set", "outputs.figures=[switching]"]  # fmt: skip
    result = RUNNER.invoke(app, averaged)
    assert result.exit_code == 0, result.output
    assert "figure 'switching' skipped" in result.output
