"""A genset's controls: the governor, the exciter with its voltage regulator, the stabilizer.

Each control is a small block diagram with its own states, in machine per unit, time in
seconds. The blocks are the standard ones of the dynamic-simulation tools (PSS/E, PSID, ANDES;
equations as PSID's documentation writes them, ``docs/src/component_models/{turbine_gov,avr,
pss}.md`` of NREL-Sienna/PowerSimulationsDynamics.jl):

* :class:`TGOV1`: a lag with a non-windup limit (the valve) and a lead-lag (the reheater),
  ``x_1' = (P_ref + (1 - omega) / R - x_1) / T_1`` held in ``[V_min, V_max]``,
  ``x_2' = (x_1 (1 - T_2/T_3) - x_2) / T_3``, ``tau_m = x_2 + (T_2/T_3) x_1 - D_t (omega - 1)``.
  ``P_ref`` is a power [pu]; PSS/E writes the input ``(P_ref' - (omega - 1)) / R``, the same
  law with ``P_ref' = R P_ref``.
* :class:`SEXS`: a lead-lag ``(1 + T_a s) / (1 + T_b s)`` on ``V_in = V_ref + V_s - V_t``,
  then ``K / (1 + T_e s)`` with a non-windup limit ``[E_min, E_max]`` on the field voltage.
* :class:`LeadLagPSS`: the generic stabilizer on the speed deviation, ``K_s`` times a washout
  ``T_w s / (1 + T_w s)`` and two lead-lags ``(1 + T_1 s) / (1 + T_2 s)``,
  ``(1 + T_3 s) / (1 + T_4 s)``, its output clamped to ``[L_min, L_max]`` (IEEEST without
  its torsional filter: ``A_1 .. A_6 = 0``).

A non-windup limit holds its state at the bound while the rate would push it further out
(:func:`non_windup`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


def non_windup(x: Array, rate: Array, low: float, high: float) -> Array:
    """``rate`` of a state with a non-windup limit: zero where ``x`` sits at (or beyond) a
    bound and ``rate`` points outwards."""
    out: Array = np.where(((x >= high) & (rate > 0)) | ((x <= low) & (rate < 0)), 0.0, rate)
    return out


def lead_lag_rate(x: Array, u: Array, T_n: float, T_d: float) -> Array:
    """``dx/dt`` of the lead-lag ``(1 + T_n s) / (1 + T_d s)`` realised as
    ``x' = ((1 - T_n/T_d) u - x) / T_d`` [1/s]."""
    out: Array = ((1.0 - T_n / T_d) * u - x) / T_d
    return out


def lead_lag_output(x: Array, u: Array, T_n: float, T_d: float) -> Array:
    """The lead-lag's output ``x + (T_n / T_d) u``."""
    out: Array = x + (T_n / T_d) * u
    return out


@dataclass(frozen=True)
class TGOV1:
    """The steam-turbine governor TGOV1 (module docstring); states ``[x_1, x_2]``.

    Attributes
    ----------
    R
        Droop [pu speed per pu power].
    T_1, T_2, T_3
        Valve lag, reheater lead and lag time constants [s].
    V_min, V_max
        Valve limits [pu].
    D_t
        Turbine damping [pu].
    """

    R: float = 0.05
    T_1: float = 0.1
    T_2: float = 0.2
    T_3: float = 10.0
    V_min: float = 0.0
    V_max: float = 1.2
    D_t: float = 0.0
    states: tuple[str, ...] = ("gov_x1", "gov_x2")

    def rates(self, x: Array, omega: Array, P_ref: Array) -> Array:
        """``dx/dt`` [pu/s] at speed ``omega`` [pu] and power reference ``P_ref`` [pu]."""
        x1, x2 = x
        r1 = non_windup(
            x1, (P_ref + (1.0 - omega) / self.R - x1) / self.T_1, self.V_min, self.V_max
        )
        return np.array([r1, lead_lag_rate(x2, x1, self.T_2, self.T_3)])

    def torque(self, x: Array, omega: Array) -> Array:
        """Mechanical torque ``tau_m`` [pu]."""
        out: Array = lead_lag_output(x[1], x[0], self.T_2, self.T_3) - self.D_t * (omega - 1.0)
        return out

    def steady(self, tau_m: float) -> tuple[Array, float]:
        """States and ``P_ref`` at rest (``omega = 1``) delivering ``tau_m`` [pu]."""
        return np.array([tau_m, (1.0 - self.T_2 / self.T_3) * tau_m]), tau_m


@dataclass(frozen=True)
class SEXS:
    """The simplified excitation system SEXS (module docstring); states ``[V_r, V_f]``.

    Attributes
    ----------
    K
        Gain [pu].
    T_a_over_T_b, T_b
        Lead-lag: the ratio ``T_a / T_b`` [-] and the lag ``T_b`` [s].
    T_e
        Exciter time constant [s].
    E_min, E_max
        Field-voltage limits [pu].
    """

    K: float = 20.0
    T_a_over_T_b: float = 0.4
    T_b: float = 5.0
    T_e: float = 1.0
    E_min: float = -5.0
    E_max: float = 5.0
    states: tuple[str, ...] = ("avr_vr", "avr_vf")

    def rates(self, x: Array, V_t: Array, V_ref: Array, V_s: Array) -> Array:
        """``dx/dt`` [pu/s] at terminal voltage ``V_t``, reference ``V_ref`` and stabilizer
        signal ``V_s`` [pu]."""
        V_r, V_f = x
        V_in = V_ref + V_s - V_t
        T_a = self.T_a_over_T_b * self.T_b
        V_ll = lead_lag_output(V_r, V_in, T_a, self.T_b)
        r_f = non_windup(V_f, (self.K * V_ll - V_f) / self.T_e, self.E_min, self.E_max)
        return np.array([lead_lag_rate(V_r, V_in, T_a, self.T_b), r_f])

    @staticmethod
    def field(x: Array, V_t: Array | float) -> Array:
        """The field voltage ``v_f`` [pu] (whatever the terminal voltage ``V_t``)."""
        del V_t
        out: Array = x[1]
        return out

    def steady(self, v_f: float, V_t: float, V_s: float) -> tuple[Array, float]:
        """States and ``V_ref`` at rest giving the field voltage ``v_f`` at terminal voltage
        ``V_t`` and stabilizer output ``V_s`` [pu] (``V_ref`` includes ``-V_s``)."""
        V_in = v_f / self.K
        return np.array([(1.0 - self.T_a_over_T_b) * V_in, v_f]), V_in + V_t - V_s


@dataclass(frozen=True)
class LeadLagPSS:
    """The generic two-lead-lag stabilizer on the speed deviation (module docstring);
    states ``[x_w, x_1, x_2]``.

    Attributes
    ----------
    K_s
        Gain [pu per pu speed].
    T_w
        Washout time constant [s].
    T_1, T_2, T_3, T_4
        Lead-lag time constants [s].
    L_min, L_max
        Output limits [pu].
    """

    K_s: float = 10.0
    T_w: float = 10.0
    T_1: float = 0.05
    T_2: float = 0.02
    T_3: float = 3.0
    T_4: float = 5.4
    L_min: float = -0.1
    L_max: float = 0.1
    states: tuple[str, ...] = ("pss_xw", "pss_x1", "pss_x2")

    def _stages(self, x: Array, omega: Array) -> tuple[Array, Array, Array]:
        """The washout's and the first lead-lag's outputs, and the unclamped output."""
        u = self.K_s * (omega - 1.0)
        y_w = u - x[0]
        y_1 = lead_lag_output(x[1], y_w, self.T_1, self.T_2)
        return y_w, y_1, lead_lag_output(x[2], y_1, self.T_3, self.T_4)

    def rates(self, x: Array, omega: Array) -> Array:
        """``dx/dt`` [pu/s] at speed ``omega`` [pu]."""
        y_w, y_1, _ = self._stages(x, omega)
        u = self.K_s * (omega - 1.0)
        return np.array(
            [
                (u - x[0]) / self.T_w,
                lead_lag_rate(x[1], y_w, self.T_1, self.T_2),
                lead_lag_rate(x[2], y_1, self.T_3, self.T_4),
            ]
        )

    def output(self, x: Array, omega: Array) -> Array:
        """The stabilizer signal ``V_s`` [pu], clamped."""
        out: Array = np.clip(self._stages(x, omega)[2], self.L_min, self.L_max)
        return out

    @staticmethod
    def steady() -> Array:
        """States at rest (no speed deviation: every stage at zero)."""
        return np.zeros(3)


def second_order_rates(w: Array, u: Array, a1: float, a2: float) -> Array:
    """Rates of ``1 / (1 + a1 s + a2 s^2)`` realised as ``w_1' = w_2``,
    ``a2 w_2' = u - w_1 - a1 w_2`` (``w_1`` the output, ``w_2`` its rate)."""
    return np.array([w[1], (u - w[0] - a1 * w[1]) / a2])


@dataclass(frozen=True)
class DEGOV1:
    """The Woodward diesel governor DEGOV1 with droop on the throttle; states ``[c_1, c_2,
    x_5, x_6, a, p_1, p_2]`` (the last two only with a dead time).

    Speed error ``e = 1 - omega - R (a - P_ref)`` (isochronous with ``R = 0``); electric
    control box ``(1 + T_3 s) / (1 + T_1 s + T_1 T_2 s^2)``; actuator ``K (1 + T_4 s) /
    (s (1 + T_5 s) (1 + T_6 s))`` whose integrator ``a`` (the throttle) is held in
    ``[T_min, T_max]``; the engine's dead time ``T_D`` by its second-order Pade approximant
    ``(1 - s T_D/2 + (s T_D)^2/12) / (1 + s T_D/2 + (s T_D)^2/12)`` (exact in gain, its
    phase within 1 degree of the delay's up to ``omega T_D = 1.7``); ``tau_m`` is the
    delayed throttle. (PSS/E's DEGOV1; PowerWorld's block diagram. Defaults: typical values,
    not from a source.)
    """

    R: float = 0.05
    T_1: float = 0.2
    T_2: float = 0.3
    T_3: float = 0.5
    K: float = 20.0
    T_4: float = 1.0
    T_5: float = 0.1
    T_6: float = 0.2
    T_D: float = 0.02
    T_min: float = 0.0
    T_max: float = 1.1

    @property
    def states(self) -> tuple[str, ...]:
        """State names (the dead time's two only when ``T_D > 0``)."""
        own = ("gov_c1", "gov_c2", "gov_x5", "gov_x6", "gov_a")
        return own + (("gov_p1", "gov_p2") if self.T_D > 0 else ())

    def rates(self, x: Array, omega: Array, P_ref: Array) -> Array:
        """``dx/dt`` [pu/s] at speed ``omega`` [pu] and power reference ``P_ref`` [pu]."""
        c, x5, x6, a = x[0:2], x[2], x[3], x[4]
        e = 1.0 - omega - self.R * (a - P_ref)
        box = c[0] + self.T_3 * c[1]
        out = [*second_order_rates(c, e, self.T_1, self.T_1 * self.T_2)]
        out.append((box - x5) / self.T_5)
        out.append(lead_lag_rate(x6, x5, self.T_4, self.T_6))
        out.append(non_windup(a, self.K * lead_lag_output(x6, x5, self.T_4, self.T_6),
                              self.T_min, self.T_max))  # fmt: skip
        if self.T_D > 0:
            h = self.T_D
            out += [*second_order_rates(x[5:7], a, h / 2, h * h / 12)]
        return np.array(out)

    def torque(self, x: Array, omega: Array) -> Array:
        """Mechanical torque ``tau_m`` [pu]: the throttle after the dead time."""
        del omega
        if self.T_D <= 0:
            out: Array = x[4]
            return out
        delayed: Array = x[4] - self.T_D * x[6]
        return delayed

    def steady(self, tau_m: float) -> tuple[Array, float]:
        """States and ``P_ref`` at rest (``omega = 1``) delivering ``tau_m`` [pu]."""
        own = [0.0, 0.0, 0.0, 0.0, tau_m] + ([tau_m, 0.0] if self.T_D > 0 else [])
        return np.array(own), tau_m


@dataclass(frozen=True)
class ST1A:
    """The static exciter IEEE ST1A (IEEE Std 421.5), without rate feedback, commutation
    drop or limiters other than its own; states ``[V_m, x_1, x_2, V_a]``.

    Transducer ``1 / (1 + T_R s)`` on the terminal voltage; ``V_in = V_ref + V_s - V_m``
    through two lead-lags ``(1 + T_C s) / (1 + T_B s)``, ``(1 + T_C1 s) / (1 + T_B1 s)``;
    amplifier ``K_A / (1 + T_A s)`` held in ``[V_Amin, V_Amax]``; the field voltage is the
    amplifier's output clamped to ``[V_t V_Rmin, V_t V_Rmax]`` (the bridge is fed from the
    terminal). Defaults: typical values, not from a source.
    """

    T_R: float = 0.02
    T_C: float = 1.0
    T_B: float = 10.0
    T_C1: float = 1.0
    T_B1: float = 1.0
    K_A: float = 200.0
    T_A: float = 0.02
    V_Amin: float = -6.0
    V_Amax: float = 6.0
    V_Rmin: float = -6.0
    V_Rmax: float = 6.4
    states: tuple[str, ...] = ("avr_vm", "avr_x1", "avr_x2", "avr_va")

    def rates(self, x: Array, V_t: Array, V_ref: Array, V_s: Array) -> Array:
        """``dx/dt`` [pu/s] at terminal voltage ``V_t``, reference ``V_ref`` and stabilizer
        signal ``V_s`` [pu]."""
        V_m, x1, x2, V_a = x
        V_in = V_ref + V_s - V_m
        y1 = lead_lag_output(x1, V_in, self.T_C, self.T_B)
        y2 = lead_lag_output(x2, y1, self.T_C1, self.T_B1)
        r_a = non_windup(V_a, (self.K_A * y2 - V_a) / self.T_A, self.V_Amin, self.V_Amax)
        return np.array([(V_t - V_m) / self.T_R, lead_lag_rate(x1, V_in, self.T_C, self.T_B),
                         lead_lag_rate(x2, y1, self.T_C1, self.T_B1), r_a])  # fmt: skip

    def field(self, x: Array, V_t: Array | float) -> Array:
        """The field voltage ``v_f`` [pu] at terminal voltage ``V_t``."""
        out: Array = np.clip(x[3], V_t * self.V_Rmin, V_t * self.V_Rmax)
        return out

    def steady(self, v_f: float, V_t: float, V_s: float) -> tuple[Array, float]:
        """States and ``V_ref`` at rest giving ``v_f`` at ``V_t`` and ``V_s`` [pu]."""
        V_in = v_f / self.K_A
        x1 = (1.0 - self.T_C / self.T_B) * V_in
        x2 = (1.0 - self.T_C1 / self.T_B1) * V_in
        return np.array([V_t, x1, x2, v_f]), V_in + V_t - V_s
