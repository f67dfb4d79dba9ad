"""The public API: ``load_scenario -> build_model -> simulate -> Results``."""

from mgsim.engine.run import SimulationError, simulate
from mgsim.model.model import Model, build_model
from mgsim.results import Results, write_results
from mgsim.scenario.loader import InputError, load_scenario

__all__ = [
    "InputError",
    "Model",
    "Results",
    "SimulationError",
    "build_model",
    "load_scenario",
    "simulate",
    "write_results",
]
