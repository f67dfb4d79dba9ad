"""The compiled constant-power kernel (mgsim/engine/cpl_kernel.py) against the numpy version
(mgsim/engine/cpl_numpy.py), sample by sample and over whole runs with a load step, and the
switch between them (numba optional, ``MGSIM_NO_NUMBA``)."""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

import mgsim.engine.cpl_numpy as cpl_numpy
import mgsim.engine.nonlinear as nonlinear
from mgsim.assembly import Model, build_model
from mgsim.engine.cpl_loads import LoadParams, load_params
from mgsim.engine.nonlinear import ConvergenceError, PerSamplePath
from mgsim.engine.run import simulate
from mgsim.engine.steady import steady_state
from mgsim.scenario.loader import load_scenario, parse_override

Array = NDArray[np.float64]
CPL = "buses[0].load.model=constant_power"
SHORT = ("simulation.horizon=0.04 s", "events[0].time=0.01 s")  # 400 samples, step at 100
CASES = {
    "three_dg, one constant-power bus": ("three_dg.yaml", (CPL, *SHORT)),
    "three_dg, two": ("three_dg.yaml", (CPL, "buses[1].load.model=constant_power", *SHORT)),
    # the step at the impedance load of B1: the kernel redoes its elimination once
    "three_dg, at B2": ("three_dg.yaml", ("buses[1].load.model=constant_power", *SHORT)),
    # a load step at B1 and a ramp at B2 (impedance: the kernel re-reduces every sample)
    "six_dg, one": (
        "six_dg_inverter.yaml",
        (CPL, *SHORT, "events[1].start=0.02 s", "events[1].end=0.03 s"),
    ),
    "three_dg_pi, one (controller states)": ("three_dg_pi.yaml", (CPL, *SHORT)),
}


def _model(root: Path, name: str, sets: tuple[str, ...]) -> Model:
    sc = load_scenario(root / "scenarios" / name, overrides=tuple(parse_override(s) for s in sets))
    return build_model(sc)


def _inputs(model: Model) -> tuple[Array, LoadParams]:
    """References [V] and load settings of every sample of the run."""
    ks = np.arange(model.n_samples)
    P, Q = model.loads.powers(ks)
    R = model.references(ks)
    return R, load_params(model, P, Q, R)


def _numpy_run(plan: cpl_numpy.Plan, X: Array, R: Array, prm: LoadParams) -> tuple[Array, int]:
    """cpl_numpy.step sample after sample: the states and the failed sample (or -1)."""
    out = np.full((len(R), len(X)), np.nan)
    for i in range(len(R)):
        X1 = cpl_numpy.step(plan, X, R[i], prm, i)
        if X1 is None:
            return out, i
        out[i] = X = X1
    return out, -1


@pytest.fixture(params=list(CASES), ids=list(CASES))
def case(request: pytest.FixtureRequest, root: Path) -> Model:
    name, sets = CASES[request.param]
    return _model(root, name, sets)


def test_each_sample_matches_numpy(case: Model) -> None:
    """From the numpy path's state at every sample (a load step at sample 100), one kernel
    sample agrees with one numpy sample to 1e-12 of the state (per unit, at least 1 pu):
    measured 2e-15 to 7e-15."""
    ck = importlib.import_module("mgsim.engine.cpl_kernel")  # numba: the dev extra
    model = case
    plan = PerSamplePath(model).plan
    X0 = steady_state(model)
    R, prm = _inputs(model)
    ref, failed = _numpy_run(plan, X0, R, prm)
    assert failed == -1
    kernel = ck.prepare(plan)
    starts = np.vstack([X0, ref[:-1]])
    worst = 0.0
    for i in range(len(R)):
        one = load_params(model, *model.loads.powers(np.array([i])), R[i : i + 1])
        got, failed = ck.run(kernel, starts[i], R[i : i + 1], one)
        assert failed == -1
        size = np.maximum(1.0, np.abs(ref[i]) / model.scale)
        worst = max(worst, float(np.max(np.abs(got[0] - ref[i]) / model.scale / size)))
    assert worst < 1e-12, worst


def test_a_run_matches_numpy(case: Model) -> None:
    """400 samples in one kernel call against numpy's, through the load step: the two drift
    apart only by round-off, which the FBL loop amplifies (one ulp of noise per sample moves
    the numpy path itself by 2-3e-12 pu over these samples): measured 1e-14 (PI) to 1.8e-11
    pu (six_dg); the step moves the states by up to 2 pu."""
    ck = importlib.import_module("mgsim.engine.cpl_kernel")  # numba: the dev extra
    model = case
    plan = PerSamplePath(model).plan
    X0 = steady_state(model)
    R, prm = _inputs(model)
    ref, _ = _numpy_run(plan, X0, R, prm)
    got, failed = ck.run(ck.prepare(plan), X0, R, prm)
    assert failed == -1
    assert np.max(np.abs(ref - X0) / model.scale) > 0.04  # the step moves the loop
    assert np.max(np.abs(got - ref) / model.scale) < 1e-10


@pytest.mark.parametrize("use_kernel", [True, False], ids=["kernel", "numpy"])
def test_non_convergence_names_the_sample(
    root: Path, monkeypatch: pytest.MonkeyPatch, use_kernel: bool
) -> None:
    """With one Newton iteration allowed, the first sample that needs two (the load step at
    sample 100) stops the run; both paths name it, and simulate's error gives its time."""
    if use_kernel:
        ck = importlib.import_module("mgsim.engine.cpl_kernel")  # numba: the dev extra
    monkeypatch.setattr(nonlinear, "USE_KERNEL", use_kernel)
    model = _model(root, *CASES["three_dg, one constant-power bus"])
    path = PerSamplePath(model)
    path.plan = dataclasses.replace(path.plan, max_iterations=1)
    X0 = steady_state(model)
    R, prm = _inputs(model)
    _, failed = _numpy_run(path.plan, X0, R, prm)
    assert failed == 100
    if use_kernel:
        assert ck.run(ck.prepare(path.plan), X0, R, prm)[1] == failed
    with pytest.raises(ConvergenceError) as err:
        path.advance(X0, 0, model.n_samples, np.arange(model.n_samples + 1))
    assert err.value.k == failed
    # from sample 90: the same sample, counted from the start of the run
    X90, _ = path.advance(X0, 0, 90, np.array([90]))
    with pytest.raises(ConvergenceError) as err:
        path.advance(X90[0], 90, model.n_samples, np.arange(model.n_samples + 1))
    assert err.value.k == failed


def test_the_numpy_path_can_be_forced(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """``MGSIM_NO_NUMBA=1`` runs the numpy version (the fallback where numba is missing); a
    run over three chunks of samples gives the kernel's states to round-off."""
    sets = (CPL, "simulation.horizon=0.12 s", "events[0].time=0.06 s")
    model = _model(root, "three_dg.yaml", sets)
    monkeypatch.setenv(nonlinear.NO_NUMBA_ENV, "1")
    assert nonlinear.kernel() is None
    slow = simulate(model)
    monkeypatch.delenv(nonlinear.NO_NUMBA_ENV)
    assert nonlinear.kernel() is not None, "numba comes with the dev extra (make test)"
    fast = simulate(model)
    assert np.max(np.abs(fast.x - slow.x) / model.plant.scale) < 1e-10
    monkeypatch.setenv(nonlinear.NO_NUMBA_ENV, "0")  # "0" leaves the kernel on
    assert nonlinear.kernel() is not None
