"""The action of the matrix exponential on a block of vectors, ``exp(t A) B``, without
forming ``exp(t A)``: a truncated Taylor series with scaling, for sparse (scipy CSR) or dense
square ``A``.

The parameters follow A. H. Al-Mohy and N. J. Higham, "Computing the action of the matrix
exponential, with an application to exponential integrators", SIAM J. Sci. Comput. 33(2),
2011, pp. 488-511: the shift ``mu = trace(A) / n`` (section 3.1), the degree ``m`` and the
number of steps ``s`` minimising the cost ``m s`` subject to the bound ``theta_m`` of their
Table 3.1 (double precision), refined with ``alpha_p = max(d_p, d_(p+1))``,
``d_p = ||A^p||_1^(1/p)`` (their eq. 3.11 and Code Fragment 3.1), and the ``s`` steps of
their Algorithm 3.2, each series stopped early once two successive terms fall below ``tol``
relative to the partial sum. :class:`TaylorAction` holds the parameters chosen once by
:func:`taylor_action` and applies ``exp(t A)`` to any number of blocks (a simulator's
``exp(T_s A)`` every sample) at ``m s`` products of ``A`` with the block at most.

This is mgsim's own, simple implementation; tests/test_expm_action.py checks it against
``scipy.linalg.expm``, ``scipy.sparse.linalg.expm_multiply`` and closed forms.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.csr_column import HAS_KERNEL, series_on_column

Array = NDArray[np.float64]
Matrix = Any
"""A square 2-D numpy array or a scipy sparse matrix/array (kept CSR); scipy is untyped."""

UNIT_ROUNDOFF = 2.0**-53
THETA = {1: 2.29e-16, 2: 2.58e-8, 3: 1.39e-5, 4: 3.40e-4, 5: 2.40e-3, 6: 9.07e-3,
         7: 2.38e-2, 8: 5.00e-2, 9: 8.96e-2, 10: 1.44e-1, 11: 2.14e-1, 12: 3.00e-1,
         13: 4.00e-1, 14: 5.14e-1, 15: 6.41e-1, 16: 7.81e-1, 17: 9.31e-1, 18: 1.09,
         19: 1.26, 20: 1.44, 21: 1.62, 22: 1.82, 23: 2.01, 24: 2.22, 25: 2.43, 26: 2.64,
         27: 2.86, 28: 3.08, 29: 3.31, 30: 3.54, 35: 4.70, 40: 6.00, 45: 7.20, 50: 8.50,
         55: 9.90}  # fmt: skip
"""``theta_m``: the largest ``||s^-1 t A||`` (or ``alpha_p``) for which the degree-``m``
Taylor polynomial has relative backward error at most ``2**-53`` (Al-Mohy and Higham 2011,
Table 3.1)."""
EXACT_POWERS_MAX_N = 2000
"""Up to this order ``||A^p||_1`` is computed exactly (dense powers); above, estimated."""


def _is_sparse(A: Any) -> bool:
    from scipy import sparse

    return bool(sparse.issparse(A))


def _norm1(A: Matrix) -> float:
    """Exact 1-norm (largest absolute column sum) of a dense or sparse matrix or block."""
    if _is_sparse(A):
        sums = np.asarray(abs(A).sum(axis=0), dtype=np.float64).ravel()
    else:
        sums = np.abs(A).sum(axis=0)
    return float(np.max(sums, initial=0.0))


def _block_norm1(X: Array) -> float:
    """1-norm of a dense block (the per-term test of :meth:`TaylorAction.apply`)."""
    return float(np.abs(X).sum(axis=0).max(initial=0.0))


def _as_square(A: Matrix) -> Matrix:
    """``A`` as CSR (sparse input) or a float64 array; rejects non-square matrices."""
    A = A.tocsr().astype(np.float64) if _is_sparse(A) else np.asarray(A, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] == 0:
        raise ValueError(f"expected a non-empty square matrix, got shape {A.shape}")
    return A


def _prepared(A: Matrix, d: Array | None, mu: float) -> Matrix:
    """``D^-1 A D - mu I`` (``D = diag(d)``, identity if ``d`` is None), CSR if ``A`` is."""
    n = A.shape[0]
    if _is_sparse(A):
        from scipy import sparse

        if d is not None:
            A = sparse.diags_array(1.0 / d) @ A @ sparse.diags_array(d)
        if mu != 0.0:
            A = A - sparse.diags_array(np.full(n, mu))
        return A.tocsr()
    if d is not None:
        A = A * (d[None, :] / d[:, None])
    return A - mu * np.eye(n) if mu != 0.0 else A.copy()


def _trace_mean(A: Matrix) -> float:
    """``trace(A) / n``: the shift ``mu``."""
    return float(A.diagonal().sum()) / int(A.shape[0])


def balance_diagonal(A: Matrix, sweeps: int = 10) -> tuple[Matrix, Array]:
    """Diagonal similarity ``D^-1 A D`` with a 1-norm no larger than that of ``A``.

    Osborne / Parlett-Reinsch balancing in the 1-norm, each sweep scaling every index at
    once (vectorised, so that it stays cheap on sparse matrices of tens of thousands of
    rows): ``d_i`` is multiplied by the power of 2 nearest ``sqrt(r_i / c_i)`` (``r_i``,
    ``c_i``: off-diagonal absolute row and column sums of the current matrix) where that
    lowers ``c_i + r_i`` by 5 % at least. The factors are powers of 2, so the similarity is
    exact in floating point. The sweep with the lowest 1-norm is kept (no sweep at all:
    ``d = 1``), so the 1-norm never grows.

    Parameters
    ----------
    A : (n, n) ndarray or scipy sparse matrix
        The matrix (mixed per-unit scales, say).
    sweeps : int
        Most sweeps.

    Returns
    -------
    A_bal : (n, n) matrix, CSR if ``A`` is sparse
        ``D^-1 A D`` with ``D = diag(d)``: ``exp(t A) B = D exp(t A_bal) D^-1 B``.
    d : (n,) ndarray
        The scaling factors, powers of 2.
    """
    A = _as_square(A)
    n = A.shape[0]
    if _is_sparse(A):
        coo = abs(A).tocoo()
        keep = coo.row != coo.col
        from scipy import sparse

        off = sparse.csr_array((coo.data[keep], (coo.row[keep], coo.col[keep])), shape=(n, n))
        absA: Matrix = abs(A)
    else:
        absA = np.abs(A)
        off = absA * (1.0 - np.eye(n))
    d = np.ones(n)
    best_d, best = d, _norm1(A)
    for _ in range(sweeps):
        c = d * (off.T @ (1.0 / d))  # column sums of |D^-1 A D|, off the diagonal
        r = (off @ d) / d  # row sums
        ok = (c > 0.0) & (r > 0.0)
        f = np.ones(n)
        f[ok] = np.exp2(np.round(0.5 * np.log2(r[ok] / c[ok])))
        gain = c * f + r / f < 0.95 * (c + r)
        if not gain.any():
            break
        d = np.where(gain, d * f, d)
        norm = float(np.max(d * (absA.T @ (1.0 / d))))
        if norm < best:
            best_d, best = d, norm
    return _prepared(A, best_d, 0.0), best_d


def _power_norms(M: Matrix, p_top: int) -> dict[int, float]:
    """``d_p = ||M^p||_1^(1/p)`` for ``p = 2 .. p_top``: exact for ``n <= 2000``, else the
    block 1-norm estimate of scipy's ``onenormest`` (one column, deterministic, as in
    Higham's ``normAm``) of ``M^p`` applied as a product of ``p`` matrix-vector products."""
    norm = _norm1(M)
    n = M.shape[0]
    Mh = M / norm  # unit norm: no overflow in the powers
    out: dict[int, float] = {}
    if n <= EXACT_POWERS_MAX_N:
        Mh = Mh.toarray() if _is_sparse(Mh) else Mh
        P = Mh
        for p in range(2, p_top + 1):
            P = P @ Mh
            out[p] = norm * _norm1(P) ** (1.0 / p)
        return out
    from scipy.sparse.linalg import LinearOperator, onenormest

    MhT = Mh.T.tocsr() if _is_sparse(Mh) else Mh.T
    for p in range(2, p_top + 1):

        def power(x: Array, p: int = p) -> Array:
            for _ in range(p):
                x = Mh @ x
            return x

        def power_t(x: Array, p: int = p) -> Array:
            for _ in range(p):
                x = MhT @ x
            return x

        op = LinearOperator((n, n), matvec=power, rmatvec=power_t, matmat=power,
                            rmatmat=power_t, dtype=np.float64)  # fmt: skip
        out[p] = norm * float(onenormest(op, t=1)) ** (1.0 / p)
    return out


def _degree_and_steps(norm: float, alpha: dict[int, float], m_max: int) -> tuple[int, int]:
    """The ``(m, s)`` of least cost ``m s`` (ties: least ``m``) with
    ``min_p alpha_p / s <= theta_m`` over ``p(p - 1) <= m + 1`` (``alpha_1 = ||tA||_1``)."""
    if norm == 0.0:
        return 0, 1
    best: tuple[int, int, int] | None = None
    for m, theta in THETA.items():
        if m > m_max:
            break
        bound = min([norm, *(a for p, a in alpha.items() if p * (p - 1) <= m + 1)])
        s = max(math.ceil(bound / theta), 1)
        if best is None or m * s < best[0]:
            best = (m * s, m, s)
    assert best is not None
    return best[1], best[2]


def taylor_action(
    A: Matrix,
    t: float,
    tol: float = UNIT_ROUNDOFF,
    m_max: int = 55,
    p_max: int = 8,
    balance: bool = False,
) -> TaylorAction:
    """Choose, once, the Taylor degree and scaling steps for ``exp(t A) B``.

    The parameter selection of Al-Mohy and Higham 2011 (Code Fragment 3.1 with eq. 3.11,
    always refined, since the parameters serve many applications): ``mu = trace(A) / n``;
    for each ``m`` of Table 3.1 up to ``m_max``,
    ``s_m = ceil(min_p alpha_p(t (A - mu I)) / theta_m)`` over ``p = 1 .. p_max`` with
    ``p (p - 1) <= m + 1``, ``alpha_1 = ||t (A - mu I)||_1``,
    ``alpha_p = max(d_p, d_(p+1))``; the ``m`` of least cost ``m s_m`` is kept (ties: the
    least ``m``). The ``d_p`` are exact for ``n <= 2000``, estimated above (lower bounds,
    as in the paper).

    Parameters
    ----------
    A : (n, n) ndarray or scipy sparse matrix
        The matrix [1/s when ``t`` is in s].
    t : float
        The time [s, or dimensionless with ``A``]; negative ``t`` is allowed.
    tol : float
        Relative tolerance of the series' early termination (the parameters are those of
        the double-precision table whatever ``tol``).
    m_max, p_max : int
        Largest degree (1 .. 55) and largest power ``p`` in ``alpha_p`` (1: plain 1-norm).
    balance : bool
        Balance ``A`` first (:func:`balance_diagonal`) where that lowers its 1-norm.

    Returns
    -------
    TaylorAction
        The parameters and the precomputed matrix; ``.apply(B)`` gives ``exp(t A) B``.
    """
    if not (math.isfinite(t) and tol > 0.0 and m_max >= 1 and p_max >= 1):
        raise ValueError(f"bad parameters t={t}, tol={tol}, m_max={m_max}, p_max={p_max}")
    A = _as_square(A)
    d = balance_diagonal(A)[1] if balance else None
    if d is not None and not (d != 1.0).any():
        d = None
    mu = _trace_mean(A)
    M = _prepared(A, d, mu)
    norm = abs(t) * _norm1(M)
    m_top = max(m for m in THETA if m <= m_max)
    p_top = max(p for p in range(1, p_max + 1) if p * (p - 1) <= m_top + 1)
    alpha: dict[int, float] = {}
    if norm > 0.0 and p_top >= 2:
        dp = {p: abs(t) * v for p, v in _power_norms(M, p_top + 1).items()}
        alpha = {p: max(dp[p], dp[p + 1]) for p in range(2, p_top + 1)}
    m, s = _degree_and_steps(norm, alpha, m_max)
    return TaylorAction(A=A, t=t, m=m, s=s, shift=mu, tol=tol, d=d)


@dataclass(frozen=True, eq=False)
class TaylorAction:
    """``exp(t A)`` as an operator on blocks: ``s`` steps of a degree-``m`` Taylor series.

    ``exp(t A) B = e^(t mu) exp(t (A - mu I)) B``; each of the ``s`` steps replaces ``F``
    by ``e^(t mu / s) T_m(t (A - mu I) / s) F`` (Al-Mohy and Higham 2011, Algorithm 3.2),
    its series stopped after term ``j`` once ``||term_(j-1)||_1 + ||term_j||_1 <=
    tol ||partial sum||_1``. With ``d`` set, ``A`` is replaced by ``D^-1 A D`` and the result
    is ``D exp(t D^-1 A D) D^-1 B``. The matrix ``t (D^-1 A D - mu I) / s`` is computed
    once, here (CSR if ``A`` is sparse).

    Error bound (the paper's Theorem/eq. 3.x guarantee): with ``(m, s)`` from
    :func:`taylor_action`, the computed result (exact arithmetic, full series) is
    ``exp(t (A + Delta A)) B`` with ``||Delta A||_1 <= u ||A - mu I||_1``,
    ``u = 2**-53`` (with ``d``: of ``D^-1 A D``); the early termination is the paper's
    heuristic at ``tol``. :attr:`backward_error_bound` is ``max(tol, 2**-53)``. Rounding
    in a step grows like ``u exp(theta_m)`` (``theta_55 = 9.9``: about ``2e4 u`` where the
    terms cancel, as for lightly damped oscillations over many periods); a lower ``m_max``
    (30, say) trades cost for accuracy there.

    Attributes
    ----------
    A : (n, n) ndarray or CSR matrix
        The matrix (CSR or float64; not shifted, not balanced) [1/s].
    t : float
        The time [s, or dimensionless].
    m, s : int
        Taylor degree and number of steps (``m = 0``: ``t (A - mu I) = 0``).
    shift : float
        ``mu = trace(A) / n`` [1/s], applied as ``exp(t mu / s)`` per step.
    tol : float
        Relative tolerance of the early termination.
    d : (n,) ndarray or None
        Balancing factors (powers of 2), or None.
    """

    A: Matrix
    t: float
    m: int
    s: int
    shift: float
    tol: float = UNIT_ROUNDOFF
    d: Array | None = None
    _M: Matrix = field(init=False, repr=False)
    _coef: tuple[float, ...] = field(init=False, repr=False)
    _eta: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.m < 0 or self.s < 1:
            raise ValueError(f"need m >= 0 and s >= 1, got m={self.m}, s={self.s}")
        M = _prepared(_as_square(self.A), self.d, self.shift) * (self.t / self.s)
        object.__setattr__(self, "_M", M)
        object.__setattr__(self, "_coef", tuple(1.0 / j for j in range(1, self.m + 1)))
        object.__setattr__(self, "_eta", math.exp(self.t * self.shift / self.s))

    @property
    def n(self) -> int:
        """The order of ``A``."""
        return int(self.A.shape[0])

    @property
    def cost(self) -> int:
        """``m s``: the most products of ``A`` with the block per :meth:`apply`."""
        return self.m * self.s

    @property
    def backward_error_bound(self) -> float:
        """Relative backward error bound ``||Delta A||_1 / ||A - mu I||_1``: ``max(tol, u)``."""
        return max(self.tol, UNIT_ROUNDOFF)

    @overload
    def apply(self, B: Array, with_tail: Literal[False] = ...) -> Array: ...

    @overload
    def apply(self, B: Array, with_tail: Literal[True]) -> tuple[Array, float]: ...

    def apply(self, B: Array, with_tail: bool = False) -> Array | tuple[Array, float]:
        """``exp(t A) B`` for ``B`` of shape ``(n,)`` or ``(n, p)`` (same shape back).

        With ``with_tail``, also the 1-norm of the last term added in the last step (in the
        units of the result): a cheap a-posteriori estimate of the truncation error. The
        series stops when its terms fall below ``tol`` of the result's own norm (a deviation
        from an operating point is truncated on its own scale: truncated on the whole
        state's, the error is the same every sample and adds up along a slow mode,
        docs/engine.md, "Large networks").
        """
        X = np.asarray(B, dtype=np.float64)
        if X.ndim not in (1, 2) or X.shape[0] != self.n:
            raise ValueError(f"B must have shape ({self.n},) or ({self.n}, p), got {X.shape}")
        F = X.reshape(self.n, -1)
        F = F / self.d[:, None] if self.d is not None else F.copy()
        if HAS_KERNEL and F.shape[1] == 1 and _is_sparse(self._M) and not with_tail:
            column = series_on_column(self._M, F[:, 0], self._coef, self.s, self.tol, self._eta)
            if self.d is not None:
                column *= self.d
            return column.reshape(X.shape)
        term = F
        for _ in range(self.s):
            term = F
            c1 = _block_norm1(term)
            bound = c1  # ||F|| <= the sum of the terms' norms: ||F|| only when it can pass
            for c in self._coef:
                term = self._M @ term
                term *= c
                F += term
                c2 = _block_norm1(term)
                bound, small = bound + c2, (c1 + c2) / self.tol
                if small <= bound and small <= _block_norm1(F):
                    break
                c1 = c2
            if self._eta != 1.0:
                F *= self._eta
        if self.d is not None:
            F *= self.d[:, None]
        out = F.reshape(X.shape)
        if not with_tail:
            return out
        if self.m == 0:
            return out, 0.0
        last = term * self.d[:, None] if self.d is not None else term
        return out, self._eta * _block_norm1(last)
