"""StateLayout: the one owner of state addresses (named slices of the state vector)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class Block:
    """A contiguous group of states: one quantity for a list of components.

    Attributes
    ----------
    name
        Quantity name, e.g. ``"i_ad"``.
    kind
        Component kind used in messages, e.g. ``"DG"`` or ``"line"``.
    owners
        Component ids, one per state of the block.
    start
        Index of the first state.
    """

    name: str
    kind: str
    owners: tuple[str, ...]
    start: int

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
    """Named slices of the global state vector; components ask here for their addresses.

    Blocks are appended in order; ``layout["v_od"]`` is the slice of the d-axis bus voltages.
    """

    blocks: list[Block] = field(default_factory=list)

    @property
    def size(self) -> int:
        """Total number of states."""
        return self.blocks[-1].stop if self.blocks else 0

    def add(self, name: str, kind: str, owners: tuple[str, ...]) -> slice:
        """Append a block and return its slice."""
        if any(b.name == name for b in self.blocks):
            raise ValueError(f"duplicate state block {name!r}")
        block = Block(name, kind, owners, self.size)
        self.blocks.append(block)
        return block.slice

    def __getitem__(self, name: str) -> slice:
        for b in self.blocks:
            if b.name == name:
                return b.slice
        raise KeyError(name)

    def __contains__(self, name: str) -> bool:
        return any(b.name == name for b in self.blocks)

    def describe(self, index: int) -> str:
        """Human name of state ``index``, e.g. ``"line L12 i_ld"``."""
        for b in self.blocks:
            if b.start <= index < b.stop:
                return f"{b.kind} {b.owners[index - b.start]} {b.name}"
        raise IndexError(index)

    def names(self) -> list[str]:
        """Names of all states in order."""
        return [self.describe(k) for k in range(self.size)]
