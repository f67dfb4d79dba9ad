"""Parameter sweeps: a grid of scenario copies run batched, on a local or Dask executor.

:func:`mgsim.sweep.plan.make_plan` reads and validates every point,
:func:`mgsim.sweep.run.run_sweep` runs them and writes the sweep file
(:mod:`mgsim.sweep.store`), ``summary.csv`` and the figures (:mod:`mgsim.sweep.report`).
"""

from mgsim.sweep.plan import SweepPlan, make_plan
from mgsim.sweep.run import SweepOutcome, run_sweep

__all__ = ["SweepOutcome", "SweepPlan", "make_plan", "run_sweep"]
