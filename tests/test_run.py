"""``mgsim run``: every shipped scenario, the HDF5 file, and failure handling."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest
from typer.testing import CliRunner

from mgsim.api import build_model, load_scenario, simulate
from mgsim.cli import app

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", SCENARIOS, ids=lambda p: p.stem)
def test_every_scenario_runs_to_its_horizon(path: Path) -> None:
    sc = load_scenario(path)
    res = simulate(build_model(sc))
    assert res.time[-1] == pytest.approx(sc.simulation.horizon)
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.u))
    assert len(res.model.updates) >= 2


@pytest.mark.slow
def test_run_writes_a_self_describing_file(tmp_path: Path) -> None:
    path = ROOT / "scenarios" / "three_dg.yaml"
    out = CliRunner().invoke(app, ["run", str(path), "-o", str(tmp_path)])
    assert out.exit_code == 0, out.output
    assert "peak line current" in out.output and "final P_G" in out.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["three_dg.h5", "three_dg_overview.png"]
    with h5py.File(tmp_path / "three_dg.h5") as f:
        assert f.attrs["mgsim_version"] and f.attrs["created"]
        assert f["scenario"][()].decode() == path.read_text(encoding="utf-8")
        K = len(f["time"])
        assert K == 2501
        assert f["bus/v_dq"].shape == (K, 3, 2)
        assert f["line/i_dq"].shape == (K, 3, 2)
        for name in (
            "time",
            "bus/v_mag",
            "bus/v_ref_dq",
            "line/i_mag",
            "dg/i_a_dq",
            "dg/v_a_dq",
            "dg/p",
            "dg/q",
            "dg/p_ref",
            "load/p",
            "secondary/time",
            "secondary/iterations",
            "secondary/K_u",
            "secondary/p_ref",
            "secondary/delta",
        ):
            assert "units" in f[name].attrs, name
        assert f["time"].attrs["units"] == "s"
        assert f["dg/p"].attrs["units"] == "pu"
        assert [s.decode() for s in f["names/line"][()]] == ["L12", "L23", "L31"]
        assert list(f["secondary/time"][()]) == [0.0, 0.5]
        assert np.allclose(f["secondary/p_ref"][1], [0.58, 0.51, 0.64], atol=0.01)
        p = f["dg/p"][()]
        assert np.allclose(p[0], [0.54, 0.48, 0.60], atol=1e-3)


def test_run_bad_input_exits_2(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    text = (ROOT / "scenarios" / "three_dg.yaml").read_text().replace("K_v: 250", "K_vv: 250")
    bad.write_text(text)
    out = CliRunner().invoke(app, ["run", str(bad), "-o", str(tmp_path / "o")])
    assert out.exit_code == 2
    assert "bad.yaml:" in out.output and "K_vv" in out.output
    assert not (tmp_path / "o").exists()


def test_numerical_failure_exits_1_and_writes_nothing(tmp_path: Path) -> None:
    text = (ROOT / "scenarios" / "three_dg.yaml").read_text()
    text = text.replace("  a_ij: 0.7\n", "  a_ij: 5.0\n  consensus_sign: plus\n")
    unstable = tmp_path / "unstable.yaml"
    unstable.write_text(text)
    out = CliRunner().invoke(app, ["run", str(unstable), "-o", str(tmp_path / "o")])
    assert out.exit_code == 1, out.output
    assert "numerical failure at t = " in out.output
    assert "no results written" in out.output
    assert any(k in out.output for k in ("DG ", "bus ", "line "))
    assert not list((tmp_path / "o").glob("*")) if (tmp_path / "o").exists() else True
