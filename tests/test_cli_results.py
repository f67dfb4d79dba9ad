"""`mgsim run` options, the results file layout (xarray), `mgsim inspect` and `mgsim plot`."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import xarray as xr
from typer.testing import CliRunner

from mgsim.cli import app

ROOT = Path(__file__).resolve().parent.parent
THREE_DG = ROOT / "scenarios" / "three_dg.yaml"
runner = CliRunner()


@pytest.fixture(scope="module")
def three_dg_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("run")
    result = runner.invoke(app, ["run", str(THREE_DG), "-o", str(out), "--t-end", "0.8"])
    assert result.exit_code == 0, result.output
    return out / "three_dg.h5"


def test_every_group_opens_with_xarray_and_named_dimensions(three_dg_file: Path) -> None:
    line = xr.open_dataset(three_dg_file, group="line", engine="h5netcdf")
    assert line["i_dq"].dims == ("time", "line", "axis")
    assert list(line["line"].values) == ["L12", "L23", "L31"]
    assert list(line["axis"].values) == ["d", "q"]
    assert line["i_mag"].attrs["units"] == "pu"
    np.testing.assert_allclose(
        line["i_mag"].values, np.hypot(line["i_dq"][..., 0], line["i_dq"][..., 1])
    )
    bus = xr.open_dataset(three_dg_file, group="bus", engine="h5netcdf")
    assert bus["v_dq"].dims == ("time", "bus", "axis")
    dg = xr.open_dataset(three_dg_file, group="dg", engine="h5netcdf")
    assert dg["p"].dims == ("time", "dg") and dg["p"].sel(dg="DG3").shape == (801,)
    sec = xr.open_dataset(three_dg_file, group="secondary", engine="h5netcdf")
    assert sec["K_u"].dims == ("update", "dg")
    met = xr.open_dataset(three_dg_file, group="metrics", engine="h5netcdf")
    assert met["line_peak"].dims == ("window", "line")
    for ds in (line, bus, dg, sec, met):
        ds.close()


def test_stored_metrics_match_the_stored_time_series(tmp_path: Path) -> None:
    """With every sample stored, the file's metrics are those of its own time series (with a
    stride the metrics still read every sample: tests/test_intersample.py)."""
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.6", "--no-plots"]
    result = runner.invoke(app, [*args, "--set", "simulation.output_stride=1"])
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "three_dg.h5") as f:
        t = f["time"][()]
        i_mag = f["line/i_mag"][()]
        after = t >= 0.5
        np.testing.assert_allclose(f["metrics/line_peak"][1], i_mag[after].max(axis=0))
        np.testing.assert_allclose(f["metrics/line_peak"][0], i_mag.max(axis=0))
        dev = np.hypot(*np.moveaxis(f["bus/v_dq"][()] - f["bus/v_ref_dq"][()], -1, 0))
        np.testing.assert_allclose(f["metrics/v_dev_vec"][1], dev[after].max(axis=0))
        assert np.all(f["metrics/line_peak_continuous"][()] >= f["metrics/line_peak"][()])
        assert f["metrics"].attrs["peak_line_current_pu"] == pytest.approx(i_mag[after].max())
        pickup = f["metrics"].attrs["overcurrent_pickup_pu"]
        for k in range(i_mag.shape[1]):
            hit = np.flatnonzero(i_mag[:, k] >= pickup)
            expected = t[hit[0]] if hit.size else np.nan
            np.testing.assert_equal(f["metrics/overcurrent_time"][k], expected)


def test_provenance_attributes(three_dg_file: Path) -> None:
    import hashlib

    with h5py.File(three_dg_file) as f:
        a = f.attrs
        assert a["scenario_sha256"] == hashlib.sha256(THREE_DG.read_bytes()).hexdigest()
        assert "--t-end 0.8" in a["command_line"]
        for key in ("mgsim_version", "numpy_version", "scipy_version", "created", "git_commit"):
            assert key in a
        assert a["horizon_s"] == 0.8


def test_set_overrides_reach_the_run_and_the_file(tmp_path: Path) -> None:
    result = runner.invoke(
        app,
        [
            "run",
            str(THREE_DG),
            "-o",
            str(tmp_path),
            "--t-end",
            "0.6",
            "--no-plots",
            "--set",
            "controller.K_v=300",
            "--set",
            "metrics.overcurrent_pickup=0.5",
        ],
    )
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["three_dg.h5"]
    with h5py.File(tmp_path / "three_dg.h5") as f:
        assert f.attrs["overrides"] == "controller.K_v=300\nmetrics.overcurrent_pickup=0.5"
        assert f["metrics"].attrs["overcurrent_pickup_pu"] == 0.5


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--set", "controller.K_v=abc"], "--set controller.K_v=abc: controller.K_v:"),
        (["--set", "controller.Kvv=1"], "did you mean 'K_v'"),
        (["--t-end", "-1"], "--t-end: must be a time > 0"),
    ],
)
def test_bad_options_exit_2_with_one_message(tmp_path: Path, args: list[str], needle: str) -> None:
    result = runner.invoke(app, ["run", str(THREE_DG), "-o", str(tmp_path / "o"), *args])
    assert result.exit_code == 2
    assert needle in result.stderr
    assert "Traceback" not in result.output
    assert not (tmp_path / "o").exists()


def test_quiet_prints_nothing(tmp_path: Path) -> None:
    result = runner.invoke(
        app, ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.2", "--quiet"]
    )
    assert result.exit_code == 0
    assert result.stdout == ""
    assert (tmp_path / "three_dg.h5").exists()


def test_run_prints_the_metrics_table_and_protection_check(tmp_path: Path) -> None:
    result = runner.invoke(app, ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.6"])
    assert result.exit_code == 0
    assert "Transient metrics" in result.stdout and "event 0 @ 0.5" in result.stdout
    assert "protection:" in result.stdout


def test_ctrl_c_leaves_no_partial_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import mgsim.results_file as rf

    def interrupted(*args: object, **kwargs: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr(rf, "write_metrics", interrupted)  # interrupt mid-write
    result = runner.invoke(app, ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.2"])
    assert result.exit_code == 130
    assert "interrupted" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_inspect_shows_components_metrics_and_provenance(three_dg_file: Path) -> None:
    result = runner.invoke(app, ["inspect", str(three_dg_file)])
    assert result.exit_code == 0, result.output
    for needle in (
        "scenario 'three_dg'",
        "horizon 0.8 s",
        "lines L12, L23, L31",
        "events at 0.5 s",
        "Transient metrics",
        "scenario_sha256",
        "git_commit",
    ):
        assert needle in result.stdout, needle


def test_inspect_of_a_file_that_is_not_results(tmp_path: Path) -> None:
    result = runner.invoke(app, ["inspect", str(THREE_DG)])
    assert result.exit_code == 2 and "not an HDF5 file" in result.stderr
    empty = tmp_path / "x.h5"
    with h5py.File(empty, "w"):
        pass
    result = runner.invoke(app, ["inspect", str(empty)])
    assert result.exit_code == 2 and "not an mgsim results file" in result.stderr


@pytest.mark.slow
def test_plot_redraws_from_the_file_alone(three_dg_file: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["plot", str(three_dg_file), "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == ["three_dg_overview.png", "three_dg_secondary.png"]
    result = runner.invoke(
        app, ["plot", str(three_dg_file), "-o", str(tmp_path), "--signals", "line/i_mag,dg/p"]
    )
    assert result.exit_code == 0 and (tmp_path / "three_dg_signals.png").exists()
    result = runner.invoke(app, ["plot", str(three_dg_file), "--signals", "line/nope"])
    assert result.exit_code == 2 and "available: bus/f, bus/v_dq" in result.stderr


def test_signals_figure_has_one_panel_per_signal(three_dg_file: Path) -> None:
    from mgsim.figure_set import signals_figure

    fig = signals_figure(three_dg_file, ["line/i_mag", "bus/v_dq"], "t")
    top, bottom = fig.axes
    assert top.get_ylabel() == "line/i_mag [pu]" and len(top.get_lines()) == 3
    assert len(bottom.get_lines()) == 6  # 3 buses x (d, q)


@pytest.mark.slow
def test_frequency_figure_is_drawn_from_the_bus_plls(tmp_path: Path) -> None:
    """The paper's 6-DG system (DG6 the genset): Fig 9(a) from the run, the bus PLLs and the
    rotor."""
    result = runner.invoke(
        app,
        [
            "run",
            str(ROOT / "scenarios" / "six_dg.yaml"),
            "-o",
            str(tmp_path),
            "--t-end",
            "0.3",
            "--set",
            "outputs.figures=[overview, secondary, frequency]",
        ],
    )
    assert result.exit_code == 0, result.output
    assert "figure 'frequency' skipped" not in result.stdout
    assert (tmp_path / "six_dg_frequency.png").stat().st_size > 10_000
    assert "frequency (PLL 20 Hz, every sample): nadir" in result.stdout
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "six_dg.h5",
        "six_dg_frequency.png",
        "six_dg_overview.png",
        "six_dg_secondary.png",
    ]


@pytest.mark.slow
def test_run_as_a_subprocess(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "mgsim",
            "run",
            str(THREE_DG),
            "-o",
            str(tmp_path),
            "--t-end",
            "0.3",
            "--no-plots",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "wrote" in proc.stdout and "Traceback" not in proc.stderr


def test_progress_bar_appears_only_for_long_runs(monkeypatch: pytest.MonkeyPatch) -> None:
    import mgsim.commands.run as run_cmd

    quick = run_cmd._LazyProgress("x", enabled=True)
    quick(0.5)
    assert quick.bar is None  # under a second: no bar
    monkeypatch.setattr(run_cmd, "PROGRESS_AFTER_S", 0.0)
    slow = run_cmd._LazyProgress("x", enabled=True)
    slow(0.25)
    slow(0.75)
    assert slow.bar is not None and slow.task is not None
    assert slow.bar.tasks[0].completed == 0.75
    slow.close()
    off = run_cmd._LazyProgress("x", enabled=False)
    off(0.5)
    assert off.bar is None


def test_controller_preset_replaces_the_controller(tmp_path: Path) -> None:
    preset = ROOT / "configs" / "controllers" / "pi_table2.yaml"
    result = runner.invoke(
        app,
        [
            "run",
            str(THREE_DG),
            "-o",
            str(tmp_path),
            "--t-end",
            "0.6",
            "--no-plots",
            "--controller",
            str(preset),
            "--set",
            "controller.voltage.kp=0.4",
        ],
    )
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "three_dg.h5") as f:
        assert f.attrs["controller"] == "pi"
        assert f.attrs["overrides"].splitlines() == [
            f"controller={preset}",
            "controller.voltage.kp=0.4",
        ]
        assert "--controller" in f.attrs["command_line"]


def test_a_bad_preset_is_reported_in_its_own_file(tmp_path: Path) -> None:
    bad = tmp_path / "p.yaml"
    bad.write_text(
        "kind: controller_preset\nname: p\ncontroller: {kind: pi, voltage: {kp: -1, ki: 1}}\n"
    )
    result = runner.invoke(
        app, ["run", str(THREE_DG), "-o", str(tmp_path / "o"), "--controller", str(bad)]
    )
    assert result.exit_code == 2
    assert result.stderr.startswith(f"{bad}:3:")
    result = runner.invoke(
        app, ["run", str(THREE_DG), "-o", str(tmp_path / "o"), "--controller", str(THREE_DG)]
    )
    assert result.exit_code == 2 and "kind: controller_preset" in result.stderr
