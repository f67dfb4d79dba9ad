"""Per-unit base quantities (DESIGN.md section 3, amplitude-invariant Park transform)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class PerUnit:
    """Base quantities of a per-unit system.

    Attributes
    ----------
    s_base
        Three-phase apparent power base [VA].
    v_base
        Voltage base: the phase peak voltage ``sqrt(2/3) * v_ll_rms`` [V].
    i_base
        Current base ``2 s_base / (3 v_base)``: the phase peak current [A].
    z_base
        Impedance base ``v_base / i_base`` [ohm].
    omega
        Nominal angular frequency ``2 pi f`` [rad/s].
    """

    s_base: float
    v_base: float
    i_base: float
    z_base: float
    omega: float


def per_unit_base(s_base: float, v_ll_rms: float, f_nominal: float) -> PerUnit:
    """Build the per-unit base from three-phase power [VA], line-to-line RMS voltage [V] and
    nominal frequency [Hz].

    With the amplitude-invariant transform ``P = 3/2 (v_d i_d + v_q i_q)``, a dq voltage of
    1 pu and a dq current of 1 pu in phase carry exactly ``s_base``.
    """
    v_base = math.sqrt(2.0 / 3.0) * v_ll_rms
    i_base = 2.0 * s_base / (3.0 * v_base)
    return PerUnit(
        s_base=s_base,
        v_base=v_base,
        i_base=i_base,
        z_base=v_base / i_base,
        omega=2.0 * math.pi * f_nominal,
    )
