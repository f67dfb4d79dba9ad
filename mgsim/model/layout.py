"""StateLayout: the one owner of state addresses (named blocks of the state vector).

Every component declares its state blocks here (a quantity for a list of owners, and the
per-unit base the quantity scales with); everything else asks the layout for addresses:
``layout["v_od"]`` is the slice of the d-axis bus voltages, ``layout.span("v_od", "v_oq")``
the slice of both (they must be adjacent), ``layout.index("i_ad", "DG2")`` one state.
No other module writes a state offset by hand.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

BASES = ("i", "v", "pu")
"""Per-unit bases a state can scale with: a current (I_base), a voltage (V_base), or none
(``"pu"``: a state already in per unit, a genset's rotor and controls, scale 1)."""


@dataclass(frozen=True)
class Block:
    """A contiguous group of states: one quantity for a list of components.

    Attributes
    ----------
    name
        Quantity name, unique in the layout, e.g. ``"i_ad"``.
    kind
        Component kind used in messages, e.g. ``"DG"`` or ``"line"``.
    owners
        Component ids, one per state of the block.
    start
        Index of the first state.
    base
        ``"i"``, ``"v"`` or ``"pu"``: the per-unit base of the quantity (integrator states
        of a current scale with I_base too; ``"pu"`` states are stored in per unit).
    """

    name: str
    kind: str
    owners: tuple[str, ...]
    start: int
    base: str = "i"

    @property
    def stop(self) -> int:
        """One past the last state index."""
        return self.start + len(self.owners)

    @property
    def slice(self) -> slice:
        """The block's slice of the state vector."""
        return slice(self.start, self.stop)


@dataclass
class StateLayout:
    """Named blocks of the global state vector; components ask here for their addresses.

    Blocks are appended in order (:meth:`add`); the layout of a closed loop is the plant's
    followed by the controllers' (:meth:`extended`).
    """

    blocks: list[Block] = field(default_factory=list)

    @property
    def size(self) -> int:
        """Total number of states."""
        return self.blocks[-1].stop if self.blocks else 0

    def add(self, name: str, kind: str, owners: tuple[str, ...], base: str = "i") -> slice:
        """Append a block and return its slice.

        Raises
        ------
        ValueError
            If the name is taken or ``base`` is not one of :data:`BASES`.
        """
        if any(b.name == name for b in self.blocks):
            raise ValueError(f"duplicate state block {name!r}")
        if base not in BASES:
            raise ValueError(f"unknown per-unit base {base!r} of block {name!r}")
        block = Block(name, kind, tuple(owners), self.size, base)
        self.blocks.append(block)
        return block.slice

    def extended(self) -> StateLayout:
        """A copy that further blocks can be appended to (this layout is left unchanged)."""
        return StateLayout(list(self.blocks))

    def block(self, name: str) -> Block:
        """The block called ``name``."""
        for b in self.blocks:
            if b.name == name:
                return b
        raise KeyError(name)

    def __getitem__(self, name: str) -> slice:
        return self.block(name).slice

    def __contains__(self, name: str) -> bool:
        return any(b.name == name for b in self.blocks)

    def span(self, *names: str) -> slice:
        """One slice covering the named blocks, which must be adjacent and in this order.

        Raises
        ------
        ValueError
            If the blocks are not adjacent in the given order.
        """
        blocks = [self.block(n) for n in names]
        for a, b in itertools.pairwise(blocks):
            if a.stop != b.start:
                raise ValueError(f"blocks {a.name!r} and {b.name!r} are not adjacent")
        return slice(blocks[0].start, blocks[-1].stop)

    def indices(self, *names: str) -> NDArray[np.intp]:
        """State indices of the named blocks, concatenated in the given order."""
        return np.concatenate(
            [np.arange(self.block(n).start, self.block(n).stop, dtype=np.intp) for n in names]
        )

    def index(self, name: str, owner: str) -> int:
        """Index of the state of quantity ``name`` owned by ``owner``."""
        b = self.block(name)
        return b.start + b.owners.index(owner)

    def blocks_of(self, names: Iterable[str]) -> list[Block]:
        """The blocks with the given names, in layout order."""
        wanted = set(names)
        return [b for b in self.blocks if b.name in wanted]

    def scale(self, i_base: float, v_base: float) -> NDArray[np.float64]:
        """Per-unit base of every state [A or V], shape ``(size,)``: ``x_pu = x / scale``."""
        base = {"i": i_base, "v": v_base, "pu": 1.0}
        out = np.empty(self.size)
        for b in self.blocks:
            out[b.slice] = base[b.base]
        return out

    def describe(self, index: int) -> str:
        """Human name of state ``index``, e.g. ``"line L12 i_ld"``."""
        for b in self.blocks:
            if b.start <= index < b.stop:
                return f"{b.kind} {b.owners[index - b.start]} {b.name}"
        raise IndexError(index)

    def names(self) -> list[str]:
        """Names of all states in order."""
        return [self.describe(k) for k in range(self.size)]
