"""A primary controller per DG: each group's law restricted to its DGs, then combined.

Every registered builder returns the law of one controller acting on all ``n`` DGs (rows
``[d; q]`` of the inverter voltages, controller blocks of ``n`` states each). A group keeps
the output rows and the controller states of its own DGs (:func:`restrict`); the groups'
rows are disjoint, so the combined law (:func:`combine`) stacks them. Restricting is exact
because a DG's controller states drive only that DG's outputs (checked, never assumed).
Consensus coupling between DGs of different groups is removed upstream: the consensus
weights of a link are zero unless both DGs run ``consensus_fbl``
(:func:`mgsim.model.topology.build_topology`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.control.base import ControlLaw, ReferenceStage, build_control_law
from mgsim.control.delays import owner_dg
from mgsim.model.components import NetworkMatrices
from mgsim.model.plant import Plant
from mgsim.physics.backend import Backend, dense
from mgsim.scenario.control import ConsensusFBL, PIControl
from mgsim.scenario.engine_choice import SHARED_NUMBERS_FROM_STATES

Group = tuple[str, ConsensusFBL | PIControl, tuple[str, ...]]
"""``(group name, controller, DG ids)``."""


def _kept_states(
    law: ControlLaw, members: NDArray[np.intp], ids: tuple[str, ...]
) -> NDArray[np.intp]:
    """Indices of the members' states: in a law with ``owners``, the states whose DG
    (:func:`mgsim.control.delays.owner_dg`) is a member; otherwise blocks of one state per
    DG (``len(ids)`` each)."""
    if not law.owners:
        n = len(ids)
        parts = [b * n + members for b in range(len(law.blocks))]
        return np.concatenate(parts).astype(np.intp) if parts else np.zeros(0, dtype=np.intp)
    wanted = {ids[k] for k in members}
    every = [owner_dg(o) for block in law.owners for o in block]
    return np.array([k for k, dg in enumerate(every) if dg in wanted], dtype=np.intp)


def _kept_blocks(
    law: ControlLaw, kept: set[int]
) -> tuple[tuple[str, ...], tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """The blocks, units and owners of a law with ``owners`` that keep states ``kept``."""
    blocks: list[str] = []
    units: list[str] = []
    owners: list[tuple[str, ...]] = []
    start = 0
    for name, unit, who in zip(law.blocks, law.units, law.owners, strict=True):
        left = tuple(o for k, o in enumerate(who) if start + k in kept)
        start += len(who)
        if left:
            blocks.append(name)
            units.append(unit)
            owners.append(left)
    return tuple(blocks), tuple(units), tuple(owners)


def restrict(
    law: ControlLaw, members: NDArray[np.intp], ids: tuple[str, ...]
) -> tuple[ControlLaw, NDArray[np.intp]]:
    """The law of the DGs ``members`` only: their output rows and controller states.

    Returns
    -------
    tuple
        The restricted law (``D`` still has all ``2n`` rows, zero outside the members') and
        the member rows (indices into ``[d; q]``).

    Raises
    ------
    ValueError
        If a dropped controller state drives a member's output or state (the law couples
        DGs through its states and cannot be split).
    """
    n = len(ids)
    rows = np.concatenate([members, n + members]).astype(np.intp)
    keep = _kept_states(law, members, ids)
    drop = np.setdiff1d(np.arange(law.nz), keep)
    mx = Backend(law.sparse)
    if mx.any_nonzero(mx.sub(law.D_z, rows, drop)) or mx.any_nonzero(mx.sub(law.F_z, keep, drop)):
        raise ValueError(f"the {law.kind} law couples DGs through its states")
    D = mx.keep_rows(law.D, rows)
    D_z = mx.keep_rows(mx.columns(law.D_z, keep), rows)
    blocks, units, owners = law.blocks, law.units, law.owners
    if owners:  # keep the blocks (and owners) that still have states
        blocks, units, owners = _kept_blocks(law, set(keep.tolist()))
    part = ControlLaw(
        law.kind, D, D_z, mx.rows(law.F, keep), mx.sub(law.F_z, keep, keep), blocks, units, owners,
        _restricted_stage(law, rows, keep),
    )  # fmt: skip
    return part, rows


def _restricted_stage(
    law: ControlLaw, rows: NDArray[np.intp], keep: NDArray[np.intp]
) -> ReferenceStage | None:
    """The reference stage of the members' rows and kept states."""
    st = law.stage
    if st is None:
        return None
    mx = Backend(law.sparse)
    return ReferenceStage(
        mx.keep_rows(st.R, rows),
        mx.keep_rows(mx.columns(st.R_z, keep), rows),
        mx.keep_rows(st.D_s, rows),
        mx.rows(st.F_s, keep),
        mx.keep_rows(st.D_r, rows),
        st.windup[keep],
        None if st.D_r_z is None else mx.keep_rows(mx.columns(st.D_r_z, keep), rows),
    )


def _combined_stage(laws: Sequence[ControlLaw]) -> ReferenceStage | None:
    """The groups' reference stages as one (None unless every group has one)."""
    stages = [law.stage for law in laws]
    if any(st is None for st in stages):
        return None
    mx = Backend(laws[0].sparse)
    parts = [st for st in stages if st is not None]
    R, D_s, D_r = parts[0].R, parts[0].D_s, parts[0].D_r
    for st in parts[1:]:  # the groups' rows are disjoint
        R, D_s, D_r = R + st.R, D_s + st.D_s, D_r + st.D_r
    return ReferenceStage(
        R,
        mx.hstack([st.R_z for st in parts]),
        D_s,
        mx.vstack([st.F_s for st in parts]),
        D_r,
        np.concatenate([st.windup for st in parts]).astype(np.intp),
        mx.hstack([_feedforward_z(mx, st) for st in parts]),
    )


def _feedforward_z(mx: Backend, st: ReferenceStage) -> Any:
    """A stage's ``D_r_z`` (zeros when it has none)."""
    return mx.zeros(st.D_r.shape[0], st.R_z.shape[1]) if st.D_r_z is None else st.D_r_z


def combine(
    parts: Sequence[tuple[ControlLaw, NDArray[np.intp]]],
    owners: Sequence[tuple[str, ...]],
    names: Sequence[str],
) -> ControlLaw:
    """One law from restricted group laws with disjoint rows.

    Parameters
    ----------
    parts
        ``(law, rows)`` per group, from :func:`restrict`.
    owners
        DG ids of each group.
    names
        Group names: with more than one group, a block ``b`` of group ``g`` is called
        ``"b[g]"`` (names stay unique in the state layout).
    """
    if len(parts) == 1:
        law, _ = parts[0]
        return ControlLaw(
            law.kind,
            law.D,
            law.D_z,
            law.F,
            law.F_z,
            law.blocks,
            law.units,
            law.owners or tuple(owners[0] for _ in law.blocks),
            law.stage,
        )
    laws = [law for law, _ in parts]
    mx = Backend(laws[0].sparse)
    D = laws[0].D
    for law in laws[1:]:
        D = D + law.D  # the groups' rows are disjoint: zero outside their own rows
    blocks: list[str] = []
    units: list[str] = []
    block_owners: list[tuple[str, ...]] = []
    for law, who, name in zip(laws, owners, names, strict=True):
        blocks += [f"{b}[{name}]" for b in law.blocks]
        units += law.units
        block_owners += law.owners or [who] * len(law.blocks)
    kinds = {law.kind for law in laws}
    kind = kinds.pop() if len(kinds) == 1 else "mixed"
    return ControlLaw(
        kind,
        D,
        mx.hstack([law.D_z for law in laws]),
        mx.vstack([law.F for law in laws]),
        mx.block_diag([law.F_z for law in laws]),
        tuple(blocks),
        tuple(units),
        tuple(block_owners),
        _combined_stage(laws),
    )


def build_primary_law(plant: Plant, groups: Sequence[Group], T_s: float) -> ControlLaw:
    """The primary control law of a scenario with a controller per group of DGs.

    From :data:`~mgsim.scenario.engine_choice.SHARED_NUMBERS_FROM_STATES` plant states up the
    law is assembled with sparse matrices and turned dense for a dense plant, so both engines
    see the same numbers to the last bit: the proposed controller's slow sharing mode makes
    the operating point sensitive to the law's rounding (condition 1e7), and the dense
    products' rounding (BLAS, fused multiply-adds) moved it by 1.5e-9 pu on the 100-DG grid.

    Parameters
    ----------
    plant
        The assembled plant.
    groups
        ``Scenario.controller_groups()``: each DG in exactly one group.
    T_s
        Control sample time [s].
    """
    if plant.sparse or plant.nx < SHARED_NUMBERS_FROM_STATES:
        return _primary_law(plant, groups, T_s)
    return _densified(_primary_law(_sparse_twin(plant), groups, T_s))


def _sparse_twin(plant: Plant) -> Plant:
    """The plant with its network matrices in CSR form."""
    net = plant.net
    csr = Backend(True).from_dense
    return dataclasses.replace(
        plant, net=NetworkMatrices(csr(net.A), csr(net.B_u), csr(net.B_L), sparse=True)
    )


def _densified(law: ControlLaw) -> ControlLaw:
    """The law with numpy arrays for its matrices (stage included)."""
    st = law.stage
    if st is not None:
        r_z = None if st.D_r_z is None else dense(st.D_r_z)
        st = ReferenceStage(
            dense(st.R), dense(st.R_z), dense(st.D_s), dense(st.F_s), dense(st.D_r), st.windup, r_z
        )
    return dataclasses.replace(
        law, D=dense(law.D), D_z=dense(law.D_z), F=dense(law.F), F_z=dense(law.F_z), stage=st
    )


def _primary_law(plant: Plant, groups: Sequence[Group], T_s: float) -> ControlLaw:
    """:func:`build_primary_law` on the plant's own backend."""
    ids = plant.topology.dg_ids
    index = {d: k for k, d in enumerate(ids)}
    n = len(ids)
    parts: list[tuple[ControlLaw, NDArray[np.intp]]] = []
    for _, spec, dgs in groups:
        law = build_control_law(plant, spec, T_s)
        if len(dgs) == n:
            parts.append((law, np.arange(2 * n, dtype=np.intp)))
            continue
        parts.append(restrict(law, np.array([index[d] for d in dgs], dtype=np.intp), ids))
    return combine(parts, [g[2] for g in groups], [g[0] for g in groups])
