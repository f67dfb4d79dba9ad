"""Delay margin of the primary consensus term: the spectral radius of the sampled loop
against a transport delay of ``d`` control samples on every link.

The delay is modelled exactly (shift registers, :mod:`mgsim.control.delays`), so the
one-sample map of the loop with delay ``d`` is an ordinary matrix and its spectral radius
decides stability, as ``mgsim eig --param communication.delay=...`` shows point by point.
Stability need not be monotone in ``d`` (a loop unstable without delay can be stable with
one sample), so the margin is read off a scan: the largest ``d`` such that every scanned
delay up to it is stable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mgsim.analysis import experiments as ex
from mgsim.analysis.cases import Case, build_case, load_case
from mgsim.analysis.eigen import closed_loop_matrix

DELAYS = (0, 1, 2, 3, 4, 5, 6, 8, 10, 15, 20, 30)
"""Scanned delays [control samples]: every sample up to 6, then sparser, to 3 ms."""

CASES = (
    ex.PROPOSED,
    ex.VARIANT,
    Case("6-DG stand-in, mgsim defaults", "six_dg_inverter.yaml"),
)
"""The controllers and systems of the scan (the PI has no consensus term to delay)."""

GAIN_SWEEP = (
    ("analytic", 5.0),
    ("analytic", 20.0),
    ("analytic", 22.5),
    ("backward_difference", 20.0),
    ("backward_difference", 25.0),
)
"""``(di_ref_dt, a_ij [1/s])`` of the gain scan on the 3-DG system (the paper's: 0.7)."""


@dataclass(frozen=True)
class DelayScan:
    """Spectral radius against the delay of one case.

    Attributes
    ----------
    label
        The case.
    delays
        Scanned delays [samples].
    radius
        Spectral radius of the one-sample map at each delay.
    T_s
        Control sample time [s].
    gain, rate_scale
        The delay-free loop gain and its weight (:func:`delay_free_gain`); below 1: stable
        whatever the delays.
    """

    label: str
    delays: tuple[int, ...]
    radius: tuple[float, ...]
    T_s: float
    gain: float = float("nan")
    rate_scale: float = 1.0

    @property
    def margin(self) -> int | None:
        """Largest scanned delay with every scanned delay up to it stable; None when the
        loop is unstable without delay."""
        best = None
        for d, r in zip(self.delays, self.radius, strict=True):
            if r >= 1.0:
                break
            best = d
        return best

    @property
    def first_unstable(self) -> int | None:
        """Smallest scanned delay with the loop unstable; None if all are stable."""
        return next((d for d, r in zip(self.delays, self.radius, strict=True) if r >= 1), None)


def scan(case: Case, delays: tuple[int, ...] = DELAYS) -> DelayScan:
    """The spectral radius of ``case`` at every delay of ``delays`` (all links alike)."""
    radius = []
    T_s = load_case(case).simulation.T_s
    for d in delays:
        model = build_case(case.with_overrides(f"communication.delay={d * T_s!r}"))
        radius.append(float(np.max(np.abs(np.linalg.eigvals(closed_loop_matrix(model))))))
    gain, rate_scale = delay_free_gain(case, T_s)
    return DelayScan(case.label, tuple(delays), tuple(radius), T_s, gain, rate_scale)


def delay_scans() -> list[DelayScan]:
    """:func:`scan` of every case of :data:`CASES`, then of the 3-DG proposed controller at
    every reading and consensus weight of :data:`GAIN_SWEEP` (all links)."""
    out = [scan(case) for case in CASES]
    for reading, a in GAIN_SWEEP:
        label = f"proposed, {reading.replace('_', ' ')}, a_ij = {a:g}/s"
        sets = (f"controller.a_ij={a!r}", f"controller.di_ref_dt={reading}")
        out.append(scan(ex.PROPOSED.with_overrides(*sets, label=label)))
    return out


def delay_free_gain(case: Case, T_s: float, points: int = 4000) -> tuple[float, float]:
    """``(gain, rate_scale)``: ``max |S T(z) S^-1|_2`` on the unit circle, with
    ``T(z) = Phi_rc (z I - Phi_cc)^-1 Phi_cr`` the loop from the received messages back to
    the sent ones with the delay taken out (from the loop with one sample of delay on every
    link: ``Phi_cc`` the rest of the loop, ``Phi_cr`` the received messages' effect,
    ``Phi_rc`` the messages sent; per unit), and ``S`` the weight ``rate_scale`` on the
    rate messages ('analytic' only), chosen to make the gain smallest.

    With a delay of ``d`` samples the loop's eigenvalues are the zeros of
    ``det(I - z^-d T(z))`` (``d = 0`` included). When ``Phi_cc`` is stable and the gain is
    below 1, no zero lies on or outside the unit circle for any ``d``, nor for any mix of
    per-link delays (small gain: ``|z^-d| = 1`` there, and ``S`` commutes with the
    per-link delays): the loop is stable whatever the delay. The gain is infinite when
    ``Phi_cc`` itself is unstable. The circle is sampled at ``points`` angles, densest near
    ``z = 1`` where the slow modes sit. ``T_s`` is the case's control sample time [s].
    """
    model = build_case(case.with_overrides(f"communication.delay={T_s!r}"))
    phi = closed_loop_matrix(model)
    blocks = [b for b in model.layout.blocks if b.name.startswith("rx_")]
    rx = np.concatenate([np.arange(b.start, b.stop) for b in blocks])
    rates = np.concatenate([np.full(b.stop - b.start, "de" in b.name) for b in blocks])
    core = np.setdiff1d(np.arange(phi.shape[0]), rx)
    cc, cr, rc = phi[np.ix_(core, core)], phi[np.ix_(core, rx)], phi[np.ix_(rx, core)]
    if np.max(np.abs(np.linalg.eigvals(cc))) >= 1.0:
        return float("inf"), 1.0

    def gain(scale: float, count: int) -> float:
        half = np.logspace(-6, np.log10(np.pi), count // 2)
        w = np.where(rates, scale, 1.0)
        eye = np.eye(len(core))
        worst = 0.0
        for z in np.exp(1j * np.concatenate([-half[::-1], half])):
            T = w[:, None] * (rc @ np.linalg.solve(z * eye - cc, cr)) / w[None, :]
            worst = max(worst, float(np.linalg.norm(T, 2)))
        return worst

    scales = np.logspace(-2.5, 0.5, 13) if rates.any() else np.ones(1)
    best = min(scales, key=lambda s: gain(float(s), 400))
    return gain(float(best), points), float(best)


def _samples(count: int | None) -> str:
    return f"{count} sample" + ("" if count == 1 else "s")


def _row(sc: DelayScan) -> str:
    ms = 1e3 * sc.T_s
    if sc.margin is None:
        margin = "unstable without delay"
    elif sc.first_unstable is None:
        margin = (
            f"stable at every scanned delay (to {sc.delays[-1]} samples, {sc.delays[-1] * ms:g} ms)"
        )
    else:
        margin = (f"{_samples(sc.margin)} ({sc.margin * ms:g} ms); unstable at "
                  f"{sc.first_unstable} ({sc.first_unstable * ms:g} ms)")  # fmt: skip
    cert = "yes" if sc.gain < 1.0 else "no"
    radii = ", ".join(f"{d}: {r:.6f}" for d, r in zip(sc.delays, sc.radius, strict=True)
                      if d in (0, 1, 2, 5, 10, 30))  # fmt: skip
    return f"| {sc.label} | {margin} | {sc.gain:.3g} ({cert}) | {radii} |"


def _conclusion(scans: list[DelayScan]) -> str:
    """What the scans say, in words, from their numbers."""
    certified = [sc.label for sc in scans if sc.gain < 1.0]
    moved = max(abs(r - sc.radius[0]) for sc in scans[: len(CASES)] for r in sc.radius)
    finite = [f"{sc.label}: {_samples(sc.margin)}" for sc in scans
              if sc.margin is not None and sc.first_unstable is not None]  # fmt: skip
    unstable = [sc.label for sc in scans if sc.margin is None]
    text = (
        f"Stable whatever the delay (gain below 1): {', '.join(certified) or 'none'}. On the "
        f"shipped scenarios the spectral radius moves by at most {moved:.2g} over the scan: "
        "at the paper's weights the consensus term is too weak against K_v for a delay to "
        "matter. "
    )
    if finite:
        text += f"A finite margin appears at larger weights ({'; '.join(finite)}). "
    if unstable:
        text += f"Unstable already without delay: {', '.join(unstable)}. "
    return text + "A scan says nothing between and beyond its delays; the gain does."


def section(scans: list[DelayScan]) -> str:
    """The delay-margin part of the report's section 9 (Markdown)."""
    rows = "\n".join(_row(sc) for sc in scans)
    return f"""### Delay margin of the consensus term

A transport delay of d control samples on every communication link, modelled exactly (the
neighbours' errors pass through shift registers, `communication.delay`; docs/communication.md):
the spectral radius of the one-sample map for d = {", ".join(map(str, DELAYS))}, as
`mgsim eig SCENARIO --param communication.delay=0:0.003:0.0001` gives it. The margin is the
largest scanned delay with every scanned delay up to it stable. The last column but one is
the delay-free loop gain max|T(e^jθ)| (the loop from the messages received back to the
messages sent, with the delay taken out; 'analytic' weighs the rate messages to make it
smallest): below 1, the loop is stable whatever the delays, per link and mixed (small gain).

| case | delay margin | delay-free gain (any delay?) | spectral radius, d = 0, 1, 2, 5, 10, 30 |
|---|---|---|---|
{rows}

{_conclusion(scans)}
"""
