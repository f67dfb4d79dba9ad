"""Errors shared by layers that cannot import each other: the operating point not found."""

from __future__ import annotations


class SteadyStateError(ArithmeticError):
    """No operating point was found for the initial loads and references (the engine's
    steady state, :mod:`mgsim.engine.steady`, or the secondary control's AC power flow,
    :mod:`mgsim.secondary.ac_power_flow`)."""
