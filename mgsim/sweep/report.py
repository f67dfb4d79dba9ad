"""``summary.csv`` and one PNG per headline metric, both read back from the sweep file."""

from __future__ import annotations

import csv
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from mgsim.atomic import atomic_path
from mgsim.sweep.distribution import (
    RANDOM_AXES,
    console_lines,
    spreads,
    statistics,
    write_distribution,
)
from mgsim.sweep.records import METRICS
from mgsim.sweep.store import DONE, FAILED
from mgsim.text import counted

STATUS = {0: "pending", DONE: "done", FAILED: "failed"}

LABELS = {
    "peak_line_current_pu": "peak line current |i_l|",
    "peak_voltage_deviation_pu": "peak bus-voltage deviation |v - v*|",
    "peak_voltage_magnitude_deviation_pu": "peak voltage-magnitude deviation ||v| - |v*||",
    "max_sharing_error_pu": "largest sharing error |P_G - P_G*| at the end",
    "first_trip_s": "first overcurrent trip",
    "diverging": "still growing at the horizon",
    "max_consensus_error": "largest consensus error |K_u,i - K_u| at any update",
}
"""Axis labels of the headline metrics (the window is the first event's, as Table III)."""

EMPTY = {"first_trip_s": "no line reaches the overcurrent pickup at any point"}
"""What a metric that is nan at every finished point means."""

INSTANTS = {"first_trip_s"}
"""Metrics that are instants on the run's clock: a change relative to them means nothing, so
their axis is not widened to a span relative to the value."""

MAX_LEGEND = 12
"""Lines labelled at most (more: the legend is left out)."""


def _text(raw: object) -> str:
    return raw.decode() if isinstance(raw, bytes) else str(raw)


@dataclass(frozen=True)
class _Table:
    names: list[str]
    units: list[str]
    categorical: list[bool]
    values: NDArray[np.float64]
    text: list[list[str]]
    status: NDArray[np.int8]
    errors: list[str]
    metrics: dict[str, NDArray[np.float64]]
    title: str


def _table(h5: Path) -> _Table:
    with h5py.File(h5, "r") as f:
        names = [_text(n) for n in f["parameters/param"][()]]
        values = f["parameters/values"][()]
        if "parameters/text" in f:  # written since categorical axes
            text = [[_text(t) for t in row] for row in f["parameters/text"][()]]
            units = [_text(u) for u in f["parameters/units"][()]]
            categorical = [bool(c) for c in f["parameters/categorical"][()]]
        else:
            text = [[f"{v:.12g}" for v in row] for row in values]
            units, categorical = [""] * len(names), [False] * len(names)
        sweep, scenario = (
            _text(f.attrs.get("sweep_name", "")),
            _text(f.attrs.get("scenario_name", "")),
        )
        title = scenario if sweep in ("", f"{scenario}_sweep") else f"{scenario}: sweep {sweep}"
        return _Table(
            names=names,
            units=units,
            categorical=categorical,
            values=values,
            text=text,
            status=f["points/status"][()],
            errors=[_text(e) for e in f["points/error"][()]],
            metrics={
                k: f[f"metrics/{k}"][()] if f"metrics/{k}" in f else np.full(len(values), np.nan)
                for k in METRICS
            },
            title=title,
        )


def write_summary(h5: Path, out: Path) -> Path:
    """Write ``summary.csv``: one row per point, its parameters, status and metrics."""
    t = _table(h5)
    with atomic_path(out) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["point", *t.names, "status", *METRICS, "error"])
        for i, row in enumerate(t.values):
            ms = [
                "" if math.isnan(t.metrics[k][i]) else repr(float(t.metrics[k][i])) for k in METRICS
            ]
            params = [
                t.text[i][j] if t.categorical[j] else repr(float(v)) for j, v in enumerate(row)
            ]
            w.writerow([i, *params, STATUS[int(t.status[i])], *ms, t.errors[i]])
    return out


def write_spread(h5: Path, out: Path) -> tuple[Path | None, list[str]]:
    """Write ``distribution.csv`` when the sweep has a random axis
    (:mod:`mgsim.sweep.distribution`); return the file (None: no random axis) and the lines
    for the terminal."""
    t = _table(h5)
    table = spreads(t.names, t.text, t.status == DONE, t.metrics)
    return write_distribution(out, t.names, table), console_lines(t.names, table)


def _label(name: str, units: str) -> str:
    return f"{name} [{units}]" if units else name


def _in_order(items: list[str]) -> list[str]:
    return list(dict.fromkeys(items))


FLAGS = {"diverging": ("no", "yes")}
"""Metrics that are yes/no flags (1 or 0), and the words on their two ticks."""


def _flag_axis(ax: Any, values: NDArray[np.float64], title: str, key: str) -> None:
    """A 0/1 flag: two labelled ticks and, in the title, how many points are flagged."""
    no, yes = FLAGS[key]
    ax.set_ylim(-0.15, 1.15)
    ax.set_yticks([0.0, 1.0], [no, yes])
    ax.set_ylabel(LABELS.get(key, key))
    flagged, judged = int(np.nansum(values == 1.0)), int(np.isfinite(values).sum())
    ax.set_title(f"{title}\n{flagged} of {judged} points {LABELS.get(key, key)}", fontsize=10)


def _span_rule(ax: Any, values: NDArray[np.float64], title: str, key: str) -> None:
    """y-limits no tighter than :data:`mgsim.plot_layout.MIN_REL_SPAN` of the value (a 0.9 %
    change is not stretched over the whole axis) and the relative range under the title;
    instants (:data:`INSTANTS`) get their range only."""
    from mgsim.plot_layout import relative_range, sweep_limits

    relative = key not in INSTANTS
    limits = sweep_limits(values) if relative else None
    if limits is not None:
        ax.set_ylim(*limits)
    note = relative_range(values, relative)
    ax.set_title(f"{title}\n{note}" if note else title, fontsize="medium")


def _legend(ax: Any, lines: list[Any], labelled: bool) -> None:
    """The legend: the combinations (when ``labelled``), failed points, and lines that
    coincide (drawn so each shows, :func:`mgsim.plot_rules.mark_overlaps`)."""
    from mgsim.plot_rules import legend, mark_overlaps

    overlaps = mark_overlaps(lines, [ln.get_label() for ln in lines])
    handles, labels = ax.get_legend_handles_labels()
    keep = [(h, lb) for h, lb in zip(handles, labels, strict=True) if labelled or "failed" in lb]
    entries = keep + overlaps[: MAX_LEGEND if labelled else 1]
    if entries:
        legend(ax, entries, own=False, fontsize="small")


def _provenance(h5: Path, key: str) -> dict[str, str]:
    """PNG text chunks of a sweep figure: the sweep file, its scenario and hash."""
    from mgsim.png_meta import png_metadata

    with h5py.File(h5, "r") as f:
        text = f["scenario"][()] if "scenario" in f else b""
        text = text if isinstance(text, bytes) else str(text).encode()
        return png_metadata(
            key,
            str(h5.resolve()),
            _text(f.attrs.get("scenario_name", "")),
            hashlib.sha256(text).hexdigest() if text else "",
            sweep_fingerprint=_text(f.attrs.get("fingerprint", "")),
        )


def write_figures(h5: Path, folder: Path, keys: tuple[str, ...] | None = None) -> list[Path]:
    """One PNG per headline metric (or those in ``keys``) against the first swept parameter;
    one line per value combination of the other parameters (labelled when there are at most
    12). Failed points
    are marked with a red x at the bottom; pending points are gaps. A categorical first
    parameter is drawn at equally spaced positions, labelled with its values. The y-axis
    spans at least a few % of the value, and the title gives the relative range."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.transforms import blended_transform_factory

    t = _table(h5)
    if t.names and set(t.names) <= RANDOM_AXES:  # draws only: the spread is the result
        return [
            _histogram(plt, t, key, units, folder, h5)
            for key, units in METRICS.items()
            if keys is None or key in keys
        ]
    n = len(t.values)
    first = [row[0] for row in t.text]
    ticks = _in_order(first) if t.categorical[0] else []
    x_all = np.array([ticks.index(v) for v in first], dtype=float) if ticks else t.values[:, 0]
    combos = _in_order(["\0".join(row[1:]) for row in t.text])
    combo_of = ["\0".join(row[1:]) for row in t.text]
    failed = t.status == FAILED
    written = []
    for key, units in METRICS.items():
        if keys is not None and key not in keys:
            continue
        fig, ax = plt.subplots(figsize=(7.0, 4.4), layout="constrained")
        lines = []
        for combo in combos:
            rows = np.array([c == combo for c in combo_of]) if n else np.zeros(0, bool)
            x = x_all[rows]
            y = np.where(t.status[rows] == DONE, t.metrics[key][rows], np.nan)
            order = np.argsort(x, kind="stable")
            parts = combo.split("\0") if len(t.names) > 1 else []
            label = ", ".join(f"{nm}={v}" for nm, v in zip(t.names[1:], parts, strict=True))
            marker = "o" if len(x) <= 30 else None
            style = "steps-mid" if key in FLAGS else "default"  # a flag does not interpolate
            lines += ax.plot(
                x[order], y[order], marker=marker, ms=3, label=label or "", drawstyle=style
            )
        if failed.any():
            ax.plot(
                x_all[failed],
                np.full(int(failed.sum()), 0.03),
                "x",
                color="tab:red",
                ms=7,
                transform=blended_transform_factory(ax.transData, ax.transAxes),
                label=f"failed ({counted(int(failed.sum()), 'point')}, see summary.csv)",
                clip_on=False,
            )
        done = t.status == DONE
        if done.any() and not np.isfinite(t.metrics[key][done]).any():
            note = EMPTY.get(key, "no value at any point")
            ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center")
            ax.set_yticks([])
            if not ticks and np.ptp(x_all) > 0:
                ax.set_xlim(float(x_all.min()), float(x_all.max()))
        if ticks:
            ax.set_xticks(range(len(ticks)), ticks)
            ax.set_xlim(-0.5, len(ticks) - 0.5)
        ax.set_xlabel(_label(t.names[0], t.units[0]))
        if key in FLAGS:
            _flag_axis(ax, np.where(done, t.metrics[key], np.nan), t.title, key)
        else:
            ax.set_ylabel(f"{LABELS.get(key, key)} [{units}]")
            _span_rule(ax, np.where(done, t.metrics[key], np.nan), t.title, key)
        ax.grid(True, alpha=0.3)
        _legend(ax, lines, len(combos) > 1 and len(combos) <= MAX_LEGEND)
        path = folder / f"{key}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110, metadata=_provenance(h5, key))
        plt.close(fig)
        written.append(path)
    return written


ROUND_OFF = 1e-9
"""A spread over the seeds below this fraction of the mean is round-off, not drawn."""


def _histogram(plt: Any, t: _Table, key: str, units: str, folder: Path, h5: Path) -> Path:
    """``folder/<key>.png``: the histogram of a metric over the seeds, its mean (solid) and
    5th and 95th percentiles (dashed) marked."""
    fig, ax = plt.subplots(figsize=(7.0, 4.4), layout="constrained")
    values = t.metrics[key][(t.status == DONE) & np.isfinite(t.metrics[key])]
    count, mean, std, _, p5, p50, p95, _ = statistics(values)
    if count == 0:
        ax.text(0.5, 0.5, EMPTY.get(key, "no value at any point"), transform=ax.transAxes,
                ha="center", va="center")  # fmt: skip
        ax.set_yticks([])
    elif np.ptp(values) <= ROUND_OFF * max(abs(mean), 1e-300):
        note = f"every seed gives {mean:.6g}"
        note += f"\n(spread {np.ptp(values):.2g}: round-off)" if np.ptp(values) > 0 else ""
        ax.text(0.5, 0.5, note, transform=ax.transAxes, ha="center", va="center")
        ax.set_xticks([])
        ax.set_yticks([])
    else:
        bins = int(min(40, max(5, count // 5)))
        ax.hist(values, bins=bins, color="tab:blue", alpha=0.75)
        ax.axvline(mean, color="black", linewidth=1.2, label=f"mean {mean:.4g}")
        for q, name in ((p5, "p5"), (p95, "p95")):
            ax.axvline(q, color="black", linestyle="--", linewidth=0.9, label=f"{name} {q:.4g}")
        ax.legend(fontsize=8)
    ax.set_xlabel(f"{LABELS.get(key, key)} [{units}]")
    ax.set_ylabel("points (seeds)")
    spread = "" if count < 2 else f"; std {std:.3g}, median {p50:.4g}"
    ax.set_title(f"{t.title}: {int(count)} seeds{spread}", fontsize=10)
    ax.grid(True, alpha=0.3)
    path = folder / f"{key}.png"
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110, metadata=_provenance(h5, key))
    plt.close(fig)
    return path
