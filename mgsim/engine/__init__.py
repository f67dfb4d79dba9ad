"""Exact sampled-data engine: the plant advanced exactly over each T_s, control once per sample."""

from mgsim.engine.run import SimulationError, simulate

__all__ = ["SimulationError", "simulate"]
