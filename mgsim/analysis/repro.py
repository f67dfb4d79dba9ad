"""``mgsim repro``: run the paper's experiments and write ``reproduction.md`` with figures.

:func:`reproduce` runs everything (:func:`mgsim.analysis.study.run_study`) and returns the
Markdown text, one section per function of :mod:`mgsim.analysis.sections` and
:mod:`mgsim.analysis.sections_beyond`; the narrative quotes the computed numbers, so a change
in the engine changes the text with them.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from mgsim.analysis import experiments as ex
from mgsim.analysis import figures as fg
from mgsim.analysis import relays, switch_level
from mgsim.analysis import sections as s1
from mgsim.analysis import sections_beyond as s2
from mgsim.analysis.cases import Record, run_case
from mgsim.analysis.changes import changes
from mgsim.analysis.compare_report import figure as compare_figure
from mgsim.analysis.eigen import Spectrum
from mgsim.analysis.study import VARIANT, run_study
from mgsim.results import Results

Progress = Callable[[str, int, int], None]
"""A progress callback: ``(what is starting, its number k from 1, the number of steps)``."""

SECTIONS = (
    s1.intro,
    changes,
    s1.summary,
    s1.table3,
    s1.table3_why,
    s2.secondary,
    s2.six_dg,
    s2.eigenvalues,
    s2.per_unit_base,
    s2.variant,
    s2.errata,
    relays.section,
    switch_level.section,
)
"""The report's sections in order; each renders Markdown ending in a newline."""


@dataclass
class Outcome:
    """What :func:`reproduce` produced."""

    markdown: str
    figures: list[Path] = field(default_factory=list)


def reproduce(
    figure_dir: Path | None, horizon: float | None = None, progress: Progress | None = None
) -> Outcome:
    """Run every experiment; draw figures into ``figure_dir`` (None: no figures).

    Parameters
    ----------
    figure_dir
        Folder of the PNG figures; the Markdown links them as ``figures/<name>.png``.
    horizon
        Shorten every run to this many seconds (tests); None: the scenarios' horizons.
    progress
        Called with ``(what, k, n)`` before each of the ``n`` steps (``k`` from 1): the
        experiments, then the figures.

    Returns
    -------
    Outcome
        The Markdown text and the paths of the figures written.
    """
    steps = [0]  # the experiments, and one more for the figures

    def step(what: str, k: int, n: int) -> None:
        steps[0] = n + (figure_dir is not None)
        if progress is not None:
            progress(what, k, steps[0])

    st = run_study(horizon, step)
    figs: list[Path] = []
    if figure_dir is not None:
        if progress is not None:
            progress("the figures", steps[0], steps[0])
        figs = _figures(figure_dir, horizon, st.six, st.eig_default, st.eig_variant)
        figs += [
            fg.save(compare_figure(c), figure_dir / f"switch_{c.scenario.name}.png")
            for label, carriers, c in st.switching
            if carriers == 1 and label in (ex.PI.label, "6-DG stand-in, mgsim defaults")
        ]
    return Outcome("\n".join(section(st) for section in SECTIONS), figs)


def _figures(
    folder: Path,
    horizon: float | None,
    six: list[tuple[Record, Results | None]],
    eig_default: list[tuple[float, Spectrum]],
    eig_variant: list[tuple[float, Spectrum]],
) -> list[Path]:
    out = []
    _, pi_res = run_case(ex.PI, horizon)
    _, def_res = run_case(ex.PROPOSED, horizon)
    assert pi_res is not None and def_res is not None
    out.append(fg.save(fg.overview(pi_res, "three_dg_pi: PI (Table II)"), folder / "fig4_pi.png"))
    out.append(
        fg.save(
            fg.overview(def_res, "three_dg: proposed, mgsim defaults, a_ij = 0.7"),
            folder / "fig5_proposed.png",
        )
    )
    runs = [("PI", pi_res)]
    for a in (0.0, 0.7, 1.0):
        _, r = run_case(ex.PROPOSED.with_overrides(f"controller.a_ij={a}"), horizon)
        if r is not None:
            runs.append((f"defaults, a_ij = {a:g}", r))
    for a in (0.0, 0.7):
        _, r = run_case(VARIANT.with_overrides(f"controller.a_ij={a}"), horizon)
        if r is not None:
            runs.append((f"variant, a_ij = {a:g}", r))
    t_end = float(pi_res.time[-1])
    out.append(
        fg.save(fg.line_zoom(runs, "L12", (0.45, min(0.7, t_end))), folder / "fig5c_zoom.png")
    )
    six_runs = [(rec.label, res) for rec, res in six if res is not None]
    if six_runs:
        out.append(
            fg.save(
                fg.secondary(six_runs[0][1], "six_dg: secondary control"),
                folder / "fig8_six_dg.png",
            )
        )
        stand_in = [(label, r) for label, r in six_runs if r.model.plant.gensets is None]
        genset = [(label, r) for label, r in six_runs if r.model.plant.gensets is not None]
        out.append(fg.save(fg.six_dg_figure(stand_in), folder / "fig9_six_dg.png"))
        if genset:
            out.append(
                fg.save(fg.six_dg_figure(genset + stand_in[:1]), folder / "fig9_six_dg_genset.png")
            )
    del eig_variant
    d = eig_default
    out.append(
        fg.save(
            fg.loci(d, "a_ij", "three_dg, mgsim defaults: eigenvalues over a_ij"),
            folder / "eig_aij.png",
        )
    )
    return out


def write(
    out_dir: Path,
    horizon: float | None = None,
    figures: bool = True,
    progress: Progress | None = None,
) -> Outcome:
    """Run :func:`reproduce` (``progress`` as there) and write ``out_dir/reproduction.md``
    and ``out_dir/figures/``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    result = reproduce(out_dir / "figures" if figures else None, horizon, progress)
    from mgsim.atomic import atomic_path

    target = out_dir / "reproduction.md"
    with atomic_path(target) as tmp:
        Path(tmp).write_text(result.markdown, encoding="utf-8")
        os.chmod(tmp, 0o644)
    return result
