"""The exponential Rosenbrock-Euler step (mgsim/physics/exp_rosenbrock.py): exact on an affine
system (against the matrix exponential's closed form), and second order on a genset against
an infinite bus (against solve_ivp Radau at 1e-12): the error table over sub-steps."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from test_genset import GENROU, SMIB

from mgsim.physics.exp_rosenbrock import advance, fd_jacobian
from mgsim.physics.genset import Genset
from mgsim.physics.machine import SixthOrder
from mgsim.physics.machine_controls import SEXS, TGOV1

Array = NDArray[np.float64]


def test_exact_on_an_affine_system() -> None:
    """``dx/dt = A x + b`` (stiff, non-normal): one step of 1e-3 s is
    ``e^{Ah} x + A^{-1} (e^{Ah} - I) b``, to round-off."""
    rng = np.random.default_rng(2)
    A = rng.normal(size=(12, 12)) * 50 - np.diag(rng.uniform(100, 5000, 12))
    b = rng.normal(size=12)
    x0 = rng.normal(size=12)
    h = 1e-3
    E = scipy.linalg.expm(A * h)
    want = E @ x0 + np.linalg.solve(A, (E - np.eye(12)) @ b)
    got = advance(lambda x: A @ x + b, lambda x: A, x0, h, 1)
    assert np.max(np.abs(got - want)) < 1e-12 * np.max(np.abs(want))


def test_second_order_on_a_genset_against_radau() -> None:
    """Sixth order with governor and exciter on the single-machine network, from a speed
    1 % high, 0.04 s: errors against Radau fall by 4 per halving of the step (order 2), and
    at 1e-4 s (one control sample) are below 1e-6 pu."""
    smib = SMIB(Genset(SixthOrder(GENROU), TGOV1(), SEXS()), 1.02 * np.exp(0.25j))
    x0 = smib.x0.copy()
    x0[7] += 0.01

    def f(x: Array) -> Array:
        return smib.rates(0.0, x)

    scale = np.ones(len(x0))
    jac = lambda x: fd_jacobian(f, x, scale)  # noqa: E731
    T = 0.04
    ref = solve_ivp(lambda t, x: f(x), (0, T), x0, method="Radau", rtol=1e-12, atol=1e-14).y[:, -1]
    errors = {}
    for h in (4e-4, 2e-4, 1e-4):
        x = x0
        for _ in range(round(T / h)):
            x = advance(f, jac, x, h, 1)
        errors[h] = float(np.max(np.abs(x - ref)))
    assert errors[1e-4] < 1e-6, errors
    for coarse, fine in ((4e-4, 2e-4), (2e-4, 1e-4)):
        assert errors[coarse] / errors[fine] == pytest.approx(4.0, rel=0.35), errors
