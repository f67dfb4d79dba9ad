"""Is a finished run diverging? The loop at the final operating point, and the last stretch.

A run that stays below the bound check (1e3 pu) can still be diverging: an unstable mode that
grows slowly reaches a few pu by the horizon, and the metrics then describe an unfinished
transient. After every run :func:`check_run` looks at two things:

* the spectral radius of the sampled closed loop at the final operating point (the loads and
  references in effect at the horizon; ``max |exp(s T_s)|`` for continuous control), from the
  dense eigenvalues, for loops of at most :data:`EIG_MAX_STATES` states (above, the dense
  eigenvalue problem would cost more than the run: the growth check alone decides, and the
  verdict says so);
* the growth of the last stretch: the second half of the samples after the last breakpoint
  (event, ramp end, reference update), split into :data:`WINDOWS` windows; the envelope of a
  window is the largest sample-to-sample step of any plant state (per unit), which removes the
  final operating point whatever it is. The run grows when each window's envelope exceeds the
  previous one and the last exceeds the first by :data:`MIN_RATIO` and :data:`FLOOR_PU`
  (:func:`growth`).

Either finding makes the run diverging.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.results import Results
from mgsim.threads import blas_limited

Array = NDArray[np.float64]

WINDOWS = 4
"""Windows of the last stretch [-]."""
MIN_RATIO = 1.1
"""Growth: the last window's envelope over the first's, at least [-]."""
FLOOR_PU = 1e-7
"""Growth: the last window's envelope, at least [pu per stored step] (below: rounding)."""
EIG_MAX_STATES = 300
"""Largest closed loop whose eigenvalues are computed after a run [states]."""
RADIUS_TOL = 1e-9
"""A spectral radius above ``1 + RADIUS_TOL`` is unstable [-]."""


@dataclass(frozen=True)
class Growth:
    """A growing last stretch.

    Attributes
    ----------
    ratio
        Envelope of the last window over the first [-].
    rate
        Growth rate of the envelope [1/s].
    index
        Column (state) with the largest step in the last window.
    amplitude
        That step [pu].
    span
        Length of the stretch [s].
    """

    ratio: float
    rate: float
    index: int
    amplitude: float
    span: float


def growth(
    x: Array,
    t: Array,
    windows: int = WINDOWS,
    min_ratio: float = MIN_RATIO,
    floor: float = FLOOR_PU,
) -> Growth | None:
    """The growth of samples ``x`` (rows: equally spaced times ``t`` [s]; columns: states in
    per unit), or None when they do not grow.

    The envelope of each of ``windows`` equal windows is the largest ``|x_k+1 - x_k|`` over its
    rows and all columns; the samples grow when every envelope exceeds the one before, the
    last is at least ``min_ratio`` times the first and at least ``floor`` [pu]. None as well
    when there are fewer than ``2 windows + 1`` rows (too short to judge).
    """
    if len(x) < 2 * windows + 1:
        return None
    with np.errstate(invalid="ignore", over="ignore"):
        steps = np.abs(np.diff(x, axis=0))
        per_state = np.stack([w.max(axis=0) for w in np.array_split(steps, windows)])
    return growth_of_envelopes(per_state, float(t[-1] - t[0]), min_ratio, floor)


def growth_of_envelopes(
    per_state: Array, span: float, min_ratio: float = MIN_RATIO, floor: float = FLOOR_PU
) -> Growth | None:
    """:func:`growth` from the largest step of each state in each window, ``per_state``
    ``(windows, states)`` [pu], over a stretch of ``span`` [s] (what
    :class:`mgsim.stream.growth.GrowthTracker` accumulates chunk by chunk)."""
    windows = len(per_state)
    envelope = per_state.max(axis=1)
    if not np.all(np.isfinite(envelope)) or envelope[-1] < floor or envelope[0] <= 0.0:
        return None
    if not (np.all(envelope[1:] > envelope[:-1]) and envelope[-1] >= min_ratio * envelope[0]):
        return None
    ratio = float(envelope[-1] / envelope[0])
    centres = span * (windows - 1) / windows  # between the first and the last window
    return Growth(
        ratio=ratio,
        rate=math.log(ratio) / centres if centres > 0 else math.inf,
        index=int(np.argmax(per_state[-1])),
        amplitude=float(per_state[-1].max()),
        span=span,
    )


@dataclass(frozen=True)
class Verdict:
    """Whether a finished run diverges, and why.

    Attributes
    ----------
    diverging
        The loop at the final operating point is unstable, or the last stretch grows.
    radius
        Spectral radius at the final operating point [-]; None when not computed.
    growth
        The growth of the last stretch; None when it does not grow.
    mode
        The unstable mode's largest participants ('' when stable or not computed).
    grower
        The state with the largest step at the end of a growing stretch ('' when none).
    notes
        What was not checked, and why.
    time
        The final operating point [s].
    """

    diverging: bool
    radius: float | None
    growth: Growth | None
    mode: str
    grower: str
    notes: tuple[str, ...]
    time: float

    def attrs(self) -> dict[str, Any]:
        """Attributes for the results file: ``stability_verdict`` (``diverging`` or
        ``not diverging``), ``stability_radius`` (NaN when not computed),
        ``stability_growth_ratio`` (1 when not growing), ``stability_detail``."""
        return {
            "stability_verdict": "diverging" if self.diverging else "not diverging",
            "stability_radius": float("nan") if self.radius is None else self.radius,
            "stability_growth_ratio": 1.0 if self.growth is None else self.growth.ratio,
            "stability_detail": self.detail(),
        }

    def detail(self) -> str:
        """The findings in one sentence."""
        parts = []
        if self.radius is not None:
            state = "unstable" if self.radius > 1.0 + RADIUS_TOL else "stable"
            parts.append(
                f"the closed loop at the final operating point (t = {self.time:g} s) is {state} "
                f"(largest |lambda| = {radius_text(self.radius)})"
                + (f", its growing mode in {self.mode}" if self.mode else "")
            )
        g = self.growth
        if g is not None:
            parts.append(
                f"the last {g.span:.3g} s still grow: the largest step per stored sample grew "
                f"{g.ratio:.3g}x ({g.rate:.3g} 1/s), {g.amplitude:.3g} pu at the end in "
                f"{self.grower}"
            )
        else:
            parts.append("the last stretch does not grow")
        return "; ".join([*parts, *self.notes])


def radius_text(radius: float) -> str:
    """``radius`` [-] with enough digits not to read as exactly 1 (``0.99998``, ``1.12``)."""
    for digits in range(3, 13):
        text = f"{radius:.{digits}g}"
        if float(text) != 1.0 or radius == 1.0:
            return text
    return f"{radius:.12g}"


def last_stretch(model: Model, samples: NDArray[np.int64], x: Array) -> tuple[Array, Array]:
    """The rows of ``x`` (plant states [pu] at ``samples``, time first) and their times [s]
    in the second half of the stretch after the last breakpoint, equally spaced (an appended
    last sample off the stride is dropped)."""
    keep = last_stretch_mask(model, samples)
    return x[keep], samples[keep].astype(np.float64) * model.T_s


def last_stretch_mask(model: Model, samples: NDArray[np.int64]) -> NDArray[np.bool_]:
    """Which of the stored ``samples`` form the last stretch (see :func:`last_stretch`)."""
    end = model.n_samples
    last = max((b for b in model.breakpoints() if b < end), default=0)
    keep: NDArray[np.bool_] = samples >= last + (end - last) // 2
    if len(samples) > 2 and samples[-1] - samples[-2] != samples[-2] - samples[-3]:
        keep[-1] = False  # the appended final sample is not on the stride
    return keep


def end_growth(model: Model, samples: NDArray[np.int64], x: Array) -> Growth | None:
    """:func:`growth` of the last stretch of a run: ``x`` the plant states [pu] at
    ``samples`` (time first; every sample or every ``stride``-th). The hook for a sweep's
    points (their plant states at every sample, ``SweepRun.y.T``)."""
    return growth(*last_stretch(model, samples, x))


def _genset_radius(model: Model, final: Array) -> tuple[float | None, str]:
    """Spectral radius of the sampled loop with the gensets linearized at the final state
    ``final`` [SI], and the unstable mode's largest participants ('' when stable)."""
    from mgsim.analysis.eigen import linearized_matrix

    k = max(model.n_samples - 1, 0)
    try:
        matrix, names = linearized_matrix(model.at(k), k, final)
        return _largest(matrix, names, model.T_s, continuous=False)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None, ""


@blas_limited  # BLAS threads by problem size: on 2 busy cores, 15x faster at 180 states
def _radius(model: Model, time: float) -> tuple[float | None, str]:
    """Spectral radius at ``time`` and the unstable mode's largest participants ('' when
    stable); None when it cannot be computed."""
    from mgsim.analysis.eigen import closed_loop_matrix, spectrum

    continuous = model.scenario.simulation.control == "continuous"
    try:
        if model.plant.sparse:  # the slowest modes only (ARPACK): the radius is exact
            spec = spectrum(model, time)
            worst = max(spec.modes, key=lambda m: abs(m.lam))
            unstable = spec.radius > 1.0 + RADIUS_TOL
            return spec.radius, ", ".join(n for n, _ in worst.participation) if unstable else ""
        matrix = closed_loop_matrix(model, time)
        return _largest(matrix, model.layout.names(), model.T_s, continuous)
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return None, ""


def _largest(
    matrix: Array, names: list[str], T_s: float, continuous: bool
) -> tuple[float | None, str]:
    """Spectral radius of a closed-loop matrix (``Phi``, or ``G`` when ``continuous``, as a
    one-sample radius) and, when above 1, its largest mode's leading states; None when not
    finite."""
    from mgsim.analysis.eigen import modes_of

    with np.errstate(all="ignore"):
        w = np.linalg.eigvals(matrix)
        radius = float(np.max(np.exp(w.real * T_s)) if continuous else np.max(np.abs(w)))
    if not np.isfinite(radius):
        return None, ""
    if radius <= 1.0 + RADIUS_TOL:
        return radius, ""
    worst = max(modes_of(matrix, T_s, names, continuous).modes, key=lambda m: abs(m.lam))
    return radius, ", ".join(name for name, _ in worst.participation)


def check_run(res: Results) -> Verdict:
    """The verdict on a finished run (cheap next to the run: the stored samples of the last
    stretch, and one dense eigenvalue problem for loops of at most :data:`EIG_MAX_STATES`)."""
    model = res.model
    x, t = last_stretch(model, res.sample, res.x / model.plant.scale)
    final = np.concatenate([res.x[-1], res.z[-1]])
    return verdict_of(model, growth(x, t), len(x), final)


def verdict_of(
    model: Model, found: Growth | None, stretch_rows: int, final: Array | None = None
) -> Verdict:
    """The verdict from the growth of the last stretch (``found``, of ``stretch_rows``
    stored samples) and the spectral radius at the final operating point; a model with
    gensets is linearized at its final state ``final`` [SI] (without it: growth only)."""
    time = model.n_samples * model.T_s
    notes: list[str] = []
    radius: float | None = None
    mode = ""
    if model.switching:
        notes.append("switch-level run: growth check only (no linear map to take eigenvalues of)")
    elif model.plant.gensets is not None and final is None:
        notes.append("genset run streamed: growth check only (no final state to linearize at)")
    elif model.plant.gensets is not None and final is not None:
        radius, mode = _genset_radius(model, final)
        notes.append("gensets linearized at the final state")
    elif model.size > EIG_MAX_STATES:
        notes.append(
            f"eigenvalues not computed ({model.size} states > {EIG_MAX_STATES}): growth check only"
        )
    else:
        radius, mode = _radius(model, time)
        if radius is None:
            notes.append("eigenvalues at the final operating point could not be computed")
    if found is None and stretch_rows < 2 * WINDOWS + 1:
        notes.append("the last stretch has too few stored samples to judge its growth")
    unstable = radius is not None and radius > 1.0 + RADIUS_TOL
    grower = model.layout.describe(found.index) if found is not None else ""
    diverging = unstable or found is not None
    return Verdict(diverging, radius, found, mode, grower, tuple(notes), time)
