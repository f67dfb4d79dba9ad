"""Small edges of the command line: time options answered in one line, counted nouns in the
singular and plural, paths printed normalised, the real command line stored."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from mgsim.cli import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parent.parent
THREE_DG = ROOT / "scenarios" / "three_dg.yaml"


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("abc", "--t-end: cannot read 'abc' as a time: write a number and a unit, for example"),
        ("-1", "--t-end: must be a time > 0, got '-1'"),
        ("0", "--t-end: must be a time > 0, got '0'"),
        ("inf", "--t-end: cannot read 'inf' as a time"),
        ("2 V", "--t-end: '2 V' is a voltage"),
        ("1e9", "--t-end: 1e+09 s: simulation.horizon: Input should be less than or equal to 3600"),
        ("1e-5", "--t-end: 1e-05 s: simulation.T_s: T_s = 0.0001 s must be shorter than the"),
    ],
)
def test_a_bad_t_end_is_one_line_without_a_pydantic_dump(
    tmp_path: Path, value: str, message: str
) -> None:
    result = runner.invoke(app, ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", value])
    assert result.exit_code == 2
    [line] = result.stderr.splitlines()
    assert line.startswith(message), line
    assert "pydantic" not in line and "http" not in line and "type=" not in line


def test_t_end_takes_a_unit(tmp_path: Path) -> None:
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "200 ms", "--no-plots", "-q"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    import h5py

    with h5py.File(tmp_path / "three_dg.h5") as f:
        assert f.attrs["horizon_s"] == pytest.approx(0.2)


@pytest.mark.parametrize(
    ("value", "message"),
    [("abc", "--at: cannot read 'abc' as a time"), ("-1", "--at: must be a time >= 0, got '-1'")],
)
def test_a_bad_eig_time_is_one_line(value: str, message: str) -> None:
    result = runner.invoke(app, ["eig", str(THREE_DG), "--at", value])
    assert result.exit_code == 2
    [line] = result.stderr.splitlines()
    assert line.startswith(message), line


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished 3-point a_ij sweep of three_dg over 1 s."""
    folder = tmp_path_factory.mktemp("sweep")
    args = ["sweep", str(THREE_DG), "--aij", "0.3,0.5,0.7", "-o", str(folder), "--quiet"]
    result = runner.invoke(app, [*args, "--set", "simulation.horizon=1"])
    assert result.exit_code == 0, result.output
    return folder / "sweep.h5"


def test_inspect_summarises_a_sweep_file(sweep_file: Path) -> None:
    result = runner.invoke(app, ["inspect", str(sweep_file)])
    assert result.exit_code == 0, result.output
    out = result.stdout
    assert f"{sweep_file}: mgsim sweep 'three_dg_sweep' of scenario 'three_dg', complete" in out
    assert "  3 points: 3 done, 0 failed, 0 pending" in out
    assert "  axis a_ij [fraction of K_v]: 3 values, 0.3, 0.5, 0.7" in out
    rows = [ln.split() for ln in out.splitlines() if ln.startswith("  peak_line_current_pu")]
    [[_, unit, smallest, largest, *_]] = rows
    assert unit == "pu" and 0 < float(smallest) <= float(largest)


def test_plot_draws_the_figures_of_a_sweep_file(sweep_file: Path, tmp_path: Path) -> None:
    result = runner.invoke(app, ["plot", str(sweep_file), "-o", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "peak_line_current_pu.png").stat().st_size > 1000
    assert len(list(tmp_path.glob("*.png"))) == len(result.stdout.splitlines()) >= 4


def test_plot_signals_of_a_sweep_file_says_what_to_use(sweep_file: Path, tmp_path: Path) -> None:
    args = ["plot", str(sweep_file), "-o", str(tmp_path), "--signals", "line/i_mag"]
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    [line] = result.stderr.splitlines()
    assert (
        line.startswith("--signals: a sweep file holds a time series per point")
        and "xarray" in line
    )


def _damaged(tmp_path: Path, kind: str, sweep_file: Path) -> tuple[Path, str]:
    path = tmp_path / "x.h5"
    good = sweep_file.read_bytes()
    if kind == "truncated":
        path.write_bytes(good[:1000])
        return path, f"truncated HDF5 file (1,000 of {len(good):,} bytes)"
    if kind == "text":
        path.write_text("hello\n")
        return path, "not an HDF5 file; mgsim reads the .h5 files"
    if kind == "empty":
        path.write_bytes(b"")
        return path, "an empty file"
    if kind == "header":
        path.write_bytes(good[:100] + bytes(3000) + good[3100:])
        return path, "damaged HDF5 file"
    if kind == "folder":
        path.mkdir()
        return path, "is a folder, not a file"
    if kind == "other":
        import h5py

        with h5py.File(path, "w") as f:
            f["x"] = [1, 2]
        return path, "not an mgsim results file (HDF5, but not written by mgsim"
    return path, "no such file"


@pytest.mark.parametrize(
    "kind", ["truncated", "text", "empty", "header", "folder", "other", "missing"]
)
@pytest.mark.parametrize("command", ["inspect", "plot"])
def test_a_damaged_file_is_one_clear_line(
    tmp_path: Path, sweep_file: Path, kind: str, command: str
) -> None:
    path, message = _damaged(tmp_path, kind, sweep_file)
    figures = ["-o", str(tmp_path / "figures")] if command == "plot" else []
    result = runner.invoke(app, [command, str(path), *figures])
    assert result.exit_code == 2, result.output
    [line] = result.stderr.splitlines()
    assert line.startswith(f"{path}: {message}"), line
    assert "synchronously" not in line and "Errno" not in line


@pytest.fixture(scope="module")
def six_dg_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """six_dg to 1.6 s: two events, so three windows in the metrics table."""
    folder = tmp_path_factory.mktemp("six")
    args = [
        "run",
        str(ROOT / "scenarios" / "six_dg_inverter.yaml"),
        "-o",
        str(folder),
        "--t-end",
        "1.6",
    ]
    result = runner.invoke(app, [*args, "--no-plots", "-q"])
    assert result.exit_code == 0, result.output
    return folder / "six_dg_inverter.h5"


@pytest.mark.parametrize("width", [50, 80, 110])
def test_the_metrics_table_fits_the_width_without_wrapping(six_dg_file: Path, width: int) -> None:
    from mgsim.commands.report import metrics_lines
    from mgsim.results_read import read_results_file

    stored = read_results_file(six_dg_file)
    lines = metrics_lines(stored, width)
    table = [ln for ln in lines[1:] if not ln.startswith("between samples:")]
    assert all(len(ln) <= width for ln in table), [ln for ln in table if len(ln) > width]
    headers = [ln for ln in table if ln.startswith("metric ")]
    shown_windows = [w for h in headers for w in stored.window_labels if w in h]
    assert shown_windows == list(stored.window_labels)  # every window once, in order
    assert len(headers) == {50: 3, 80: 1, 110: 1}[width]


def test_the_overshoot_is_a_percentage_not_pu(six_dg_file: Path) -> None:
    import numpy as np

    from mgsim.commands.report import metric_rows
    from mgsim.results_read import read_results_file

    stored = read_results_file(six_dg_file)
    rows = dict(metric_rows(stored))
    cells = rows["i_l overshoot [% of the change]"]
    ratio = float(np.nanmax(stored.metrics["line_overshoot"][1]))
    assert float(cells[1]) == pytest.approx(100 * ratio, rel=5e-3)
    assert all(label.endswith(("]", "(line)")) for label in rows)  # every row has its unit


def test_counted_nouns() -> None:
    from mgsim.text import counted

    assert [counted(n, "event") for n in (0, 1, 2)] == ["0 events", "1 event", "2 events"]
    assert counted(1, "bus") == "1 bus" and counted(3, "bus") == "3 buses"
    assert counted(1, "axis") == "1 axis" and counted(2, "axis") == "2 axes"
    assert counted(1200, "point") == "1,200 points"


def test_validate_counts_in_the_singular(tmp_path: Path) -> None:
    result = runner.invoke(
        app, ["validate", str(THREE_DG), str(ROOT / "configs/sweeps/table3_aij.yaml")]
    )
    assert result.exit_code == 0, result.output
    assert ", 1 event, " in result.stdout and "1 events" not in result.stdout
    assert "11 points over 1 parameter of " in result.stdout


def test_paths_are_printed_normalised(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.chdir(ROOT)
    result = runner.invoke(app, ["validate", "./scenarios/../scenarios//three_dg.yaml"])
    assert result.stdout.startswith("scenarios/three_dg.yaml: ok: "), result.stdout
    result = runner.invoke(app, ["validate", "./scenarios/../scenarios//nope.yaml"])
    assert result.stderr.strip() == "scenarios/nope.yaml:1:1: no such file"
    out = tmp_path / "a" / ".." / "b"
    args = ["run", "three_dg", "-o", f"{out}/", "--t-end", "0.1", "--no-plots"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert f"wrote {tmp_path / 'b' / 'three_dg.h5'} " in result.stdout


def test_a_dotdot_after_a_symlink_is_left_alone(tmp_path: Path) -> None:
    from mgsim.text import tidy

    (tmp_path / "real" / "sub").mkdir(parents=True)
    (tmp_path / "link").symlink_to(tmp_path / "real" / "sub")
    through = tmp_path / "link" / ".." / "x.yaml"  # real/x.yaml, not x.yaml beside link
    assert tidy(through) == through
    assert tidy(tmp_path / "real" / ".." / "x.yaml") == tmp_path / "x.yaml"


class _Clock:
    """A clock the test moves by hand [s]."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def test_status_lines_every_tenth_not_before_two_seconds_and_not_flooding() -> None:
    import io

    from mgsim.commands.progress import StatusLines

    clock, out = _Clock(), io.StringIO()
    lines = StatusLines("sweep", 1000, "point", stream=out, clock=clock)
    for k in range(1, 1001):  # 1000 points over 20 s: 50 points a second
        clock.now = k / 50
        lines.update(k)
    lines.close()
    text = out.getvalue().splitlines()
    assert text[0] == "sweep: 100 of 1,000 points (10 %) after 2.0 s, about 18.0 s left"
    assert text[-1] == "sweep: done in 20.0 s"
    assert 9 <= len(text) <= 11  # a line per tenth, no more
    silent = io.StringIO()
    quick = StatusLines("x", 1.0, stream=silent, clock=_Clock())
    quick.update(0.5)
    quick.update(1.0)
    quick.close()
    assert silent.getvalue() == ""  # done within 2 s: nothing


def test_status_lines_heartbeat_when_progress_is_slow() -> None:
    import io

    from mgsim.commands.progress import StatusLines

    clock, out = _Clock(), io.StringIO()
    lines = StatusLines("simulating x", 1.0, stream=out, clock=clock)
    for k in range(1, 61):  # 0.5 % every second: a line every 10 s, none per call
        clock.now = float(k)
        lines.update(k / 200)
    assert out.getvalue().splitlines()[0].startswith("simulating x: 5 % after 10.0 s")
    assert len(out.getvalue().splitlines()) == 6


def test_run_prints_status_lines_when_stderr_is_not_a_terminal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mgsim.commands.progress as progress

    monkeypatch.setattr(progress, "FIRST_AFTER_S", 0.0)
    monkeypatch.setattr(progress, "AT_MOST_EVERY_S", 0.0)
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "1", "--no-plots", "--force"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    status = [ln for ln in result.stderr.splitlines() if ln.startswith("simulating three_dg: ")]
    assert status and status[-1].startswith("simulating three_dg: done in ")
    assert len(status) <= 11
    quiet = runner.invoke(app, [*args, "--quiet"])
    assert quiet.exit_code == 0 and "simulating" not in quiet.stderr


def test_repro_reports_each_step(monkeypatch: pytest.MonkeyPatch) -> None:
    import io

    import mgsim.analysis.experiments as ex
    import mgsim.analysis.study as study
    from mgsim.commands.progress import StepLines

    for name in (
        "table3", "secondary_numbers", "six_dg", "base_study", "line_model_study", "eig_aij",
        "nyquist_radius", "stability_threshold", "ki_sweep", "sag_estimate",
    ):  # fmt: skip
        monkeypatch.setattr(ex, name, lambda *a, **k: None)
    monkeypatch.setattr(study, "spectrum", lambda *a, **k: type("S", (), {"radius": 1.0}))
    monkeypatch.setattr(study, "build_case", lambda *a, **k: None)
    monkeypatch.setattr(study, "relay_checks", lambda *a, **k: [])
    monkeypatch.setattr(study, "delay_scans", lambda *a, **k: [])
    monkeypatch.setattr(study, "switch_level_checks", lambda *a, **k: [])
    out = io.StringIO()
    clock = _Clock()
    study.run_study(0.6, StepLines("repro", stream=out, clock=clock))
    lines = out.getvalue().splitlines()
    assert lines[0] == "repro [1/16] Table III: PI and the a_ij sweep (after 0.0 s)"
    assert [ln.split()[1] for ln in lines] == [f"[{k}/16]" for k in range(1, 17)]


def _argv(monkeypatch: pytest.MonkeyPatch, args: list[str]) -> str:
    """Pretend the process is the ``mgsim`` console script run with ``args``."""
    import shlex

    monkeypatch.setattr("sys.argv", ["/opt/venv/bin/mgsim", *args])
    return shlex.join(["mgsim", *args])


def test_run_stores_the_real_command_line(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import h5py

    args = ["run", str(THREE_DG), "-o", f"{tmp_path}/./o", "--t-end", "0.1", "--set",
            "controller.K_v = 300", "--no-plots", "-q"]  # fmt: skip
    typed = _argv(monkeypatch, args)
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    with h5py.File(tmp_path / "o" / "three_dg.h5") as f:
        assert f.attrs["command_line"] == typed  # as typed: "-q", spaces quoted, "./" kept


def test_a_run_from_python_stores_a_labelled_reconstruction(tmp_path: Path) -> None:
    import h5py

    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.1", "--no-plots", "-q"]
    assert runner.invoke(app, args).exit_code == 0
    with h5py.File(tmp_path / "three_dg.h5") as f:
        line = f.attrs["command_line"]
    assert line.startswith("mgsim run ") and line.endswith(
        "# reconstructed from the options: not run from a command line"
    )


@pytest.mark.slow
def test_a_sweep_stores_each_command_line_that_wrote_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import h5py

    base = ["sweep", str(THREE_DG), "--aij", "0.3,0.7", "-o", str(tmp_path), "-q",
            "--set", "simulation.horizon=0.6"]  # fmt: skip
    first = _argv(monkeypatch, base)
    assert runner.invoke(app, base).exit_code == 0
    again = _argv(monkeypatch, [*base, "--resume"])
    assert runner.invoke(app, [*base, "--resume"]).exit_code == 0
    with h5py.File(tmp_path / "sweep.h5") as f:
        assert f.attrs["command_line"] == f"{first}\n{again}"


def test_sweep_prints_status_lines_when_stderr_is_not_a_terminal(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mgsim.commands.progress as progress

    monkeypatch.setattr(progress, "FIRST_AFTER_S", 0.0)
    monkeypatch.setattr(progress, "AT_MOST_EVERY_S", 0.0)
    args = ["sweep", str(THREE_DG), "--aij", "0:1:0.05", "-o", str(tmp_path), "--no-plots",
            "--set", "simulation.horizon=0.6", "--batch-size", "3"]  # fmt: skip
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    status = [ln for ln in result.stderr.splitlines() if ln.startswith("sweep: ")]
    assert status, result.stderr
    assert all(" of 21 points (" in ln for ln in status[:-1])
    assert status[-1].startswith("sweep: done in ")


ONE_PLURAL = r"(?<![\d.,])1 (events|points|updates|stored samples|values|parameters|lines|buses)\b"


def test_no_one_with_a_plural_in_inspect(sweep_file: Path, tmp_path: Path) -> None:
    import re

    # before the load step: no event, one secondary update (at t = 0)
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.4", "--no-plots", "-q"]
    assert runner.invoke(app, args).exit_code == 0
    text = runner.invoke(app, ["inspect", str(tmp_path / "three_dg.h5")]).stdout
    text += runner.invoke(app, ["inspect", str(sweep_file)]).stdout
    assert not re.search(ONE_PLURAL, text), re.findall(rf".*{ONE_PLURAL}.*", text)


def test_eig_prints_the_loci_path_tidied(tmp_path: Path) -> None:
    args = ["eig", str(THREE_DG), "--aij", "0.3,0.7", "-o", f"{tmp_path}/a/../b"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert f"loci figure: {tmp_path / 'b' / 'three_dg_eig.png'}" in result.stdout


def test_inspect_a_sweep_file_prints_its_scenario_as_read(sweep_file: Path) -> None:
    result = runner.invoke(app, ["inspect", str(sweep_file), "--scenario", "as-read"])
    assert result.exit_code == 0, result.output
    assert result.stdout == THREE_DG.read_text()
    effective = runner.invoke(app, ["inspect", str(sweep_file), "--scenario", "effective"])
    assert effective.exit_code == 2 and len(effective.stderr.splitlines()) == 1
