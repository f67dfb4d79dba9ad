"""Dense or sparse matrices behind one small set of constructors.

The plant's components and the control laws are written once against :class:`Backend`; the
dense backend gives numpy arrays (small networks: the exact dense maps of the linear path
and bit-identical numbers to the dense formulas), the sparse backend scipy CSR arrays
(large networks: memory proportional to the number of non-zeros, for the sparse engine).
Products (``@``), sums and scalar multiples work the same on both.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]
Index = NDArray[np.integer[Any]]
"""Integer positions (rows, columns or entries)."""
Matrix = Any
"""A 2-D numpy array or a scipy sparse array (CSR); scipy ships no type information."""


@dataclass(frozen=True)
class Backend:
    """Constructors of dense (``sparse=False``) or sparse matrices."""

    sparse: bool = False

    def eye(self, n: int) -> Matrix:
        """Identity ``(n, n)``."""
        if self.sparse:
            from scipy import sparse

            return sparse.eye_array(n, format="csr")
        return np.eye(n)

    def zeros(self, rows: int, cols: int) -> Matrix:
        """Zeros ``(rows, cols)``."""
        if self.sparse:
            from scipy import sparse

            return sparse.csr_array((rows, cols))
        return np.zeros((rows, cols))

    def diag(self, values: Array) -> Matrix:
        """Diagonal matrix of ``values``."""
        if self.sparse:
            from scipy import sparse

            return sparse.diags_array(np.asarray(values, dtype=np.float64), format="csr")
        return np.diag(values)

    def from_entries(
        self, rows: Index, cols: Index, values: Array, shape: tuple[int, int]
    ) -> Matrix:
        """The matrix with ``values`` at ``(rows, cols)``, duplicates summed in order."""
        if self.sparse:
            from scipy import sparse

            out = sparse.coo_array((values, (rows, cols)), shape=shape).tocsr()
            out.sum_duplicates()
            return out
        dense = np.zeros(shape)
        np.add.at(dense, (np.asarray(rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)), values)
        return dense

    def hstack(self, blocks: Sequence[Matrix]) -> Matrix:
        """Blocks side by side."""
        if self.sparse:
            from scipy import sparse

            return sparse.hstack(list(blocks), format="csr")
        return np.hstack(list(blocks))

    def vstack(self, blocks: Sequence[Matrix]) -> Matrix:
        """Blocks on top of each other."""
        if self.sparse:
            from scipy import sparse

            return sparse.vstack(list(blocks), format="csr")
        return np.vstack(list(blocks))

    def block(self, rows: Sequence[Sequence[Matrix]]) -> Matrix:
        """A block matrix from rows of blocks."""
        if self.sparse:
            from scipy import sparse

            return sparse.block_array([list(r) for r in rows], format="csr")
        return np.block([list(r) for r in rows])

    def kron_eye2(self, m: Matrix) -> Matrix:
        """``I_2 (x) m``: ``m`` on the d and on the q axis."""
        if self.sparse:
            from scipy import sparse

            return sparse.kron(sparse.eye_array(2), m, format="csr")
        return np.asarray(np.kron(np.eye(2), m), dtype=np.float64)

    def rows(self, m: Matrix, index: Index) -> Matrix:
        """The rows ``index`` of ``m``."""
        return m[np.asarray(index, dtype=np.intp)]

    def columns(self, m: Matrix, index: Index) -> Matrix:
        """The columns ``index`` of ``m``."""
        return m[:, np.asarray(index, dtype=np.intp)]

    def sub(self, m: Matrix, rows: Index, cols: Index) -> Matrix:
        """The submatrix of ``m`` at ``rows`` and ``cols``."""
        r, c = np.asarray(rows, dtype=np.intp), np.asarray(cols, dtype=np.intp)
        if self.sparse:
            return m[r][:, c]
        return m[np.ix_(r, c)]

    def keep_rows(self, m: Matrix, rows: Index) -> Matrix:
        """``m`` with every row outside ``rows`` set to zero."""
        r = np.asarray(rows, dtype=np.intp)
        if self.sparse:
            from scipy import sparse

            mask = np.zeros(m.shape[0])
            mask[r] = 1.0
            return (sparse.diags_array(mask, format="csr") @ m).tocsr()
        out = np.zeros_like(m)
        out[r] = m[r]
        return out

    def block_diag(self, blocks: Sequence[Matrix]) -> Matrix:
        """Blocks on the diagonal, zeros elsewhere."""
        if self.sparse:
            from scipy import sparse

            return sparse.block_diag(list(blocks), format="csr")
        shapes = [np.shape(b) for b in blocks]
        out = np.zeros((sum(r for r, _ in shapes), sum(c for _, c in shapes)))
        r0 = c0 = 0
        for b, (r, c) in zip(blocks, shapes, strict=True):
            out[r0 : r0 + r, c0 : c0 + c] = b
            r0, c0 = r0 + r, c0 + c
        return out

    def from_dense(self, m: Array) -> Matrix:
        """A dense array in this backend's format."""
        if self.sparse:
            from scipy import sparse

            return sparse.csr_array(m)
        return m

    def any_nonzero(self, m: Matrix) -> bool:
        """Whether ``m`` has a non-zero entry."""
        if self.sparse:
            return bool(m.count_nonzero())
        return bool(np.any(m))


DENSE = Backend(False)
SPARSE = Backend(True)


def is_sparse(m: Matrix) -> bool:
    """Whether ``m`` is a scipy sparse array or matrix."""
    return hasattr(m, "tocsr")


def dense(m: Matrix) -> Array:
    """``m`` as a numpy array."""
    out: Array = m.toarray() if is_sparse(m) else np.asarray(m, dtype=np.float64)
    return out
