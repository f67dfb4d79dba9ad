"""Primary controllers behind one small interface, registered by ``kind``.

Importing the package registers the built-in laws (each module registers itself with
:func:`mgsim.control.base.register`; the registry never imports a law by name).
"""

from mgsim.control import consensus_fbl, pi
from mgsim.control.assembly import build_primary_law
from mgsim.control.base import ControlLaw, MeasurementIndex, build_control_law

__all__ = [
    "ControlLaw",
    "MeasurementIndex",
    "build_control_law",
    "build_primary_law",
    "consensus_fbl",
    "pi",
]
