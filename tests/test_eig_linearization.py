"""The linearized closed-loop map of ``mgsim eig`` against the true nonlinear one-sample map.

``mgsim eig`` (:func:`mgsim.analysis.eigen.closed_loop_matrix`) linearizes constant-power
loads at the operating point and returns the scaled one-sample map ``Phi~`` (acting on
``X / model.scale``). Here it is checked independently: the engine's constant-power path
(:class:`mgsim.engine.nonlinear.PerSamplePath`, advanced by exactly one sample) is
differentiated by central finite differences at the steady state
(:func:`mgsim.engine.steady.steady_state`), column by column in the same scaled coordinates::

    J[:, j] = (F(X* + d s_j e_j) - F(X* - d s_j e_j)) / s / (2 d),   d = 2e-5 pu.

Error budget of ``J`` against the exact Jacobian (entries of ``Phi~`` are up to about 8):

* engine discretization: the engine's map is itself an approximation (load current on a
  chord, Richardson-extrapolated), whose Jacobian differs from the exact one by about
  1.3e-7 at the default 8 sub-steps, falling 16x per doubling (fourth order). The finite
  differences therefore use ``substeps=32``: about 5e-10 (measured below on the
  constant-impedance loop, whose exact map is known).
* truncation: ``c d^2`` with ``c`` about 0.6 (the curvature of ``P / |v|``: 6e-7 measured at
  ``d = 1e-3``, 6e-9 at 1e-4), i.e. about 2.5e-10 at ``d = 2e-5``.
* noise: the per-sub-step load iteration stops at 1e-13 ``i_base`` and the states carry
  round-off; measured as about ``1e-14 / d``, i.e. about 5e-10.

Sum about 1.3e-9 (largest entry difference measured: 1.6e-9), so entries must agree to
``TOL = 1e-8``. A linearization mistake is far larger: treating the constant-power loads as
constant impedances changes ``Phi~`` by 0.36 to 0.51, and the t = 0 map differs from the
t = 1 s map by 0.05. Eigenvalues are compared with the first-order bound
``|d lambda_k| <= kappa_k ||J - Phi~||_2`` (``kappa_k = 1 / |l_k^H r_k|``, unit vectors;
the loop is strongly non-normal, ``kappa`` up to about 400), with a factor 2 of margin
(measured ratios are at most 0.5).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from numpy.typing import NDArray
from support import bundled

from mgsim.analysis.eigen import closed_loop_matrix
from mgsim.api import build_model
from mgsim.assembly import Model
from mgsim.engine.linear import scaled_map
from mgsim.engine.nonlinear import PerSamplePath
from mgsim.engine.steady import steady_state

Array = NDArray[np.float64]

ROOT = Path(__file__).resolve().parent.parent
SCENARIOS = ROOT / "scenarios"

STEP = 2e-5
"""Finite-difference step [pu of each state's scale]."""

SUBSTEPS = 32
"""Engine sub-steps for the differentiated map (the default 8 leaves a 1.3e-7 floor)."""

TOL = 1e-8
"""Largest allowed ``|J - Phi~|`` entry (scaled coordinates); see the module docstring."""

CP_CASES = [
    ("three_dg.yaml", ("buses[0].load.model=constant_power", "buses[0].load.Q=0.2")),
    ("three_dg.yaml", ("buses[0].load.model=constant_power", "buses[2].load.model=constant_power")),
    ("three_dg_pi.yaml", ("buses[0].load.model=constant_power", "buses[0].load.Q=0.2")),
    (
        "three_dg_pi.yaml",
        ("buses[0].load.model=constant_power", "buses[2].load.model=constant_power"),
    ),
]


def _model(name: str, sets: tuple[str, ...] = ()) -> Model:
    return build_model(bundled(name, *sets))


def _one_sample(model: Model, X: Array) -> Array:
    """The engine's constant-power path advanced one sample from ``X`` [SI], loads and
    references of sample 0."""
    _, X1 = PerSamplePath(model, substeps=SUBSTEPS).advance(X, 0, 1, np.array([0, 1]))
    return X1


def _fd_jacobian(model: Model, X: Array) -> Array:
    """Central-difference Jacobian of :func:`_one_sample` at ``X``, on the scaled state."""
    sc = model.scale
    J = np.empty((model.size, model.size))
    for j in range(model.size):
        e = np.zeros(model.size)
        e[j] = STEP * sc[j]
        J[:, j] = (_one_sample(model, X + e) - _one_sample(model, X - e)) / sc / (2.0 * STEP)
    return J


def _shifted(model: Model, time: float) -> Model:
    """The model with sample ``round(time / T_s)`` moved to sample 0: loads and the
    references in effect there, so that ``steady_state`` and the per-sample path (which start at
    sample 0) see the operating point that ``mgsim eig --at time`` uses."""
    k = round(time / model.T_s)
    idx = int(model.reference_index(np.array([k]))[0])
    loads = dataclasses.replace(model.loads, knots_k=tuple(kk - k for kk in model.loads.knots_k))
    schedule = dataclasses.replace(
        model.schedule, apply_k=np.zeros(1, dtype=np.int64), n_samples=1, changes=()
    )
    return dataclasses.replace(model, loads=loads, updates=model.updates[idx:], schedule=schedule)


def _check_against_fd(model: Model, Phi: Array) -> float:
    """Assert ``Phi`` matches the finite-difference Jacobian at the model's steady state
    (entries and eigenvalues); return the largest entry difference."""
    X = steady_state(model)
    residual = np.max(np.abs(_one_sample(model, X) - X) / model.scale)
    assert residual < 1e-12, residual  # it is the engine's fixed point
    J = _fd_jacobian(model, X)
    E = J - Phi
    worst = float(np.max(np.abs(E)))
    assert worst < TOL, worst
    lam, vl, vr = scipy.linalg.eig(Phi, left=True, right=True)
    kappa = 1.0 / np.abs(np.sum(vl.conj() * vr, axis=0))
    bound = 2.0 * kappa * np.linalg.norm(E, 2) + 1e-13
    lam_fd = np.linalg.eigvals(J)
    dist = np.array([np.min(np.abs(lam_fd - x)) for x in lam])
    assert np.all(dist <= bound), np.max(dist / bound)
    radius = abs(float(np.max(np.abs(lam_fd))) - float(np.max(np.abs(lam))))
    assert radius < 1e-7, radius
    return worst


@pytest.mark.parametrize(("name", "sets"), CP_CASES)
@pytest.mark.slow
def test_linearization_matches_finite_differences_of_the_engine(
    name: str, sets: tuple[str, ...]
) -> None:
    model = _model(name, sets)
    assert model.loads.nonlinear
    Phi = closed_loop_matrix(model, 0.0)
    _check_against_fd(model, Phi)
    # the check discriminates: the same loads as constant impedances give another map
    linear = _model(name, tuple(s.replace("constant_power", "constant_impedance") for s in sets))
    assert float(np.max(np.abs(closed_loop_matrix(linear, 0.0) - Phi))) > 1e3 * TOL


def test_linearization_after_a_load_step_and_reference_update() -> None:
    """``--at 1.0``: past the 0.5 s load step and the secondary update it triggers."""
    model = _model("three_dg.yaml", CP_CASES[1][1])
    assert len(model.updates) == 2 and model.apply_k[1] < round(1.0 / model.T_s)
    Phi = closed_loop_matrix(model, 1.0)
    assert float(np.max(np.abs(closed_loop_matrix(model, 0.0) - Phi))) > 1e3 * TOL
    _check_against_fd(_shifted(model, 1.0), Phi)


@pytest.mark.parametrize("name", ["three_dg.yaml", "three_dg_pi.yaml"])
def test_constant_impedance_loop_is_the_exact_map(name: str) -> None:
    """All loads linear: ``mgsim eig`` uses the exact sampled map; the load-linearization path
    (forced by a zero-power constant-power load, which draws no current) reproduces it; and
    the finite-difference Jacobian of the engine's nonlinear path matches it to ``TOL``
    (the harness's own error, with no linearization involved)."""
    model = _model(name)
    assert not model.loads.nonlinear
    exact = scaled_map(model, 0, model.references(np.array([0]))[0])[:-1, :-1]
    Phi = closed_loop_matrix(model, 0.0)
    assert np.array_equal(Phi, exact)
    zero = ("buses[1].load.P=0",)
    linear = closed_loop_matrix(_model(name, zero), 0.0)
    forced = _model(name, (*zero, "buses[1].load.model=constant_power"))
    assert forced.loads.nonlinear
    assert float(np.max(np.abs(closed_loop_matrix(forced, 0.0) - linear))) <= 1e-12
    _check_against_fd(model, Phi)
