"""Modes of a closed loop and the spectrum they make (:mod:`mgsim.analysis.eigen`, dense;
:mod:`mgsim.analysis.sparse_eigen`, the slowest modes of large networks)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

CArray = NDArray[np.complex128]


@dataclass(frozen=True)
class Mode:
    """One eigenvalue of the closed loop.

    Attributes
    ----------
    lam
        Eigenvalue of the one-sample map ``Phi`` [-] (``exp(s T_s)`` for a continuous loop).
    s
        Continuous equivalent [1/s].
    participation
        ``(state name, share)`` of the states that participate most, largest first.
    """

    lam: complex
    s: complex

    participation: tuple[tuple[str, float], ...]

    @property
    def frequency_hz(self) -> float:
        """``|Im s| / 2 pi`` [Hz]."""
        return abs(self.s.imag) / (2.0 * np.pi)

    @property
    def damping(self) -> float:
        """Damping ratio ``-Re s / |s|`` [-] (1 for ``s = 0``)."""
        mag = abs(self.s)
        return 1.0 if mag == 0.0 else -self.s.real / mag


@dataclass(frozen=True)
class Spectrum:
    """All modes of one closed loop, slowest (largest ``Re s``) first.

    Attributes
    ----------
    modes
        The modes; complex pairs both present.
    T_s
        Control sample time [s].
    control
        ``"sampled"`` or ``"continuous"``.
    time
        Operating point: the loads and references in effect at this time [s].
    of_states
        0 when ``modes`` is the whole spectrum; else the closed loop's state count, of which
        only the slowest modes were found (large networks, :mod:`mgsim.analysis.sparse_eigen`).
    """

    modes: tuple[Mode, ...]
    T_s: float
    control: str
    time: float
    of_states: int = 0

    @property
    def radius(self) -> float:
        """Spectral radius ``max |lambda|`` [-]."""
        return max(abs(m.lam) for m in self.modes)

    @property
    def slowest(self) -> float:
        """Largest real part of the continuous equivalents [1/s]."""
        return max(m.s.real for m in self.modes)

    @property
    def stable(self) -> bool:
        """Asymptotically stable: every ``|lambda| < 1`` (every ``Re s < 0``)."""
        if self.control == "continuous":
            return self.slowest < 0.0
        return self.radius < 1.0

    def verdict(self) -> str:
        """One line: stable or not, with the margin."""
        word = "stable" if self.stable else "UNSTABLE"
        found = (
            f" (the {len(self.modes)} slowest of {self.of_states} modes, ARPACK)"
            if self.of_states
            else ""
        )
        tau = -1.0 / self.slowest if self.slowest < 0 else float("inf")
        return (
            f"{word}: max |lambda| = {self.radius:.8f} ({self.control} control, "
            f"T_s = {self.T_s:g} s); slowest mode Re s = {self.slowest:.4g} 1/s"
            + (f" (time constant {tau:.3g} s)" if np.isfinite(tau) else "")
            + found
        )

    def s_values(self) -> CArray:
        """Continuous equivalents of all modes [1/s]."""
        return np.array([m.s for m in self.modes], dtype=np.complex128)

    def lam_values(self) -> CArray:
        """Eigenvalues of the one-sample map [-]."""
        return np.array([m.lam for m in self.modes], dtype=np.complex128)
