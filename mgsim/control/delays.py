"""Transport delays on the primary consensus term, exact: shift registers of the messages.

With a delay of ``d`` samples on the link between DGs ``i`` and ``j``, DG ``i`` evaluates its
consensus term with its own error now and its neighbour's ``d`` samples old::

    sum_j a_ij (e_i(k) - e_j(k - d_ij))

A law built on the measurements ``y`` and the received messages ``w`` (``i* = K y + G w``,
:mod:`mgsim.control.consensus_fbl`) is closed here with the registers that hold what every
receiver got: per directed delayed link ``j -> i`` and message component, ``d`` states::

    s_1(k+1) = m_j(y_k),   s_l(k+1) = s_(l-1)(k),   w_ij(k) = s_d(k) = m_j(y_(k-d))

so the loop stays one linear sampled system (``mgsim eig`` sees the delay). The messages
are the sender's voltage error ``e_j = v_oj - v_oj*`` and, where the law differentiates
``i*`` along the model ('analytic'), its rate ``de_j/dt`` along the model at the sender's
sample (the rate of a delayed term is the delayed rate). Before the first sample the
registers hold the steady state, as every controller state does.

Register states are owned by the receiving DG: block ``rx_<component>``, one state per
link direction and age, named ``"DG1<DG2@3"`` (DG1 received from DG2, 3 samples old).
They keep shifting while a link is failed (its weight is zero then): when it is restored
the receiver holds what was sent in the last ``d`` samples, as a channel that kept
carrying the messages would.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.control.base import ControlLaw, MeasurementIndex, ReferenceStage
from mgsim.model.plant import Plant
from mgsim.physics.backend import Backend, Matrix

COMPONENTS = ("e_d", "e_q", "de_d", "de_q")
"""Message components: the voltage error, then its rate along the model (d, q)."""


@dataclass(frozen=True)
class DelayedLinks:
    """The directed links whose messages are received through states: receiver ``i``,
    sender ``j``, delay [samples], whether a lost message is replaced by a held one
    (``hold``) and whether it is lost on the samples of this law (``lost``)."""

    receiver: NDArray[np.intp]
    sender: NDArray[np.intp]
    delay: NDArray[np.intp]
    hold: NDArray[np.bool_]
    lost: NDArray[np.bool_]

    @property
    def count(self) -> int:
        """Number of directed links received through states."""
        return int(self.receiver.size)

    @property
    def slots(self) -> NDArray[np.intp]:
        """States per link and message component: its delay, plus one to hold [-]."""
        out: NDArray[np.intp] = (self.delay + self.hold).astype(np.intp)
        return out


def delayed_links(plant: Plant) -> DelayedLinks:
    """The directed links with a delay (``topology.comm_delay``) or a held message
    (``topology.comm_hold``), receiver-major; ``lost`` from ``topology.comm_lost``."""
    topo = plant.topology
    i, j = np.nonzero((topo.comm_delay > 0) | topo.comm_hold)
    return DelayedLinks(
        i.astype(np.intp),
        j.astype(np.intp),
        topo.comm_delay[i, j].astype(np.intp),
        topo.comm_hold[i, j].astype(bool),
        topo.comm_lost[i, j].astype(bool),
    )


def owner_dg(owner: str) -> str:
    """The DG that owns a controller state: itself, or a register's receiver
    (``"DG1<DG2@3"`` -> ``"DG1"``)."""
    return owner.split("<", 1)[0]


def local_weights(plant: Plant, links: DelayedLinks, factor: float) -> Matrix:
    """``A_del (x) I_2``: the consensus weights of the delayed directions [1/s], which the
    Laplacian of the undelayed law must not apply to current neighbour errors."""
    n = plant.n
    a = np.zeros((n, n))
    a[links.receiver, links.sender] = plant.topology.a_ij[links.receiver, links.sender] * factor
    mx = Backend(plant.sparse)
    return mx.kron_eye2(mx.from_dense(a))


def received_gain(plant: Plant, links: DelayedLinks, factor: float, sign: float) -> Matrix:
    """``G``, shape ``(2n, 2 links)``: the received errors ``[e_d; e_q]`` of every delayed
    link in ``i*`` of eq (14), ``-s C_i a_ij`` (the neighbour part of ``s C Lap(a) e``)."""
    n, m = plant.n, links.count
    a = plant.topology.a_ij[links.receiver, links.sender] * factor
    gain = -sign * plant.C_f[links.receiver] * a
    rows = np.concatenate([links.receiver, n + links.receiver])
    cols = np.arange(2 * m)
    return Backend(plant.sparse).from_entries(rows, cols, np.tile(gain, 2), (2 * n, 2 * m))


def message_rows(plant: Plant, links: DelayedLinks, rates: bool) -> Matrix:
    """The messages of every delayed link from the measurements, shape ``(c links, ny)``:
    ``e_j = v_oj - v_oj*`` (d, then q) and, with ``rates``, ``de_j/dt = (A x + B_L i_L)``
    rows of ``v_oj`` (the reference is constant between updates)."""
    return _message_rows(plant, links.sender, rates)


def _message_rows(plant: Plant, senders: NDArray[np.intp], rates: bool) -> Matrix:
    """:func:`message_rows` of the DGs ``senders`` (one row set per link)."""
    n, nx, m = plant.n, plant.nx, int(senders.size)
    mi = MeasurementIndex(nx, n)
    mx = Backend(plant.sparse)
    lay = plant.layout
    v_cols = [lay.indices("v_od")[senders], lay.indices("v_oq")[senders]]
    r_cols = [mi.ref.start + senders, mi.ref.start + n + senders]
    rows = np.arange(m)
    parts = [
        mx.from_entries(
            np.concatenate([rows, rows]),
            np.concatenate([v, r]),
            np.concatenate([np.ones(m), -np.ones(m)]),
            (m, mi.size),
        )
        for v, r in zip(v_cols, r_cols, strict=True)
    ]
    if rates:
        zeros = mx.zeros(m, 4 * n)
        for v in v_cols:
            pick = mx.from_entries(rows, v, np.ones(m), (m, nx))
            parts.append(mx.hstack([pick @ plant.net.A, pick @ plant.net.B_L, zeros]))
    return mx.vstack(parts)


@dataclass(frozen=True)
class _Slots:
    """Where each link's states sit, per message component (``-1``: none)."""

    size: int
    first: NDArray[np.intp]
    last: NDArray[np.intp]
    held: NDArray[np.intp]


def _slots(links: DelayedLinks, components: int) -> _Slots:
    """Register ``c * per + start_e + (0 .. d_e - 1)`` holds link ``e``'s messages 1 .. d_e
    samples old, ``+ d_e`` its held message; arrays ordered ``c * links + e``."""
    slots = links.slots
    per = int(slots.sum())
    starts = np.concatenate([[0], np.cumsum(slots)[:-1]]).astype(np.intp)
    base = np.concatenate([c * per + starts for c in range(components)])
    delay = np.tile(links.delay, components)
    hold = np.tile(links.hold, components)
    return _Slots(
        components * per,
        np.where(delay > 0, base, -1),
        np.where(delay > 0, base + delay - 1, -1),
        np.where(hold, base + delay, -1),
    )


def _pick(
    mx: Backend, rows: NDArray[np.intp], cols: NDArray[np.intp], shape: tuple[int, int]
) -> Matrix:
    """A 0/1 matrix with ones at ``(rows[k], cols[k])`` where both are valid (``>= 0``)."""
    ok = (rows >= 0) & (cols >= 0)
    return mx.from_entries(rows[ok], cols[ok], np.ones(int(ok.sum())), shape)


def register_owners(plant: Plant, links: DelayedLinks) -> tuple[str, ...]:
    """Owner names of one register block: ``"receiver<sender@age"`` per delayed state, then
    ``"receiver<sender@held"`` for a held message."""
    ids = plant.topology.dg_ids
    out = []
    for i, j, d, h in zip(links.receiver, links.sender, links.delay, links.hold, strict=True):
        out += [f"{ids[i]}<{ids[j]}@{age}" for age in range(1, int(d) + 1)]
        out += [f"{ids[i]}<{ids[j]}@held"] if h else []
    return tuple(out)


def close_with_registers(law: ControlLaw, plant: Plant, links: DelayedLinks) -> ControlLaw:
    """The law on ``[y; w]`` (``law.D``, ``law.F`` with the message columns last) closed
    with the registers: a law on ``y`` alone with ``c`` more blocks ``rx_<component>``.

    The received value of link ``e`` is its oldest register (its message itself when it has
    no delay) when the message arrives, and its held state when it is lost (``links.lost``,
    on a link that holds); the held state takes whatever was used. The number of message
    components ``c`` is read off the extra columns (2: errors, 4: errors and rates).
    """
    mx = Backend(plant.sparse)
    ny = MeasurementIndex(plant.nx, plant.n).size
    m = links.count
    components = (int(law.D.shape[1]) - ny) // m
    messages = message_rows(plant, links, rates=components == 4)
    at = _slots(links, components)
    size, wide = at.size, components * m
    w_index = np.arange(wide, dtype=np.intp)
    lost = np.tile(links.lost & links.hold, components)
    direct = np.where(~lost & (at.last < 0), w_index, -1)  # a message used as it arrives
    W_r = _pick(mx, w_index, np.where(lost, at.held, at.last), (wide, size))
    W_y = _pick(mx, w_index, direct, (wide, wide)) @ messages
    shifted = np.setdiff1d(np.arange(size), at.first[at.first >= 0])
    shifted = np.setdiff1d(shifted, at.held[at.held >= 0])
    S = mx.from_entries(shifted, shifted - 1, np.ones(shifted.size), (size, size))
    Q = _pick(mx, at.first, w_index, (size, wide)) @ messages
    H = _pick(mx, at.held, w_index, (size, wide))
    D_y, D_w = mx.columns(law.D, np.arange(ny)), mx.columns(law.D, np.arange(ny, law.D.shape[1]))
    F_y, F_w = mx.columns(law.F, np.arange(ny)), mx.columns(law.F, np.arange(ny, law.F.shape[1]))
    nz = law.nz
    owners = register_owners(plant, links)
    blocks = tuple(f"rx_{c}" for c in COMPONENTS[:components])
    base_owners = law.owners or tuple(plant.topology.dg_ids for _ in law.blocks)
    return ControlLaw(
        law.kind,
        D_y + D_w @ W_y,
        mx.hstack([law.D_z, D_w @ W_r]),
        mx.vstack([F_y + F_w @ W_y, Q + H @ W_y]),
        mx.block([[law.F_z, F_w @ W_r], [mx.zeros(size, nz), S + H @ W_r]]),
        law.blocks + blocks,
        law.units + ("v",) * components,
        base_owners + (owners,) * components,
        _closed_stage(mx, law, ny, size, W_y, W_r),
    )


def _closed_stage(
    mx: Backend, law: ControlLaw, ny: int, size: int, W_y: Matrix, W_r: Matrix
) -> ReferenceStage | None:
    """The reference stage on ``[y; w]`` closed like the law: ``w = W_y y + W_r r``."""
    st = law.stage
    if st is None:
        return None
    wide = np.arange(ny, st.R.shape[1])
    R_y, R_w = mx.columns(st.R, np.arange(ny)), mx.columns(st.R, wide)
    Dr_y, Dr_w = mx.columns(st.D_r, np.arange(ny)), mx.columns(st.D_r, wide)
    m = st.R.shape[0]
    base_z = mx.zeros(m, law.nz) if st.D_r_z is None else st.D_r_z
    return ReferenceStage(
        R_y + R_w @ W_y,
        mx.hstack([st.R_z, R_w @ W_r]),
        st.D_s,
        mx.vstack([st.F_s, mx.zeros(size, m)]),
        Dr_y + Dr_w @ W_y,
        np.concatenate([st.windup, np.full(size, -1, dtype=np.intp)]),
        mx.hstack([base_z, Dr_w @ W_r]),
    )
