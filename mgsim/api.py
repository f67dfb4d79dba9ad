"""The public API: ``load_scenario -> build_model -> simulate -> Results``."""

from mgsim.assembly import Model, build_model
from mgsim.engine.run import SimulationError, simulate
from mgsim.results import Results, results_metrics
from mgsim.results_file import Provenance, write_results
from mgsim.scenario.loader import InputError, load_scenario

__all__ = [
    "InputError",
    "Model",
    "Provenance",
    "Results",
    "SimulationError",
    "build_model",
    "load_scenario",
    "results_metrics",
    "simulate",
    "write_results",
]
