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
from mgsim.physics.backend import Backend, Matrix, is_sparse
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
class ReferenceStage:
    """A law's current reference and what depends on it, so that a limiter can act on it.

    ``i* = R y + R_z z`` [A]; replacing it by a limited ``i*_lim`` changes the output by
    ``D_s (i*_lim - i*)`` and the state update by ``F_s (i*_lim - i*)``. While a DG's
    reference is limited, the feedforward rows ``D_r y + D_r_z z`` of its output are left
    out (the analytic ``L_f di*/dt``: the limited reference has no such rate; ``D_r_z``
    reads received rates from registers), and its states ``windup == DG index`` hold
    instead of integrating (anti-windup of an outer integrator).
    """

    R: Matrix
    R_z: Matrix
    D_s: Matrix
    F_s: Matrix
    D_r: Matrix
    windup: NDArray[np.intp]
    D_r_z: Matrix | None = None


@dataclass(frozen=True)
class ControlLaw:
    """A sampled linear control law (see the module docstring).

    Attributes
    ----------
    kind
        Controller kind (the scenario's ``controller.kind``).
    D, D_z
        Output matrices, shapes ``(2n, ny)`` and ``(2n, nz)``; numpy arrays, or scipy CSR
        arrays for a sparse plant (:attr:`sparse`).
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
    stage
        The current reference and its effect, for the inverter limiters (None: the law
        cannot be limited, e.g. with link delays).
    """

    kind: str
    D: Matrix
    D_z: Matrix
    F: Matrix
    F_z: Matrix
    blocks: tuple[str, ...]
    units: tuple[str, ...] = ()
    owners: tuple[tuple[str, ...], ...] = ()
    stage: ReferenceStage | None = None

    @property
    def nz(self) -> int:
        """Number of controller states."""
        return int(self.F_z.shape[0])

    @property
    def sparse(self) -> bool:
        """Whether the matrices are sparse."""
        return is_sparse(self.D)


@dataclass(frozen=True)
class Selectors:
    """Constant matrices shared by the controllers (all ``(2n, nx)`` or ``(2n, 2n)``).

    ``S_v x = [v_od; v_oq]``, ``S_ia x = [i_ad; i_aq]``, ``S_lb x = [E i_ld; E i_lq]`` (line
    current leaving each bus), ``J [a_d; a_q] = [a_q; -a_d]`` (the dq cross-coupling).
    """

    S_v: Matrix
    S_ia: Matrix
    S_lb: Matrix
    J: Matrix
    C: Matrix
    L: Matrix
    R: Matrix


def selectors(plant: Plant) -> Selectors:
    """Build the selector matrices of a plant (sparse for a sparse plant)."""
    n, nx, lay = plant.n, plant.nx, plant.layout
    mx = Backend(plant.sparse)
    top = plant.topology
    idx = np.arange(n)

    def pick(dn: str, qn: str) -> Matrix:
        cols = np.concatenate([lay.indices(dn), lay.indices(qn)])
        return mx.from_entries(np.arange(2 * n), cols, np.ones(2 * n), (2 * n, nx))

    m = plant.m
    d_cols, q_cols = lay.indices("i_ld"), lay.indices("i_lq")
    S_lb = mx.from_entries(
        np.concatenate([top.line_from, top.line_to, n + top.line_from, n + top.line_to]),
        np.concatenate([d_cols, d_cols, q_cols, q_cols]),
        np.tile(np.concatenate([np.ones(m), -np.ones(m)]), 2),
        (2 * n, nx),
    )
    J = mx.from_entries(
        np.concatenate([idx, n + idx]),
        np.concatenate([n + idx, idx]),
        np.concatenate([np.ones(n), -np.ones(n)]),
        (2 * n, 2 * n),
    )
    return Selectors(
        S_v=pick("v_od", "v_oq"),
        S_ia=pick("i_ad", "i_aq"),
        S_lb=S_lb,
        J=J,
        C=mx.diag(np.tile(plant.C_f, 2)),
        L=mx.diag(np.tile(plant.L_f, 2)),
        R=mx.diag(np.tile(plant.r_f, 2)),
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
