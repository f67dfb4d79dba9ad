"""The matrix exponential, by scaling and squaring with Pade approximants (numpy only).

The algorithm of A. H. Al-Mohy and N. J. Higham, "A new scaling and squaring algorithm for
the matrix exponential", SIAM J. Matrix Anal. Appl. 31(3), 2009, Algorithm 6.1 (the one
scipy's ``expm`` follows): the degree (3, 5, 7, 9 or 13) and the number of squarings ``s``
are chosen from ``d_k = ||A^k||_1^(1/k)`` rather than ``||A||_1``, which avoids the
over-scaling of non-normal matrices (the network's are), and ``s`` is raised where the
leading term of the Pade error, bounded through ``|| |A|^(2m+1) ||_1``, would exceed the unit
round-off. mgsim's matrices are small, so every norm is computed exactly (no estimator).

mgsim computes its one-sample maps with it instead of ``scipy.linalg.expm`` so that a run
does not import scipy.linalg (about a third of a run's start-up); tests/test_expm.py checks
it against scipy and against closed forms.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

THETA = {3: 1.495585217958292e-2, 5: 2.539398330063230e-1, 7: 9.504178996162932e-1,
         9: 2.097847961257068e0, 13: 4.25}  # fmt: skip
"""Bound on ``d_k`` for each degree (Al-Mohy and Higham 2009, Table 3.1)."""
UNIT_ROUNDOFF = 2.0**-53


def _coefficients(m: int) -> list[float]:
    """Coefficients ``b_j`` of the degree-``m`` diagonal Pade approximant of ``exp``:
    ``(2m - j)! m! / ((2m)! j! (m - j)!)``."""
    f = math.factorial
    return [f(2 * m - j) * f(m) / (f(2 * m) * f(j) * f(m - j)) for j in range(m + 1)]


B = {m: _coefficients(m) for m in THETA}
ERROR_COEFFICIENT = {
    m: math.factorial(m) ** 2 / (math.factorial(2 * m) * math.factorial(2 * m + 1)) for m in THETA
}
"""``|c_(2m+1)|``: ``exp(x) - r_m(x) = c_(2m+1) x^(2m+1) + ...``."""


def _norm1(A: Array) -> float:
    return float(np.abs(A).sum(axis=0).max()) if A.size else 0.0


class _AbsPowerNorms:
    """``|| |A|^k ||_1`` for ``k = 1 .. 27``, computed once (one row vector times ``|A|``
    per power) for every ``ell`` of one matrix."""

    def __init__(self, A: Array) -> None:
        self.norm = _norm1(A)
        column_sums = np.ones(len(A))
        absolute = np.abs(A)
        self.tops = [0.0]
        for _ in range(27):
            column_sums = column_sums @ absolute
            self.tops.append(float(column_sums.max()) if len(A) else 0.0)

    def ell(self, m: int, scale: float = 1.0) -> int:
        """Extra squarings so that the leading Pade error term of ``scale * A`` stays below
        the unit round-off (Al-Mohy and Higham 2009, eq. 5.1)."""
        top = self.tops[2 * m + 1] * scale ** (2 * m)  # / (scale * norm) * scale^(2m+1)
        if top == 0.0 or self.norm == 0.0 or not math.isfinite(top):
            return 0
        alpha = ERROR_COEFFICIENT[m] * top / self.norm
        return max(math.ceil(math.log2(alpha / UNIT_ROUNDOFF) / (2 * m)), 0)


def _pade(powers: dict[int, Array], A: Array, m: int) -> tuple[Array, Array]:
    """``U`` (odd part) and ``V`` (even part) of the degree-``m`` approximant, from the even
    powers of ``A`` (``powers[k] = A^k``; for degree 13 only ``A^2, A^4, A^6``)."""
    b = B[m]
    eye = np.eye(len(A))
    if m == 13:
        A2, A4, A6 = powers[2], powers[4], powers[6]
        U = A @ (A6 @ (b[13] * A6 + b[11] * A4 + b[9] * A2) + b[7] * A6 + b[5] * A4
                 + b[3] * A2 + b[1] * eye)  # fmt: skip
        V = A6 @ (b[12] * A6 + b[10] * A4 + b[8] * A2) + b[6] * A6 + b[4] * A4 + b[2] * A2
        return U, V + b[0] * eye
    even = [eye, *(powers[2 * k] for k in range(1, m // 2 + 1))]
    odd = sum(b[2 * k + 1] * even[k] for k in range(m // 2 + 1))
    return A @ odd, np.asarray(sum(b[2 * k] * even[k] for k in range(m // 2 + 1)))


def _solve(P: Array, Q: Array) -> Array:
    """``P^-1 Q`` (the approximant ``(V - U)^-1 (V + U)``)."""
    return np.asarray(np.linalg.solve(P, Q), dtype=np.float64)


def _low_degree(
    A: Array, powers: dict[int, Array], norms: _AbsPowerNorms, increment: bool
) -> Array | None:
    """``r_m(A)`` (``r_m(A) - I`` with ``increment``) for the lowest degree ``m <= 9`` that is
    accurate enough, or None."""
    d = {k: _norm1(powers[k]) ** (1.0 / k) for k in (4, 6)}
    eta = max(d[4], d[6])
    for m in (3, 5):
        if eta <= THETA[m] and norms.ell(m) == 0:
            return _solve(*_minus_plus(*_pade(powers, A, m), increment))
    powers[8] = powers[4] @ powers[4]
    eta = max(d[6], _norm1(powers[8]) ** 0.125)
    for m in (7, 9):
        if eta <= THETA[m] and norms.ell(m) == 0:
            return _solve(*_minus_plus(*_pade(powers, A, m), increment))
    return None


def _minus_plus(U: Array, V: Array, increment: bool = False) -> tuple[Array, Array]:
    """``(V - U, V + U)``: ``r = (V - U)^-1 (V + U)``; with ``increment`` ``(V - U, 2 U)``,
    since ``r - I = (V - U)^-1 (V + U - (V - U))``, with no cancellation against ``I``."""
    return V - U, 2.0 * U if increment else V + U


def _expm_one(A: Array, increment: bool = False) -> Array:
    if not np.isfinite(A).all():
        return np.full_like(A, np.nan)
    if not A.any():
        return np.zeros_like(A) if increment else np.eye(len(A))
    powers = {2: A @ A}
    powers[4] = powers[2] @ powers[2]
    powers[6] = powers[4] @ powers[2]
    norms = _AbsPowerNorms(A)
    low = _low_degree(A, powers, norms, increment)
    if low is not None:
        return low
    d6, d8 = _norm1(powers[6]) ** (1 / 6), _norm1(powers[8]) ** 0.125
    d10 = _norm1(powers[4] @ powers[6]) ** 0.1
    eta = min(max(d6, d8), max(d8, d10))
    s = max(math.ceil(math.log2(eta / THETA[13])), 0) if eta > 0 else 0
    s += norms.ell(13, 0.5**s)
    scaled = {k: powers[k] * 0.5 ** (k * s) for k in (2, 4, 6)}
    X = _solve(*_minus_plus(*_pade(scaled, A * 0.5**s, 13), increment))
    for _ in range(s):  # exp(2 A) = exp(A)^2, or exp(2 A) - I = (exp(A) - I) (exp(A) + I)
        X = X @ X + 2.0 * X if increment else X @ X
    return X


def expm(A: Array) -> Array:
    """``exp(A)`` of a square matrix, or of each matrix of a stack ``(..., n, n)``.

    Each matrix of a stack is computed on its own (the result of one does not depend on the
    others). A matrix with a non-finite entry gives NaN.
    """
    A = np.asarray(A, dtype=np.float64)
    if A.ndim < 2 or A.shape[-1] != A.shape[-2]:
        raise ValueError(f"expm needs square matrices, got shape {A.shape}")
    if A.ndim == 2:
        return _expm_one(A)
    flat = A.reshape(-1, *A.shape[-2:])
    return np.stack([_expm_one(a) for a in flat]).reshape(A.shape)


def expm_increment(A: Array) -> Array:
    """``exp(A) - I`` of a square matrix, without forming ``exp(A)``.

    The same degree and scaling as :func:`expm`; the approximant's increment is
    ``(V - U)^-1 2 U`` and each squaring ``X <- X^2 + 2 X``. Where ``exp(A)`` is near the
    identity along some directions (the slow modes of a sampled loop), its rounding is then
    relative to the increment's entries, not to the identity's: the sampled engines advance
    ``X + (Phi - I) X`` with it (docs/engine.md, "Round-off along the slow modes").
    """
    A = np.asarray(A, dtype=np.float64)
    if A.ndim != 2 or A.shape[0] != A.shape[1]:
        raise ValueError(f"expm_increment needs a square matrix, got shape {A.shape}")
    return _expm_one(A, increment=True)
