"""Analysis-local ablations of the proposed controller (NOT scenario options, NOT from the paper).

These laws are built by editing the matrices of a law that mgsim builds from a scenario, so
the experiments run without a schema change. They are labelled "ablation" in
docs/reproduction.md. The report's *variant* (the two-sample difference) is not here: it is
the scenario option ``controller.di_ref_dt: two_sample_difference``
(:mod:`mgsim.control.consensus_fbl`, ``scenarios/three_dg_variant.yaml``).

**Hybrid d i*/dt** (:func:`hybrid_law`). Eq (17) needs ``d i_a*/dt``. With ``i_a* = E i_l +
i_L - w C J v_o - C K_v e + s C Lap(a) e`` (eq 14) the derivative has two kinds of terms:

* the terms in the line currents and bus voltages, whose rates follow from the model (1)-(6)
  exactly (``K_x (A x + B_L i_L)``, as ``di_ref_dt: analytic`` computes them): they carry the
  stiff line admittances, and a finite difference of them is the high-gain Nyquist path that
  destabilizes ``backward_difference`` on six_dg;
* the measured load current ``i_L``, whose rate the model cannot predict when the load
  itself changes (a step): ``analytic`` uses ``Y dv/dt`` and so misses the step, and the slow
  current loop (K_i = 25/s) then lets the bus voltage sag by ~0.15 pu.

The hybrid takes the first kind analytically and the second by a backward difference,
``(i_L,k - i_L,k-1)/T_s``, with ``i_L,k-1`` as a controller state (blocks ``iload_d_prev``,
``iload_q_prev``). The load admittance is small (~0.5 pu), so this difference adds no
high-gain path, while a load step is fed through to the inverter voltage within one sample.

**Split d i*/dt** (:func:`split_law`, the report's "ablation: line currents analytic"): the
line-current feed-forward differentiated along the model, everything else of ``i*`` by
backward difference.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from mgsim.assembly import Model, control_layout
from mgsim.control.base import ControlLaw, MeasurementIndex
from mgsim.scenario.control import ConsensusFBL

HYBRID_BLOCKS = ("iload_d_prev", "iload_q_prev")
"""Controller-state blocks of the hybrid law: the load current of the previous sample."""


def hybrid_law(model: Model) -> ControlLaw:
    """The hybrid-derivative law from a model built with ``di_ref_dt: analytic``.

    Raises
    ------
    ValueError
        If the model's controller is not consensus_fbl with ``di_ref_dt: analytic``.
    """
    spec = model.scenario.controller
    if not isinstance(spec, ConsensusFBL) or spec.di_ref_dt != "analytic":
        raise ValueError("the hybrid variant starts from consensus_fbl with di_ref_dt: analytic")
    pl, law, n = model.plant, model.law, model.plant.n
    mi = MeasurementIndex(pl.nx, n)
    Lf = np.diag(np.tile(pl.L_f, 2))
    T_s = model.T_s
    D = law.D.copy()
    # analytic law: D contains + L_f * (d i_L/dt measured along the model); replace it by
    # L_f (i_L,k - i_L,k-1) / T_s
    D[:, mi.di_load] -= Lf
    D[:, mi.i_load] += Lf / T_s
    D_z = -Lf / T_s
    F = np.zeros((2 * n, mi.size))
    F[:, mi.i_load] = np.eye(2 * n)
    F_z = np.zeros((2 * n, 2 * n))
    return ControlLaw("consensus_fbl", D, D_z, F, F_z, HYBRID_BLOCKS, ("i", "i"))


def with_hybrid_derivative(model: Model) -> Model:
    """A copy of ``model`` whose primary law uses the hybrid ``d i*/dt`` (see module doc)."""
    law: ControlLaw = hybrid_law(model)
    return dataclasses.replace(model, law=law, layout=control_layout(model.plant, law))


def split_law(model: Model) -> ControlLaw:
    """Ablation: line-current feed-forward differentiated along the model, everything else
    of ``i*`` by backward difference (from a model built with ``backward_difference``)."""
    from mgsim.control.base import selectors

    spec = model.scenario.controller
    assert isinstance(spec, ConsensusFBL) and spec.di_ref_dt == "backward_difference"
    pl, law, n = model.plant, model.law, model.plant.n
    mi = MeasurementIndex(pl.nx, n)
    s = selectors(pl)
    T_s = model.T_s
    K_star = law.F.copy()
    K_line = np.zeros_like(K_star)
    K_line[:, mi.x] = s.S_lb
    K_rest = K_star - K_line
    D = law.D - s.L @ K_star / T_s + s.L @ K_rest / T_s
    D[:, mi.x] += s.L @ s.S_lb @ pl.net.A
    return ControlLaw("consensus_fbl", D, law.D_z, K_rest, law.F_z, law.blocks, law.units)


def with_split_derivative(model: Model) -> Model:
    """A copy of ``model`` using :func:`split_law`."""
    return dataclasses.replace(model, law=split_law(model))
