"""The proposed controller, eqs (12)-(17): feedback linearization plus a consensus term.

Voltage loop, eq (14), with ``e = v_o - v_o*`` (eq 12) and ``s = +1`` ('plus', as printed)
or ``-1`` ('minus', the usual consensus law)::

    i_a* = E i_l + i_L - C w J v_o - C K_v e + s C (Lap(a) e)

where ``Lap(a)`` is the Laplacian of the consensus weights ``a_ij`` (``(Lap e)_i =
sum_j a_ij (e_i - e_j)``), times ``K_v`` when ``a_ij_scale`` is 'relative_to_K_v'.
Current loop, eq (17)::

    v_a = r_f i_a + v_o - w L_f J i_a + L_f di_a*/dt - L_f K_i (i_a - i_a*)

``di_a*/dt`` per ``di_ref_dt``:

* 'analytic': eq (14) differentiated along the model (1)-(6) at the sample instant. Every
  quantity is measured, so this is ``K (A x + B_L i_L) + di_L/dt`` with constant matrices;
  between reference updates ``v_o*`` is constant (the paper's assumption).
* 'backward_difference': ``(i*_k - i*_{k-1}) / T_s``; the controller stores ``i*_{k-1}``
  (blocks ``iref_d_prev``, ``iref_q_prev``).
* 'two_sample_difference': ``(i*_k - i*_{k-2}) / (2 T_s)``; the controller stores
  ``i*_{k-1}`` and ``i*_{k-2}`` (blocks ``iref_d_prev``, ``iref_q_prev``, ``iref_d_prev2``,
  ``iref_q_prev2``). NOT from the paper: the difference has a zero at the Nyquist frequency
  (z = -1), which removes the high-gain path through the stiff lines that destabilizes
  'backward_difference' on six_dg (docs/controllers.md, docs/reproduction.md section 7).
* 'omit': the term is dropped, so ``i_a`` follows ``i_a*`` through a first-order lag 1/K_i.

The matrices act on the measurement vector of :mod:`mgsim.control.base`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mgsim.control.base import ControlLaw, ReferenceStage, register, selectors
from mgsim.control.delays import (
    DelayedLinks,
    close_with_registers,
    delayed_links,
    local_weights,
    received_gain,
)
from mgsim.model.plant import Plant
from mgsim.physics.backend import Backend, Matrix
from mgsim.physics.graph import laplacian
from mgsim.scenario.control import ConsensusFBL, PIControl


def consensus_laplacian(plant: Plant, spec: ConsensusFBL) -> Matrix:
    """``Lap(a) (x) I_2`` on dq vectors, after ``a_ij_scale`` [1/s], shape ``(2n, 2n)``."""
    factor = spec.K_v if spec.a_ij_scale == "relative_to_K_v" else 1.0
    lap = laplacian(np.asarray(plant.topology.a_ij * factor, dtype=np.float64))
    mx = Backend(plant.sparse)
    return mx.kron_eye2(mx.from_dense(lap))


@register("consensus_fbl")
def build_consensus_fbl(plant: Plant, spec: ConsensusFBL | PIControl, T_s: float) -> ControlLaw:
    """Control law of eqs (12)-(17) (see the module docstring for the exact form); with
    link delays (``topology.comm_delay``), closed with the registers of
    :mod:`mgsim.control.delays`."""
    assert isinstance(spec, ConsensusFBL)
    links = delayed_links(plant)
    if links.count == 0:
        return _fbl_law(plant, spec, T_s, None)
    return close_with_registers(_fbl_law(plant, spec, T_s, links), plant, links)


def _fbl_law(
    plant: Plant, spec: ConsensusFBL, T_s: float, links: DelayedLinks | None
) -> ControlLaw:
    """The law on ``y`` or, with delayed ``links``, on ``[y; w]`` (``w`` the received
    errors, then, for 'analytic', their rates: :mod:`mgsim.control.delays`)."""
    n = plant.n
    mx = Backend(plant.sparse)
    s = selectors(plant)
    w = plant.pu.omega
    sign = 1.0 if spec.consensus_sign == "plus" else -1.0
    factor = spec.K_v if spec.a_ij_scale == "relative_to_K_v" else 1.0
    I2, Z2 = mx.eye(2 * n), mx.zeros(2 * n, 2 * n)
    lap = consensus_laplacian(plant, spec)
    m = 0 if links is None else links.count
    rates = m if spec.di_ref_dt == "analytic" else 0
    # columns of the received messages w: errors (2m), then rates (2 rates)
    on_errors = on_rates = no_w = mx.zeros(2 * n, 2 * m + 2 * rates)
    if links is not None:  # delayed neighbours leave the Laplacian for the received values
        lap = lap + local_weights(plant, links, factor)
        G = received_gain(plant, links, factor, sign)
        on_errors = mx.hstack([G, mx.zeros(2 * n, 2 * rates)])
        on_rates = mx.hstack([mx.zeros(2 * n, 2 * m), G]) if rates else no_w
    M_e = -spec.K_v * I2 + sign * lap

    # i* = K_star y (+ G w)  (eq 14); y = [x; i_L; di_L/dt; r]
    K_x = s.S_lb - w * s.C @ s.J @ s.S_v + s.C @ M_e @ s.S_v
    K_star = mx.hstack([K_x, I2, Z2, -s.C @ M_e, on_errors])

    # v_a without the d i*/dt term (eq 17)
    D = mx.hstack([(s.R - w * s.L @ s.J - spec.K_i * s.L) @ s.S_ia + s.S_v, Z2, Z2, Z2, no_w])
    D = D + spec.K_i * s.L @ K_star
    empty = (mx.zeros(2 * n, 0), mx.zeros(0, D.shape[1]), mx.zeros(0, 0))

    no_ff = mx.zeros(2 * n, D.shape[1])
    own = spec.K_i * s.L  # eq (17) reads i* through -L_f K_i (i_a - i*)
    if spec.di_ref_dt == "analytic":
        # d i*/dt = K_x (A x + B_L i_L) + d i_L/dt (+ G dw/dt, the received rates)
        K_dot = mx.hstack([K_x @ plant.net.A, K_x @ plant.net.B_L, I2, Z2, on_rates])
        D = D + s.L @ K_dot
        stage = _stage(mx, links, K_star, 0, own, None, s.L @ K_dot)
        return ControlLaw("consensus_fbl", D, *empty, (), stage=stage)
    if spec.di_ref_dt == "omit":
        stage = _stage(mx, links, K_star, 0, own, None, no_ff)
        return ControlLaw("consensus_fbl", D, *empty, (), stage=stage)
    if spec.di_ref_dt == "two_sample_difference":
        law = _two_sample_law(mx, D, K_star, s.L, T_s)
        F_s = mx.vstack([I2, Z2])
        stage = _stage(mx, links, K_star, 4 * n, own + s.L / (2 * T_s), F_s, no_ff)
        return dataclasses.replace(law, stage=stage)
    # backward difference: z = i*_{k-1}
    D = D + s.L @ K_star / T_s
    return ControlLaw(
        "consensus_fbl",
        D,
        -s.L / T_s,
        K_star.copy(),
        Z2,
        ("iref_d_prev", "iref_q_prev"),
        ("i", "i"),
        stage=_stage(mx, links, K_star, 2 * n, own + s.L / T_s, I2, no_ff),
    )


def _stage(
    mx: Backend,
    links: DelayedLinks | None,
    K_star: Matrix,
    nz: int,
    D_s: Matrix,
    F_s: Matrix | None,
    D_r: Matrix,
) -> ReferenceStage | None:
    """The reference stage of the law, on ``[y; w]`` with received messages (closed with the
    registers by :func:`mgsim.control.delays.close_with_registers`)."""
    del links  # the columns of the received messages are already in K_star and D_r
    m = K_star.shape[0]
    return ReferenceStage(
        K_star,
        mx.zeros(m, nz),
        D_s,
        mx.zeros(0, m) if F_s is None else F_s,
        D_r,
        np.full(nz, -1, dtype=np.intp),
    )


TWO_SAMPLE_BLOCKS = ("iref_d_prev", "iref_q_prev", "iref_d_prev2", "iref_q_prev2")
"""Controller-state blocks of 'two_sample_difference': ``i*_{k-1}``, then ``i*_{k-2}``."""


def _two_sample_law(mx: Backend, D: Matrix, K_star: Matrix, L: Matrix, T_s: float) -> ControlLaw:
    """``v_a = D y + L (i*_k - i*_{k-2}) / (2 T_s)`` with ``z = [i*_{k-1}; i*_{k-2}]``.

    ``D`` is eq (17) without the ``d i*/dt`` term and ``i*_k = K_star y_k`` (eq 14); ``L`` is
    ``diag(L_f)`` on dq vectors. The state update shifts ``i*_k`` into ``i*_{k-1}`` and
    ``i*_{k-1}`` into ``i*_{k-2}``.
    """
    m = K_star.shape[0]
    Z = mx.zeros(m, m)
    D_out = D + L @ K_star / (2 * T_s)
    D_z = mx.hstack([Z, -L / (2 * T_s)])
    F = mx.vstack([K_star, mx.zeros(*K_star.shape)])
    F_z = mx.block([[Z, Z], [mx.eye(m), Z]])
    return ControlLaw("consensus_fbl", D_out, D_z, F, F_z, TWO_SAMPLE_BLOCKS, ("i",) * 4)
