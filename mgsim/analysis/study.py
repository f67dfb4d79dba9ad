"""Every number of the reproduction report, computed once (:func:`run_study`).

The report's sections (:mod:`mgsim.analysis.sections`) read a :class:`Study`; nothing in it
is fitted to the paper: each field is an experiment of :mod:`mgsim.analysis.experiments` on
the shipped scenarios.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from mgsim.analysis import experiments as ex
from mgsim.analysis.cases import TWO_SAMPLE, Case, Record, build_case
from mgsim.analysis.delay_margin import DelayScan, delay_scans
from mgsim.analysis.eigen import Spectrum, spectrum
from mgsim.analysis.relays import RelayCheck, relay_checks
from mgsim.analysis.switch_level import Check, switch_level_checks
from mgsim.results import Results

VARIANT = ex.VARIANT
"""The report's variant: ``controller.di_ref_dt: two_sample_difference`` on three_dg."""

BD = "d i*/dt backward difference"
"""Label of the backward-difference reading in :func:`mgsim.analysis.experiments.table3`."""


@dataclass(frozen=True)
class Study:
    """The results of every experiment the report quotes.

    Attributes
    ----------
    sweeps
        Table III for every reading (:func:`mgsim.analysis.experiments.table3`).
    sec
        Section IV-A's secondary-control numbers.
    six
        The 6-DG case: defaults, backward difference, variant (records and results).
    bases
        The per-unit base study (one row per base).
    lines
        The DC line-model study.
    eig_default, eig_variant
        Spectra of three_dg over a_ij: mgsim's defaults and the variant.
    s_base, v_ll
        The shipped per-unit base as text.
    nyq_bd, nyq_var
        Largest ``|lambda|`` near Nyquist on six_dg: backward difference and the variant.
    plus_at
        The a_ij at which sign + (a_ij relative) turns unstable.
    ki
        ``(K_i, slowest Re s)`` over K_i (defaults, a_ij = 0.7).
    sag
        The continuous design's sag for the three_dg load step.
    radius_after
        Largest ``|lambda|`` of the default loop after the step (t = 1 s).
    relays
        The relay check of each controller on the load step (:mod:`mgsim.analysis.relays`).
    delays
        The delay scans of the consensus term (:mod:`mgsim.analysis.delay_margin`).
    switching
        Each case on the averaged and the switch-level model
        (:mod:`mgsim.analysis.switch_level`).
    """

    sweeps: dict[str, list[Record]]
    sec: ex.SecondaryRecord
    six: list[tuple[Record, Results | None]]
    bases: list[dict[str, object]]
    lines: list[Record]
    eig_default: list[tuple[float, Spectrum]]
    eig_variant: list[tuple[float, Spectrum]]
    s_base: str
    v_ll: str
    nyq_bd: float
    nyq_var: float
    plus_at: float
    ki: list[tuple[float, float]]
    sag: ex.SagEstimate
    radius_after: float
    relays: list[RelayCheck]
    delays: list[DelayScan]
    switching: list[Check]

    @property
    def pi(self) -> Record:
        """The PI baseline (Table II, feed-forward 0.95)."""
        return self.sweeps[ex.PI.label][0]

    @property
    def default(self) -> list[Record]:
        """mgsim's default reading over :data:`~mgsim.analysis.experiments.A_IJ`."""
        return self.sweeps[ex.PROPOSED.label]

    @property
    def variant(self) -> list[Record]:
        """The variant (two-sample d i*/dt) over a_ij."""
        return self.sweeps[VARIANT.label]

    def at(self, label: str, a: float) -> Record:
        """The record of reading ``label`` at consensus weight ``a``."""
        return by_a(self.sweeps[label], a)

    @property
    def six_records(self) -> tuple[Record, Record, Record]:
        """The 6-DG records: defaults, backward difference, variant."""
        default, bd, var = (r for r, _ in self.six[:3])
        return default, bd, var

    @property
    def six_genset(self) -> list[tuple[Record, Results | None]]:
        """The 6-DG runs with DG6 the genset: defaults, variant."""
        return self.six[3:]


def by_a(recs: list[Record], a: float) -> Record:
    """The record at consensus weight ``a`` of a sweep over ``A_IJ``."""
    return recs[ex.A_IJ.index(a)]


def run_study(
    horizon: float | None = None, progress: Callable[[str, int, int], None] | None = None
) -> Study:
    """Run every experiment of the report.

    Parameters
    ----------
    horizon
        Shorten every run to this many seconds (tests); None: the scenarios' horizons.
    progress
        Called with ``(what, k, n)`` before each of the ``n`` experiments (``k`` from 1).
    """
    steps: list[tuple[str, str, Callable[[], object]]] = [
        ("sweeps", "Table III: PI and the a_ij sweep", lambda: ex.table3(horizon)),
        ("sec", "secondary control of section IV-A", ex.secondary_numbers),
        ("six", "the 6-DG case", lambda: ex.six_dg(horizon)),
        ("bases", "the per-unit base study", lambda: ex.base_study(horizon)),
        ("lines", "the line-model study", lambda: ex.line_model_study(horizon)),
        ("eig_default", "eigenvalues over a_ij", lambda: ex.eig_aij(ex.PROPOSED)),
        ("eig_variant", "eigenvalues of the variant", lambda: ex.eig_aij(VARIANT)),
        ("nyq_bd", "Nyquist radius, backward difference", lambda: ex.nyquist_radius(
            Case("bd", "six_dg_inverter.yaml", ("controller.di_ref_dt=backward_difference",))
        )),
        ("nyq_var", "Nyquist radius, variant", lambda: ex.nyquist_radius(
            Case("v", "six_dg_inverter.yaml", (TWO_SAMPLE,))
        )),
        ("plus_at", "stability threshold of the '+' sign", lambda: ex.stability_threshold(
            Case("plus", "three_dg.yaml", ("controller.consensus_sign=plus",)), 0.0, 1.0
        )),
        ("ki", "the K_i sweep", lambda: ex.ki_sweep(ex.PROPOSED)),
        ("sag", "the voltage sag estimate", ex.sag_estimate),
        ("radius_after", "spectral radius after the step",
         lambda: spectrum(build_case(ex.PROPOSED), 1.0).radius),
        ("relays", "the relays on the load step", lambda: relay_checks(horizon)),
        ("delays", "the delay margin of the consensus term", delay_scans),
        ("switching", "the switch-level check", lambda: switch_level_checks(horizon)),
    ]  # fmt: skip
    values: dict[str, Any] = {}
    for k, (key, what, compute) in enumerate(steps, start=1):
        if progress is not None:
            progress(what, k, len(steps))
        values[key] = compute()
    s_base, v_ll = ex.scenario_base()
    return Study(s_base=s_base, v_ll=v_ll, **values)
