"""Errors in their place: what the file shows is a located validation error (exit 2); a
numerical failure (exit 1) says whether the sampled closed loop is unstable."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from mgsim.cli import app

ROOT = Path(__file__).resolve().parent.parent
THREE_DG = ROOT / "scenarios" / "three_dg.yaml"
SIX_DG = ROOT / "scenarios" / "six_dg_inverter.yaml"
runner = CliRunner()


def _edited(tmp_path: Path, *edits: tuple[str, str]) -> Path:
    """three_dg.yaml with each ``(old, new)`` replaced once."""
    text = THREE_DG.read_text(encoding="utf-8")
    for old, new in edits:
        assert old in text, old
        text = text.replace(old, new, 1)
    path = tmp_path / "edited.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _located(output: str, file: Path, field: str, needle: str) -> None:
    """``output`` has ``FILE:LINE:COL: field: ...needle...`` and no traceback."""
    assert "Traceback" not in output, output
    pattern = rf"^{re.escape(str(file))}:\d+:\d+: {re.escape(field)}: .*{re.escape(needle)}"
    assert re.search(pattern, output, re.MULTILINE), output


CONTINUOUS_CP = (
    ("  model: averaged\n", "  model: averaged\n  control: continuous\n"),
    ("{model: constant_impedance, P: 0.51}", "{model: constant_power, P: 0.51}"),
)


@pytest.mark.parametrize("command", ["validate", "run"])
def test_continuous_control_with_constant_power_loads_is_a_validation_error(
    tmp_path: Path, command: str
) -> None:
    file = _edited(tmp_path, *CONTINUOUS_CP)
    args = [command, str(file)] + (["-o", str(tmp_path / "o")] if command == "run" else [])
    result = runner.invoke(app, args)
    assert result.exit_code == 2
    _located(result.stderr, file, "simulation.control", "not available with constant-power loads")
    assert not (tmp_path / "o").exists()


def test_too_many_secondary_updates_is_a_validation_error(tmp_path: Path) -> None:
    file = _edited(
        tmp_path,
        ("  horizon: 2.5 s", "  horizon: 20 s"),
        ("update: {policy: on_events}", "update: {policy: periodic, period: 100 us}"),
    )
    result = runner.invoke(app, ["validate", str(file)])
    assert result.exit_code == 2
    _located(result.stderr, file, "secondary.update.period", "2e+05 secondary updates")


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("base.s_base=1e308", "less than or equal to 1000000000"),
        ("base.v_ll_rms=1e308", "less than or equal to 1000000"),
        ("dgs[0].filter.r=1e308", "less than or equal to 1000000"),
        ("dgs[0].filter.L=1e308", "less than or equal to 10"),
        ("dgs[0].filter.C=1e308", "less than or equal to 0.1"),
        ("lines[0].r=1e308", "less than or equal to 1000000"),
        ("lines[0].L=1e-300", "greater than or equal to"),
        ("simulation.T_s=1e-300", "greater than or equal to"),
        ("simulation.output_stride=1", None),  # 2.5 s / 100 us = 25,000 samples: fine
    ],
)
def test_absurd_values_are_refused_before_the_run(
    tmp_path: Path, override: str, needle: str | None
) -> None:
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--no-plots", "-q", "--t-end", "0.05"]
    result = runner.invoke(app, [*args, "--set", override])
    assert "Traceback" not in result.output
    if needle is None:
        assert result.exit_code == 0, result.output
        return
    assert result.exit_code == 2, result.output
    assert result.stderr.startswith(f"--set {override}: {override.split('=')[0]}: ")
    assert needle in result.stderr


def test_a_blow_up_of_an_unstable_loop_says_so(tmp_path: Path) -> None:
    """An unstable loop at rest stays at its operating point (each path advances the
    deviation from it, exactly zero) and the run warns; the load step at 0.5 s sets it off."""
    sets = ["--set", "controller.di_ref_dt=backward_difference"]
    at_rest = ["run", str(SIX_DG), "-o", str(tmp_path), "--t-end", "0.3", "--no-plots", *sets]
    quiet = runner.invoke(app, at_rest)
    assert quiet.exit_code == 0, quiet.output
    assert "is unstable (largest |lambda| = 1.12)" in quiet.stderr
    assert "nothing disturbs the unstable operating point" in quiet.stderr
    out = ["-o", str(tmp_path / "stepped")]
    result = runner.invoke(app, ["run", str(SIX_DG), *out, "--t-end", "0.6", "--no-plots", *sets])
    assert result.exit_code == 1, result.output
    assert "Traceback" not in result.output
    message = result.stderr.strip()
    assert message.startswith(f"{SIX_DG}: numerical failure at t = ")
    when = message.split("numerical failure at t = ")[1].split(" s:")[0]
    # the loop in effect when the run failed, and the eig command for that time
    assert (
        f"; the sampled closed loop at the operating point (t = {when} s) is unstable (largest "
        "|lambda| = 1.12 > 1): see `mgsim eig " in message
    )
    assert (
        f"--set controller.di_ref_dt=backward_difference --at {when}`; no results written"
        in message
    )


def test_a_blow_up_of_a_stable_loop_says_so_too(tmp_path: Path) -> None:
    # a 1 VA base at 380 V: the filter capacitors alone draw over 1000 pu at steady state
    args = ["run", str(THREE_DG), "-o", str(tmp_path), "--t-end", "0.1", "--no-plots"]
    result = runner.invoke(app, [*args, "--set", "base.s_base=1"])
    assert result.exit_code == 1, result.output
    assert "exceeds 1000 pu; the sampled closed loop" in result.stderr
    assert "is stable (largest |lambda| = 0.9999" in result.stderr
    assert list(tmp_path.iterdir()) == []


def test_the_radius_is_printed_so_that_it_never_reads_as_one() -> None:
    from mgsim.divergence import radius_text as _radius_text

    assert _radius_text(1.1234) == "1.12"
    assert _radius_text(0.99998) == "0.99998"
    assert float(_radius_text(1 + 3e-9)) > 1.0
    assert _radius_text(1.0) == "1"
