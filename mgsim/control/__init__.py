"""Primary controllers behind one small interface, registered by ``kind``."""

from mgsim.control.base import ControlLaw, MeasurementIndex, build_control_law

__all__ = ["ControlLaw", "MeasurementIndex", "build_control_law"]
