"""The periodic steady state of the switch-level loop (``simulation.switching.start:
periodic``).

With the loads and references of ``t = 0`` held, the switch-level closed loop is periodic:
its modulator repeats when the frame has turned a whole number of times at a sample, after
``L`` samples with ``f_nominal T_s L`` an integer (10 kHz sampling and 60 Hz: ``L = 500``,
three cycles). The periodic steady state is a fixed point of the map ``P`` over those ``L``
samples. ``P`` is smooth (the switching instants move smoothly with the state while no duty
ratio clips) and nearly affine, so a chord iteration converges: the Jacobian of ``P`` once,
by central differences in per-unit states, then ``X <- X - (J - I)^-1 (P(X) - X)``; the
Jacobian is taken again if the residual stops falling.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.switching import SwitchingPath
from mgsim.schedule.schedule import Segment

Array = NDArray[np.float64]

MAX_PERIOD_SAMPLES = 20_000
"""Longest common period searched for [samples]."""

TOLERANCE_PU = 1e-11
"""Residual ``max |P(X) - X|`` [pu] at which the iteration stops."""

STEP_PU = 1e-6
"""Finite-difference step of the Jacobian [pu]."""


class PeriodicStartError(ArithmeticError):
    """No periodic steady state was found (or the loop has no common period)."""


@dataclass(frozen=True)
class PeriodicStart:
    """The periodic steady state and how it was found."""

    X: Array
    """The state at sample 0 [SI]."""
    period: int
    """Common period [samples]."""
    iterations: int
    residual: float
    """``max |P(X) - X|`` [pu]."""
    distance: float
    """``max |X - X_averaged|`` [pu]: how far the averaged steady state is from it."""


def common_period(f_nominal: float, T_s: float) -> int:
    """Samples ``L`` after which the frame has turned a whole number of times.

    Raises
    ------
    PeriodicStartError
        If there is none up to :data:`MAX_PERIOD_SAMPLES`.
    """
    turns = Fraction(f_nominal * T_s).limit_denominator(MAX_PERIOD_SAMPLES)
    L = turns.denominator
    if abs(L * f_nominal * T_s - turns.numerator) > 1e-9:
        raise PeriodicStartError(
            f"f_nominal T_s = {f_nominal * T_s:.9g} turns per sample has no common period of "
            f"at most {MAX_PERIOD_SAMPLES} samples: start 'averaged'"
        )
    return L


MAX_JACOBIANS = 3
"""Jacobians of the period map taken at most (each costs two period maps per state)."""


def periodic_start(model: Model, X_averaged: Array, max_iter: int = 12) -> PeriodicStart:
    """The periodic steady state near the averaged one ``X_averaged`` [SI].

    Raises
    ------
    PeriodicStartError
        Without a common period, or when the iteration does not converge.
    """
    L = common_period(model.scenario.base.f_nominal, model.T_s)
    path, scale = SwitchingPath(model), model.scale
    seg = Segment(first=0, last=L)
    none = np.zeros(0, dtype=np.int64)

    def period_map(X: Array) -> Array:
        return path.advance(np.append(X, 1.0), seg, none)[1][:-1]

    X = X_averaged / scale
    jac: Array | None = None
    residual, last, taken = np.inf, np.inf, 0
    for it in range(1, max_iter + 1):
        if jac is None:
            if taken == MAX_JACOBIANS:
                break
            taken += 1
            jac = np.column_stack([
                (period_map(X + STEP_PU * e) - period_map(X - STEP_PU * e)) / (2 * STEP_PU)
                for e in np.eye(len(X))
            ])  # fmt: skip
        r = period_map(X) - X
        residual = float(np.abs(r).max())
        if residual < TOLERANCE_PU:
            return PeriodicStart(X * scale, L, it, residual, _distance(X, X_averaged / scale))
        if residual > 0.5 * last:
            jac = None  # the chord has stopped paying: a fresh Jacobian next time
        last = residual
        X = X - np.linalg.solve(jac - np.eye(len(X)), r) if jac is not None else X
    raise PeriodicStartError(
        f"no periodic steady state found near the averaged one (residual {residual:.3g} pu "
        f"after {it} iterations): the switch-level loop may not hold this operating point; "
        "start 'averaged'"
    )


def _distance(X: Array, X_averaged: Array) -> float:
    return float(np.abs(X - X_averaged).max())
