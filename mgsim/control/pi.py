"""The conventional cascaded PI baseline (Table II gains).

Exact structure, with ``e_v = v_o* - v_o`` and ``e_i = i_a* - i_a`` (dq vectors, SI)::

    i_a* = kp_v e_v + ki_v z_v + ff (E i_l + i_L) - dec w C_f J v_o
    v_a  = kp_i e_i + ki_i z_i + ff v_o           - dec w L_f J i_a
    z_v(k+1) = z_v(k) + T_s e_v(k),   z_i(k+1) = z_i(k) + T_s e_i(k)

(``J [a_d; a_q] = [a_q; -a_d]``; ``ff`` is ``feedforward``, ``dec`` is 1 with
``decoupling``). The integrators are forward-Euler discrete integrators, so the output at
sample ``k`` uses the errors up to ``k-1`` (a sampled implementation without an algebraic
loop). With ``gain_units: pu`` the gains act on per-unit errors and outputs:
``kp_v [pu A / pu V]`` is ``kp_v I_base / V_base`` in A/V and ``kp_i [pu V / pu A]`` is
``kp_i V_base / I_base`` in V/A (integral gains alike, per second); with 'si' they are used
as given.
"""

from __future__ import annotations

import numpy as np

from mgsim.control.base import ControlLaw, ReferenceStage, register, selectors
from mgsim.model.plant import Plant
from mgsim.physics.backend import Backend
from mgsim.scenario.control import ConsensusFBL, PIControl


@register("pi")
def build_pi(plant: Plant, spec: ConsensusFBL | PIControl, T_s: float) -> ControlLaw:
    """Control law of the cascaded PI (see the module docstring)."""
    assert isinstance(spec, PIControl)
    n = plant.n
    mx = Backend(plant.sparse)
    s = selectors(plant)
    w = plant.pu.omega
    if spec.gain_units == "pu":
        gv = plant.pu.i_base / plant.pu.v_base
        gi = plant.pu.v_base / plant.pu.i_base
    else:
        gv = gi = 1.0
    kpv, kiv = spec.voltage.kp * gv, spec.voltage.ki * gv
    kpi, kii = spec.current.kp * gi, spec.current.ki * gi
    ff, dec = spec.feedforward, 1.0 if spec.decoupling else 0.0
    I2 = mx.eye(2 * n)
    Z2 = mx.zeros(2 * n, 2 * n)

    # e_v = E_v y, with y = [x; i_L; di_L/dt; r]
    E_v = mx.hstack([-s.S_v, Z2, Z2, I2])
    # i* = I_y y + I_z z,  z = [z_v; z_i]
    I_y = kpv * E_v + mx.hstack([ff * s.S_lb - dec * w * s.C @ s.J @ s.S_v, ff * I2, Z2, Z2])
    I_z = mx.hstack([kiv * I2, Z2])
    # e_i = i* - i_a
    Ei_y = I_y - mx.hstack([s.S_ia, Z2, Z2, Z2])
    Ei_z = I_z
    D = kpi * Ei_y + mx.hstack([ff * s.S_v - dec * w * s.L @ s.J @ s.S_ia, Z2, Z2, Z2])
    D_z = kpi * Ei_z + mx.hstack([Z2, kii * I2])
    F = T_s * mx.vstack([E_v, Ei_y])
    F_z = mx.eye(4 * n) + T_s * mx.vstack([mx.zeros(2 * n, 4 * n), Ei_z])
    # a limited i*: the inner loop and its integrator see it, the outer integrator holds
    dgs = np.arange(n, dtype=np.intp)
    stage = ReferenceStage(
        I_y,
        I_z,
        kpi * I2,
        T_s * mx.vstack([Z2, I2]),
        mx.zeros(2 * n, D.shape[1]),
        np.concatenate([dgs, dgs, np.full(2 * n, -1, dtype=np.intp)]),
    )
    return ControlLaw(
        "pi",
        D,
        D_z,
        F,
        F_z,
        ("pi_v_int_d", "pi_v_int_q", "pi_i_int_d", "pi_i_int_q"),
        ("v", "v", "i", "i"),
        stage=stage,
    )
