"""What a switch-level run reports beyond the samples: over-modulation at every sample, and
the waveforms inside the carrier periods of the requested windows with their distortion and
ripple.

Distortion is measured without assuming the window holds whole fundamental cycles (at 10 kHz
and 60 Hz a cycle is 166.7 carrier periods): the DC and fundamental components are fitted by
least squares over the window, and

* ``THD = rms(residual) / rms(fundamental)`` [-], the residual being the signal less its DC
  and fundamental parts: every harmonic, interharmonic and carrier sideband together (the
  "distortion as RMS minus fundamental" of the switching-model literature);
* ``ripple`` [A or V]: the largest peak-to-peak of that residual within one carrier period.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]

WAVEFORM_SIGNALS = {
    "i_a": ("dg", "A", "filter current of each DG"),
    "v_o": ("bus", "V", "bus (filter capacitor) voltage"),
    "i_l": ("line", "A", "line current"),
    "v_inv": ("dg", "V", "bridge phase voltage (pole voltage less the three legs' mean)"),
}
"""Signals of a waveform window: ``name -> (element kind, unit, meaning)``; each is stored
per phase a, b, c."""

DISTORTION_SIGNALS = ("i_a", "v_o", "i_l")
"""The signals whose THD and ripple are reported (phase a)."""


@dataclass(frozen=True)
class Waveform:
    """One window's waveforms on the fine grid.

    Attributes
    ----------
    time
        Instants [s], ``(P,)``.
    signals
        Per name of :data:`WAVEFORM_SIGNALS`, the phase values ``(P, elements, 3)`` [A or V].
    thd, ripple
        Per name of :data:`DISTORTION_SIGNALS`, per element: THD [-] and ripple [A or V] of
        phase a.
    """

    start: float
    end: float
    time: Array
    signals: dict[str, Array]
    thd: dict[str, Array]
    ripple: dict[str, Array]


@dataclass(frozen=True)
class SwitchingReport:
    """The bridge settings of the run and what it reports.

    Attributes
    ----------
    overmodulation
        Per sample (every one) and DG, the fraction of its carrier periods whose duty ratios
        were clipped [-], ``(N + 1, n)`` (the last sample has no period: 0).
    """

    carriers: int
    T_c: float
    V_dc: float
    modulation: str
    angle: str
    overmodulation: Array
    waveforms: tuple[Waveform, ...]
    start: str = "averaged"
    period: int = 0
    """Common period of carrier and fundamental [samples] (0: none)."""
    start_distance: float = float("nan")
    """With ``start: periodic``: ``max |X_0 - X_averaged|`` [pu], how far the averaged
    steady state is from the periodic one (nan otherwise)."""
    repeat_error: float = float("nan")
    """With ``start: periodic`` and nothing changing in the first period: ``max |X_L - X_0|``
    [pu] (nan otherwise)."""

    def overmodulated_share(self) -> Array:
        """Per DG, the fraction of all its carrier periods that over-modulated [-]."""
        rows = max(len(self.overmodulation) - 1, 1)
        out: Array = self.overmodulation[:-1].sum(axis=0) / rows
        return out


def fundamental_fit(time: Array, signal: Array, omega: float) -> tuple[Array, Array]:
    """The DC and fundamental parts of ``signal`` ``(P, k)`` at ``omega`` [rad/s], fitted by
    least squares over ``time`` [s]: the fit ``(P, k)`` and the fundamental's amplitude
    ``(k,)``."""
    basis = np.stack([np.ones_like(time), np.cos(omega * time), np.sin(omega * time)], axis=1)
    coef, *_ = np.linalg.lstsq(basis, signal, rcond=None)
    fit: Array = basis @ coef
    return fit, np.hypot(coef[1], coef[2])


def distortion(time: Array, signal: Array, omega: float, per_carrier: int) -> tuple[Array, Array]:
    """``(THD [-], ripple [units of signal])`` of each column of ``signal`` ``(P, k)`` on a
    uniform grid of ``per_carrier`` points per carrier period, starting at a period's start
    (see the module docstring); a column with no fundamental has THD inf."""
    fit, amplitude = fundamental_fit(time, signal, omega)
    residual = signal - fit
    rms = np.sqrt(np.mean(residual**2, axis=0))
    with np.errstate(divide="ignore", invalid="ignore"):
        thd = np.where(amplitude > 0, rms / (amplitude / np.sqrt(2.0)), np.inf)
    whole = len(time) // per_carrier * per_carrier
    periods = residual[:whole].reshape(-1, per_carrier, signal.shape[1])
    ripple = (periods.max(axis=1) - periods.min(axis=1)).max(axis=0, initial=0.0)
    return thd, ripple
