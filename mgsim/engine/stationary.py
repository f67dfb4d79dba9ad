"""The averaged network in the stationary frame, in modal coordinates: exact propagation of a
piecewise-constant bridge voltage.

mgsim's plant (filters, buses, lines, faults, loads closed in) is rotation invariant: in the
dq frame each pair obeys ``d/dt [a_d; a_q] = [[P, Q], [-Q, P]] [a; ...]`` with the frame
terms ``Q = omega``. As complex space vectors ``s = a_d + j a_q`` that is ``ds/dt = (P - j
Q) s``; in the stationary frame (``s_ab = exp(j theta) s_dq``) the frame terms vanish:
``ds_ab/dt = A_ab s_ab + B_ab u_ab(t) + e_ab(t)``, of half the real size. With ``A_ab = V
Lambda V^-1`` each mode ``zeta = V^-1 s_ab`` evolves alone, so a pulse ``[t_on, t_off]`` of a
bridge leg adds ``(exp(lam (T - t_on)) - exp(lam (T - t_off))) / lam`` times its input
(:func:`mgsim.physics.pwm.pulse_integrals`): exact at any instants, no step size.

The load offset ``e`` (constant-current loads) is constant in dq over a sample, so in the
stationary frame it turns, ``e_ab(t_k + tau) = exp(j (theta_k + omega tau)) e_dq``; its
modal response over the sample is ``(exp(lam T) - exp(j omega T)) / (lam - j omega)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from mgsim.model.layout import StateLayout
from mgsim.physics.pwm import LEG_VECTORS, pulse_integrals

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
Index = NDArray[np.intp]

MAX_MODAL_CONDITION = 1e8
"""Largest condition number of the eigenvector matrix accepted [-] (round-off grows with it)."""


class NotRotationInvariantError(ValueError):
    """The plant has a term that does not commute with the frame rotation."""


def state_pairs(layout: StateLayout, nx: int) -> tuple[Index, Index]:
    """The ``(d, q)`` state indices of every space vector of the plant (blocks named
    ``..d`` / ``..q`` with the same owners), in layout order of the d states."""
    names = [b.name for b in layout.blocks if b.start < nx]
    d_names = [name for name in names if name.endswith("d") and name[:-1] + "q" in names]
    d = np.concatenate([layout.indices(name) for name in d_names]).astype(np.intp)
    q = np.concatenate([layout.indices(name[:-1] + "q") for name in d_names]).astype(np.intp)
    if 2 * len(d) != nx:
        raise NotRotationInvariantError("some plant states are not dq pairs")
    return d, q


def vector_positions(layout: StateLayout, nx: int, block: str) -> Index:
    """Positions among the plant's space vectors (:func:`state_pairs`) of the d states of
    ``block`` (``"v_od"``, ``"i_ad"``, ...), in the block's owner order."""
    where = {int(i): j for j, i in enumerate(state_pairs(layout, nx)[0])}
    return np.array([where[int(i)] for i in layout.indices(block)], dtype=np.intp)


def complex_matrix(M: Array, rows: tuple[Index, Index], cols: tuple[Index, Index]) -> CArray:
    """The complex matrix ``P - j Q`` of a real one acting on dq pairs.

    Raises
    ------
    NotRotationInvariantError
        If ``M`` is not of the form ``[[P, Q], [-Q, P]]`` on those pairs.
    """
    rd, rq = rows
    cd, cq = cols
    P, Q = M[np.ix_(rd, cd)], M[np.ix_(rd, cq)]
    tol = 1e-12 * max(float(np.abs(M).max()), 1e-300)
    if np.abs(M[np.ix_(rq, cq)] - P).max() > tol or np.abs(M[np.ix_(rq, cd)] + Q).max() > tol:
        raise NotRotationInvariantError("the plant's dq terms do not commute with the rotation")
    out: CArray = P - 1j * Q
    return out


@dataclass(frozen=True)
class ModalPlant:
    """One network's stationary-frame plant in modal coordinates over one sample ``T``.

    Attributes
    ----------
    lam
        Eigenvalues of ``A_ab`` [1/s], shape ``(m,)``.
    V, V_inv
        Eigenvectors and their inverse, ``(m, m)``.
    legs
        Modal input of each leg of each inverter at 1 V, ``(m, n, 3)`` [1/s]: ``V^-1 B_ab``
        times :data:`mgsim.physics.pwm.LEG_VECTORS`.
    decay
        ``exp(lam T)``.
    load
        Modal load offset ``V^-1 e_dq`` [units of x per s], ``(m,)``.
    offset
        Modal response over the sample to the load offset at angle 0, ``(m,)``.
    pairs
        The plant's ``(d, q)`` state indices.
    """

    lam: CArray
    V: CArray
    V_inv: CArray
    legs: CArray
    decay: CArray
    load: CArray
    offset: CArray
    pairs: tuple[Index, Index]
    omega: float
    T: float

    def to_modal(self, x: Array, theta: float) -> CArray:
        """Modal state of the real dq plant state ``x`` [SI] at frame angle ``theta``."""
        d, q = self.pairs
        out: CArray = self.V_inv @ (np.exp(1j * theta) * (x[d] + 1j * x[q]))
        return out

    def to_dq(self, zeta: CArray, theta: float) -> Array:
        """The real dq plant state [SI] of modal states ``zeta`` (``(m,)`` or ``(k, m)``) at
        frame angles ``theta``."""
        d, q = self.pairs
        s = np.exp(-1j * np.asarray(theta))[..., None] * (zeta @ self.V.T)
        out = np.empty((*s.shape[:-1], 2 * len(d)))
        out[..., d] = s.real
        out[..., q] = s.imag
        return out

    def advance(self, zeta: CArray, theta: float, on: Array, off: Array, v_dc: Array) -> CArray:
        """The modal state one sample later, the legs on during ``[on, off]`` [s] from the
        sample start (shape ``(n, 3, pulses)``) on DC links ``v_dc`` [V] ``(n,)``."""
        response = pulse_integrals(self.lam, self.T, on, off).sum(axis=-1)  # (m, n, 3)
        drive = np.einsum("mnl,mnl,n->m", self.legs, response, v_dc)
        out: CArray = self.decay * zeta + drive + np.exp(1j * theta) * self.offset
        return out

    def waveform(
        self,
        zeta: CArray,
        theta: float,
        on: Array,
        off: Array,
        v_dc: Array,
        tau: Array,
        start: float = 0.0,
    ) -> CArray:
        """Modal states at the instants ``tau`` [s] inside the sample (``(k, m)``), from the
        modal state ``zeta`` at ``start`` [s] (both from the sample start), the pulses as
        for :meth:`advance`."""
        t = np.asarray(tau, dtype=np.float64)
        response = pulse_integrals(self.lam, t[:, None, None, None], on[None], off[None], start)
        drive = np.einsum("mnl,mknl,n->km", self.legs, response.sum(axis=-1), v_dc)
        decay = np.exp(np.outer(t - start, self.lam))
        jw = 1j * self.omega
        turning = (decay - np.exp(jw * (t - start))[:, None]) / (self.lam - jw)[None, :]
        load = np.exp(1j * (theta + self.omega * start)) * turning * self.load[None, :]
        out: CArray = decay * zeta[None, :] + drive + load
        return out


@dataclass(frozen=True)
class StationaryNetwork:
    """One network's plant in the stationary frame, as complex matrices on space vectors,
    without its loads (they change from sample to sample on a ramp).

    Attributes
    ----------
    A
        ``A_ab`` of the plant without loads [1/s], ``(m, m)``.
    B
        Inverter inputs [1/(H)], ``(m, n)``.
    B_L
        Load-current inputs [1/F], ``(m, buses)``.
    v_o
        Position of each bus voltage among the space vectors, ``(buses,)``.
    """

    A: CArray
    B: CArray
    B_L: CArray
    v_o: Index
    pairs: tuple[Index, Index]
    omega: float
    T: float

    def modal(self, Y: Array, e: Array, extra: Array | None = None) -> ModalPlant:
        """The modal plant with the loads ``i_L = Y v`` (``Y`` on ``[v_d; v_q]`` [S]) closed
        in, the dq load offset ``e`` [units of x per s] and, if given, the dq terms
        ``extra`` ``(nx, nx)`` [1/s] added to the plant (the reactive loads' branches).

        Raises
        ------
        NotRotationInvariantError
            If ``Y`` does not commute with the rotation, or the eigenvectors are too
            ill-conditioned for the modal form (:data:`MAX_MODAL_CONDITION`).
        """
        nb = len(self.v_o)
        buses = (np.arange(nb, dtype=np.intp), np.arange(nb, 2 * nb, dtype=np.intp))
        A = self.A.copy()
        A[:, self.v_o] += self.B_L @ complex_matrix(Y, buses, buses)
        if extra is not None:
            A += complex_matrix(extra, self.pairs, self.pairs)
        lam, V = np.linalg.eig(A)
        V_inv = np.linalg.inv(V)
        if np.linalg.norm(V, 1) * np.linalg.norm(V_inv, 1) > MAX_MODAL_CONDITION:
            raise NotRotationInvariantError("the stationary-frame plant is nearly defective")
        d, q = self.pairs
        g = V_inv @ (e[d] + 1j * e[q])
        jw = 1j * self.omega
        offset = (np.exp(lam * self.T) - np.exp(jw * self.T)) / (lam - jw) * g
        legs = (V_inv @ self.B)[:, :, None] * LEG_VECTORS[None, None, :]
        return ModalPlant(
            lam, V, V_inv, legs, np.exp(lam * self.T), g, offset, self.pairs, self.omega, self.T
        )


def stationary_network(
    A: Array, B_u: Array, B_L: Array, layout: StateLayout, omega: float, T: float
) -> StationaryNetwork:
    """The stationary-frame network of a dq plant ``dx/dt = A x + B_u u + B_L i_L`` [SI]
    whose frame turns at ``omega`` [rad/s], over samples of ``T`` [s].

    Raises
    ------
    NotRotationInvariantError
        If the plant is not rotation invariant.
    """
    pairs = state_pairs(layout, A.shape[0])
    n, nb = B_u.shape[1] // 2, B_L.shape[1] // 2
    inputs = (np.arange(n, dtype=np.intp), np.arange(n, 2 * n, dtype=np.intp))
    buses = (np.arange(nb, dtype=np.intp), np.arange(nb, 2 * nb, dtype=np.intp))
    v_o = vector_positions(layout, A.shape[0], "v_od")
    return StationaryNetwork(
        complex_matrix(A, pairs, pairs) + 1j * omega * np.eye(len(pairs[0])),
        complex_matrix(B_u, pairs, inputs),
        complex_matrix(B_L, pairs, buses),
        v_o, pairs, omega, T,
    )  # fmt: skip
