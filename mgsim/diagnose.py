"""Diagnose a numerical failure: is the sampled closed loop at the operating point unstable?

A run that blows up from its steady state usually does so because the closed loop (plant,
loads and primary control, sampled at ``T_s``) has a mode with ``|lambda| > 1``: then the
failure is the controller's, not the integrator's. :func:`stability_note` says which, with the
spectral radius from :func:`mgsim.analysis.eigen.spectrum`, so that a failure message can point
at ``mgsim eig``.
"""

from __future__ import annotations

import shlex
from pathlib import Path

import numpy as np

from mgsim.divergence import radius_text
from mgsim.scenario.scenario import Scenario


def stability_note(sc: Scenario, hint: str, time: float = 0.0) -> str:
    """``"; the sampled closed loop at the operating point is unstable (...)"`` or ``""``.

    Parameters
    ----------
    sc
        The scenario that failed (as run: after overrides).
    hint
        The command that lists the modes, e.g. ``mgsim eig scenarios/six_dg_inverter.yaml``.
    time
        Operating point: the loads and references in effect at this time [s].

    Returns
    -------
    str
        The verdict with the largest ``|lambda|`` of the one-sample map (the continuous
        loop's ``exp(s T_s)``), starting with ``"; "``; empty when the eigenvalues cannot be
        computed (the note must never hide the failure it explains).
    """
    from mgsim.analysis.eigen import spectrum
    from mgsim.api import build_model

    try:
        with np.errstate(all="ignore"):
            spec = spectrum(build_model(sc), time)
            radius = spec.radius
    except (ValueError, ArithmeticError, np.linalg.LinAlgError):
        return ""
    if not np.isfinite(radius):
        return ""
    loop = "sampled closed loop"
    if spec.control != "sampled":
        loop = "closed loop (continuous control)"
    verdict = "stable" if spec.stable else "unstable"
    relation = "<" if radius < 1.0 else ">" if radius > 1.0 else "="
    return (
        f"; the {loop} at the operating point (t = {time:g} s) is {verdict} (largest "
        f"|lambda| = {radius_text(radius)} {relation} 1): see `{hint}`"
    )


def eig_hint(
    scenario: Path, sets: tuple[str, ...], controller: Path | None = None, time: float = 0.0
) -> str:
    """The ``mgsim eig`` command for a failed ``mgsim run`` of ``scenario`` with ``sets``
    (``--at time`` for an operating point after the start).

    ``mgsim eig`` takes no controller preset: with one, the hint says so.
    """
    args = ["mgsim", "eig", str(scenario)]
    for item in sets:
        args += ["--set", item]
    if time > 0.0:
        args += ["--at", f"{time:g}"]
    extra = f" with the controller of {controller}" if controller is not None else ""
    return shlex.join(args) + extra
