"""No numpy or matplotlib warning reaches the user (issue 14, item 6): hostile but valid cases
(near the physical bounds, diverging runs, numerical failures) through ``mgsim run`` and
``mgsim eig`` in a fresh process, with Python's default warning filters, print no
``Warning`` and no traceback on stderr."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
S = ROOT / "scenarios"

CASES = [
    # diverging (the run ends below the bound: a warning of mgsim, not of numpy)
    ("three_dg.yaml", ("controller.consensus_sign=plus",), 0),
    # numerical failures: overflow inside the run, then the eigenvalues of the failed loop
    ("three_dg.yaml", ("controller.consensus_sign=plus", "controller.a_ij=1000"), 1),
    ("three_dg.yaml", ("controller.K_v=1e7",), 1),
    ("six_dg_inverter.yaml", ("controller.di_ref_dt=backward_difference",), 1),
    ("three_dg.yaml", ("base.v_ll_rms=1e6 V",), 1),
    (
        "three_dg.yaml",
        ("simulation.control=continuous", "controller.consensus_sign=plus", "controller.a_ij=1000"),
        1,
    ),
    # constant-power loads whose iteration does not converge
    ("three_dg_mixed.yaml", ("buses[2].load.model=constant_power", "buses[2].load.Q=50"), 1),
    # near the bounds, and still running
    ("three_dg.yaml", ("dgs[0].filter.r=1e6 ohm",), 0),
    ("three_dg.yaml", ("simulation.T_s=1",), 0),
]


def _mgsim(*args: str) -> subprocess.CompletedProcess[str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONWARNINGS"}
    return subprocess.run(
        [sys.executable, "-m", "mgsim", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env={**env, "MPLBACKEND": "Agg"},
        check=False,
    )


def _clean(err: str) -> bool:
    return "Warning" not in err and "warning:" not in err.lower() and "Traceback" not in err


def _sets(sets: tuple[str, ...]) -> list[str]:
    return [a for s in sets for a in ("--set", s)]


def test_a_numerical_failure_prints_no_numpy_warning(tmp_path: Path) -> None:
    sets = _sets(("controller.consensus_sign=plus", "controller.a_ij=1000"))
    proc = _mgsim("run", str(S / "three_dg.yaml"), *sets, "-o", str(tmp_path))
    assert proc.returncode == 1, proc.stderr
    assert "numerical failure" in proc.stderr and _clean(proc.stderr), proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize(("name", "sets", "code"), CASES)
def test_hostile_cases_print_no_warning(
    tmp_path: Path, name: str, sets: tuple[str, ...], code: int
) -> None:
    run = _mgsim("run", str(S / name), *_sets(sets), "-o", str(tmp_path))  # with figures
    assert run.returncode == code, run.stderr
    err = run.stderr.replace("warning: the run diverges", "")  # mgsim's own verdict
    assert _clean(err), run.stderr
    eig = _mgsim("eig", str(S / name), *_sets(sets))
    assert eig.returncode == 0, eig.stderr
    assert _clean(eig.stderr), eig.stderr


@pytest.mark.slow
def test_a_sweep_and_loci_over_failing_points_print_no_warning(tmp_path: Path) -> None:
    """Points that overflow (10 of 11 fail numerically) in the sweep's workers and figures,
    and the eigenvalue loci of the same grid."""
    grid = [*_sets(("controller.consensus_sign=plus",)), "--aij", "0:1000:100"]
    sweep = _mgsim("sweep", str(S / "three_dg.yaml"), *grid, "-o", str(tmp_path / "s"))
    assert sweep.returncode == 0, sweep.stderr
    assert "point 10 failed: numerical failure" in sweep.stderr and _clean(sweep.stderr)
    eig = _mgsim("eig", str(S / "three_dg.yaml"), *grid, "-o", str(tmp_path / "e"))
    assert eig.returncode == 0 and _clean(eig.stderr), eig.stderr
