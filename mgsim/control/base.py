"""The primary-control interface: a linear, sampled control law on the measurements.

Every primary controller is evaluated once per control sample ``k`` on the measurement
vector ``y_k = [x_k; i_L,k; di_L/dt_k; r_k]`` (plant states [SI], load currents [A], their
rate along the model [A/s], bus-voltage references ``[v_d*; v_q*]`` [V]) and its own states
``z_k``::

    u_k     = D y_k + D_z z_k          (inverter voltages [v_ad; v_aq] [V], held over T_s)
    z_{k+1} = F y_k + F_z z_k

Both eqs (12)-(17) and the cascaded PI are of this form; nonlinearity, where there is any,
lives in the loads, which the engine turns into measurements.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.plant import Plant
from mgsim.scenario.control import ConsensusFBL, PIControl

Array = NDArray[np.float64]


@dataclass(frozen=True)
class MeasurementIndex:
    """Offsets of the parts of the measurement vector ``y``."""

    nx: int
    n: int

    @property
    def size(self) -> int:
        """Length of ``y``."""
        return self.nx + 6 * self.n

    @property
    def x(self) -> slice:
        """Plant states."""
        return slice(0, self.nx)

    @property
    def i_load(self) -> slice:
        """Load currents ``[i_Ld; i_Lq]``."""
        return slice(self.nx, self.nx + 2 * self.n)

    @property
    def di_load(self) -> slice:
        """Load-current rates."""
        return slice(self.nx + 2 * self.n, self.nx + 4 * self.n)

    @property
    def ref(self) -> slice:
        """Bus-voltage references ``[v_d*; v_q*]``."""
        return slice(self.nx + 4 * self.n, self.nx + 6 * self.n)


@dataclass(frozen=True)
class ControlLaw:
    """A sampled linear control law (see the module docstring).

    Attributes
    ----------
    kind
        Controller kind (the scenario's ``controller.kind``).
    D, D_z
        Output matrices, shapes ``(2n, ny)`` and ``(2n, nz)``.
    F, F_z
        State-update matrices, shapes ``(nz, ny)`` and ``(nz, nz)``.
    blocks
        Names of the controller-state blocks, in order.
    units
        Per block, ``"v"`` or ``"i"``: whether the block scales like a voltage (its
        per-unit base is V_base) or a current (I_base); used to scale the engine's state.
    owners
        Per block, the DGs that own its states (one state each); empty: every block has one
        state per DG, in DG order (what a builder returns for one controller on all DGs).
    """

    kind: str
    D: Array
    D_z: Array
    F: Array
    F_z: Array
    blocks: tuple[str, ...]
    units: tuple[str, ...] = ()
    owners: tuple[tuple[str, ...], ...] = ()

    @property
    def nz(self) -> int:
        """Number of controller states."""
        return int(self.F_z.shape[0])


@dataclass(frozen=True)
class Selectors:
    """Constant matrices shared by the controllers (all ``(2n, nx)`` or ``(2n, 2n)``).

    ``S_v x = [v_od; v_oq]``, ``S_ia x = [i_ad; i_aq]``, ``S_lb x = [E i_ld; E i_lq]`` (line
    current leaving each bus), ``J [a_d; a_q] = [a_q; -a_d]`` (the dq cross-coupling).
    """

    S_v: Array
    S_ia: Array
    S_lb: Array
    J: Array
    C: Array
    L: Array
    R: Array


def selectors(plant: Plant) -> Selectors:
    """Build the selector matrices of a plant."""
    n, nx, lay = plant.n, plant.nx, plant.layout
    E = plant.topology.incidence

    def pick(dn: str, qn: str) -> Array:
        s = np.zeros((2 * n, nx))
        s[np.arange(n), np.arange(nx)[lay[dn]]] = 1.0
        s[n + np.arange(n), np.arange(nx)[lay[qn]]] = 1.0
        return s

    S_lb = np.zeros((2 * n, nx))
    S_lb[:n, lay["i_ld"]] = E
    S_lb[n:, lay["i_lq"]] = E
    eye = np.eye(n)
    J = np.block([[np.zeros((n, n)), eye], [-eye, np.zeros((n, n))]])
    return Selectors(
        S_v=pick("v_od", "v_oq"),
        S_ia=pick("i_ad", "i_aq"),
        S_lb=S_lb,
        J=J,
        C=np.diag(np.tile(plant.C_f, 2)),
        L=np.diag(np.tile(plant.L_f, 2)),
        R=np.diag(np.tile(plant.r_f, 2)),
    )


Builder = Callable[[Plant, ConsensusFBL | PIControl, float], ControlLaw]
_REGISTRY: dict[str, Builder] = {}


def register(kind: str) -> Callable[[Builder], Builder]:
    """Register a control-law builder for a scenario controller ``kind``."""

    def deco(fn: Builder) -> Builder:
        _REGISTRY[kind] = fn
        return fn

    return deco


def build_control_law(plant: Plant, spec: ConsensusFBL | PIControl, T_s: float) -> ControlLaw:
    """Build the control law of one primary controller acting on every DG.

    Parameters
    ----------
    plant
        The assembled plant.
    spec
        The scenario's ``controller``.
    T_s
        Control sample time [s].
    """
    try:
        builder = _REGISTRY[spec.kind]
    except KeyError:
        raise ValueError(
            f"no control law is registered for controller kind {spec.kind!r}"
        ) from None
    return builder(plant, spec, T_s)
