"""``summary.csv`` and one PNG per headline metric, both read back from the sweep file."""

from __future__ import annotations

import csv
import itertools
import math
from pathlib import Path

import h5py
import numpy as np
from numpy.typing import NDArray

from mgsim.atomic import atomic_path
from mgsim.sweep.store import DONE, FAILED
from mgsim.sweep.worker import METRICS

STATUS = {0: "pending", DONE: "done", FAILED: "failed"}


def _table(
    h5: Path,
) -> tuple[
    list[str], NDArray[np.float64], NDArray[np.int8], list[str], dict[str, NDArray[np.float64]]
]:
    with h5py.File(h5, "r") as f:
        names = [n.decode() if isinstance(n, bytes) else str(n) for n in f["parameters/param"][()]]
        values = f["parameters/values"][()]
        status = f["points/status"][()]
        errors = [e.decode() if isinstance(e, bytes) else str(e) for e in f["points/error"][()]]
        metrics = {k: f[f"metrics/{k}"][()] for k in METRICS}
    return names, values, status, errors, metrics


def write_summary(h5: Path, out: Path) -> Path:
    """Write ``summary.csv``: one row per point, its parameters, status and metrics."""
    names, values, status, errors, metrics = _table(h5)
    with atomic_path(out) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow(["point", *names, "status", *METRICS, "error"])
        for i, row in enumerate(values):
            ms = ["" if math.isnan(metrics[k][i]) else repr(float(metrics[k][i])) for k in METRICS]
            w.writerow([i, *(repr(float(v)) for v in row), STATUS[int(status[i])], *ms, errors[i]])
    return out


def write_figures(h5: Path, folder: Path) -> list[Path]:
    """One PNG per headline metric against the first swept parameter; one line per value
    combination of the other parameters. Failed or pending points are gaps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names, values, status, _, metrics = _table(h5)
    others = [sorted(set(values[:, j])) for j in range(1, len(names))]
    written = []
    for key, units in METRICS.items():
        fig, ax = plt.subplots(figsize=(6.4, 4.0), layout="constrained")
        for combo in itertools.product(*others):
            rows = (
                np.all(values[:, 1:] == np.array(combo), axis=1)
                if combo
                else np.ones(len(values), bool)
            )
            x = values[rows, 0]
            y = np.where(status[rows] == DONE, metrics[key][rows], np.nan)
            order = np.argsort(x, kind="stable")
            label = ", ".join(f"{n}={v:g}" for n, v in zip(names[1:], combo, strict=True))
            marker = "o" if len(x) <= 30 else None
            ax.plot(x[order], y[order], marker=marker, ms=3, label=label or None)
        ax.set_xlabel(names[0])
        ax.set_ylabel(f"{key} [{units}]")
        ax.grid(True, alpha=0.3)
        if others and len(list(itertools.product(*others))) <= 12:
            ax.legend(fontsize="small")
        path = folder / f"{key}.png"
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=110)
        plt.close(fig)
        written.append(path)
    return written
