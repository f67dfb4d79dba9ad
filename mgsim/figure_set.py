"""Which figures a run gets, drawn from a results file alone (``mgsim run`` and ``mgsim plot``)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from mgsim.plot_rules import Family, draw_components, legend
from mgsim.plots import overview_figure, save_figure, secondary_figure
from mgsim.png_meta import png_metadata
from mgsim.results_read import StoredResults

FIGURE_KINDS = ("overview", "secondary", "frequency", "protection", "switching")


class FigureSet(dict[str, Figure]):
    """Figures by file stem, with the results they were drawn from (for their provenance)."""

    def __init__(self, figures: dict[str, Figure], stored: StoredResults | None) -> None:
        super().__init__(figures)
        self.stored = stored


def draw_figures(stored: StoredResults, kinds: Sequence[str]) -> tuple[FigureSet, list[str]]:
    """Draw the requested figures; return them by file stem and notes on those skipped.

    ``frequency`` (like Fig 9 (a)) draws the PLL frequency of every bus (``/bus/f``); a file
    without it gets a note.
    """
    name = str(stored.attrs["scenario_name"])
    figures: dict[str, Figure] = {}
    notes: list[str] = []
    for kind in kinds:
        if kind == "overview":
            figures[f"{name}_overview"] = overview_figure(stored.overview)
        elif kind == "secondary":
            figures[f"{name}_secondary"] = secondary_figure(stored.secondary)
        elif kind == "protection":
            from mgsim.protection_plot import protection_figure

            figures[f"{name}_protection"] = protection_figure(stored)
        elif kind == "frequency" and stored.bus_f is not None:
            figures[f"{name}_frequency"] = frequency_figure(stored)
        elif kind == "switching":
            from mgsim.switching_plot import switching_figure, window_of

            window = window_of(stored)
            if window is None:
                notes.append(
                    "figure 'switching' skipped: the run has no waveform window (a "
                    "switch-level run with simulation.switching.waveforms)"
                )
            else:
                figures[f"{name}_switching"] = switching_figure(stored, window)
        elif kind == "frequency":
            notes.append(
                "figure 'frequency' skipped: the file has no /bus/f (written by an mgsim "
                "before the bus PLLs)"
            )
        else:
            notes.append(f"figure {kind!r} is unknown; choose from {', '.join(FIGURE_KINDS)}")
    return FigureSet(figures, stored), notes


def signals_figure(path: Path, signals: Sequence[str], title: str) -> Figure:
    """One panel per dataset (``group/name``) of a results file, a colour per component
    (at most :data:`mgsim.plot_rules.MAX_DRAWN`, coinciding ones marked; d solid, q dash-dot).

    Raises
    ------
    KeyError
        With the available dataset names, if a signal is not in the file or is not a time
        series.
    """
    import h5py

    fig = Figure(figsize=(10, 2.6 * len(signals) + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(len(signals), 1, sharex=True))
    with h5py.File(path, "r") as f:
        available = time_series_names(f)
        for ax, signal in zip(axes, signals, strict=True):
            key = signal.strip("/")
            if key not in available:
                raise KeyError(
                    f"{signal!r} is not a time series of the file; available: "
                    f"{', '.join(available)}"
                )
            ds = f[key]
            group = key.split("/")[0]
            time = f[f"{group}/time"][()]
            data = ds[()].reshape(len(time), len(ds.dims[1][0]), -1)
            names = [s.decode() if isinstance(s, bytes) else str(s) for s in ds.dims[1][0][()]]
            if ds.ndim == 3:
                families = [
                    Family(data[:, :, 0], "d"),
                    Family(data[:, :, 1], "q", "-."),
                ]
            else:
                families = [Family(data[:, :, 0], key.split("/")[-1])]
            drawn = draw_components(ax, time, names, families)
            if drawn.note:
                ax.set_title(f"{drawn.note}, largest peak deviation", loc="left", fontsize=9)
            unit = ds.attrs.get("units", "")
            unit = unit.decode() if isinstance(unit, bytes) else str(unit)
            ax.set_ylabel(f"{key} [{unit}]")
            ax.grid(True, linewidth=0.4, alpha=0.6)
            legend(ax, drawn.entries, bool(drawn.note), fontsize=7, ncol=4, loc="best")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(title)
    return fig


def time_series_names(f: object) -> list[str]:
    """Datasets of a results file whose first dimension is time (``group/name``)."""
    out: list[str] = []
    for group in ("bus", "line", "dg", "load"):
        if group in f:  # type: ignore[operator]
            for name, ds in f[group].items():  # type: ignore[index]
                if name in ("time", "bus", "line", "dg", "axis"):
                    continue
                if ds.ndim >= 2:
                    out.append(f"{group}/{name}")
    return out


def figure_metadata(stored: StoredResults, stem: str) -> dict[str, str]:
    """PNG provenance of a figure drawn from ``stored``: the results file, its scenario and
    hash, the command that wrote it and the one drawing now."""
    a = stored.attrs
    return png_metadata(
        stem,
        str(Path(stored.path).resolve()),
        str(a.get("scenario_name", "")),
        str(a.get("scenario_sha256", "")),
        results_command_line=str(a.get("command_line", "")),
        results_created=str(a.get("created", "")),
    )


def save_figures(
    figures: dict[str, Figure], folder: Path, stored: StoredResults | None = None
) -> list[Path]:
    """Save figures as ``folder/<stem>.png`` (each atomically); return the paths.

    Each PNG carries its provenance (:func:`figure_metadata`) from ``stored`` or, for a
    :class:`FigureSet`, the results it was drawn from.
    """
    if stored is None and isinstance(figures, FigureSet):
        stored = figures.stored
    return [
        save_figure(
            fig,
            folder / f"{stem}.png",
            figure_metadata(stored, stem) if stored is not None else None,
        )
        for stem, fig in figures.items()
    ]


def frequency_figure(stored: StoredResults) -> Figure:
    """The PLL frequency of every bus [Hz] (like Fig 9 (a)) and each genset's rotor speed
    as a frequency (dashed), the events marked, the nadir, peak and RoCoF of the run in the
    title."""
    assert stored.bus_f is not None
    data, attrs = stored.overview, stored.attrs
    fig = Figure(figsize=(10, 3.8), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    drawn = draw_components(ax, data.time, data.bus_names, [Family(stored.bus_f, "")])
    entries = list(drawn.entries)
    if stored.rotor_f is not None:  # the gensets' rotor speed, the machine's own frequency
        for g, name in enumerate(stored.genset_names):
            (line,) = ax.plot(data.time, stored.rotor_f[:, g], color="k", linewidth=1.6,
                              linestyle="--")  # fmt: skip
            entries.append((line, f"{name} rotor"))
    for t in data.event_times:
        ax.axvline(t, color="0.3", linestyle=":", linewidth=0.9)
    nadir, peak = attrs.get("frequency_nadir_value"), attrs.get("frequency_peak_value")
    rocof, window = attrs.get("frequency_rocof_value"), attrs.get("frequency_rocof_window_s")
    facts = ""
    if nadir is not None and peak is not None and rocof is not None and window is not None:
        facts = (
            f": nadir {float(nadir):.4f} Hz, peak {float(peak):.4f} Hz, "
            f"RoCoF {float(rocof):.3g} Hz/s over {1e3 * float(window):g} ms"
        )
    bw = attrs.get("frequency_pll_bandwidth_hz")
    pll = f" (SRF-PLL, {float(bw):g} Hz)" if bw is not None else ""
    note = f"; {drawn.note}" if drawn.note else ""
    ax.set_title(f"Bus frequency{pll}{facts}{note}", loc="left", fontsize=10)
    ax.set_ylabel("frequency [Hz]")
    ax.set_xlabel("time [s]")
    ax.set_xlim(float(data.time[0]), float(data.time[-1]))
    ax.grid(True, linewidth=0.4, alpha=0.6)
    legend(ax, entries, bool(drawn.note), fontsize=7, ncol=3, framealpha=0.8)
    fig.suptitle(data.title)
    return fig
