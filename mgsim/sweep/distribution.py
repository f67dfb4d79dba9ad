"""``distribution.csv``: the spread of every metric over the random axes of a sweep.

A sweep over ``communication.seed`` (``--param communication.seed=1:200:1``) runs the same
scenario with other draws of its random impairments. Its points are grouped by the values of
the other axes; per group and metric the file gives the count of finished points, the mean,
the sample standard deviation, the minimum, the 5th, 50th and 95th percentiles (linear
interpolation between order statistics) and the maximum.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mgsim.atomic import atomic_path
from mgsim.sweep.records import METRICS

RANDOM_AXES = frozenset({"communication.seed"})
"""Axes whose values are draws, not settings: the summary is taken over them."""

PERCENTILES = (5.0, 50.0, 95.0)
"""The percentiles of the summary [%]."""

COLUMNS = ("count", "mean", "std", "min", "p5", "p50", "p95", "max")
"""The statistics of each row, in order."""


@dataclass(frozen=True)
class Spread:
    """The statistics of one metric over one group of points."""

    group: tuple[str, ...]
    metric: str
    values: tuple[float, ...]
    """In the order of :data:`COLUMNS` (nan where no point finished)."""


def statistics(samples: NDArray[np.float64]) -> tuple[float, ...]:
    """Count, mean, sample standard deviation, min, percentiles and max of the finite
    ``samples`` (nan beyond the count when there are none; the deviation needs two)."""
    x = samples[np.isfinite(samples)]
    if x.size == 0:
        return (0.0, *([math.nan] * (len(COLUMNS) - 1)))
    std = float(np.std(x, ddof=1)) if x.size > 1 else math.nan
    cuts = np.percentile(x, PERCENTILES)
    return (float(x.size), float(x.mean()), std, float(x.min()), *map(float, cuts), float(x.max()))


def spreads(
    names: Sequence[str],
    text: Sequence[Sequence[str]],
    done: NDArray[np.bool_],
    metrics: dict[str, NDArray[np.float64]],
) -> list[Spread]:
    """The spread of every metric per group of points that share their non-random axes.

    Parameters
    ----------
    names
        Axis names.
    text
        Per point, its value on each axis as text.
    done
        Per point, whether it finished.
    metrics
        Per metric, its value at every point.

    Returns
    -------
    list[Spread]
        Groups in order of first appearance, metrics in the order of ``metrics``; empty when
        no axis is random.
    """
    fixed = [k for k, name in enumerate(names) if name not in RANDOM_AXES]
    if len(fixed) == len(names):
        return []
    groups: dict[tuple[str, ...], list[int]] = {}
    for i, row in enumerate(text):
        groups.setdefault(tuple(row[k] for k in fixed), []).append(i)
    out = []
    for key, members in groups.items():
        rows = np.array([i for i in members if done[i]], dtype=np.intp)
        for metric, values in metrics.items():
            out.append(Spread(key, metric, statistics(values[rows])))
    return out


def write_distribution(out: Path, names: Sequence[str], table: list[Spread]) -> Path | None:
    """Write ``table`` as CSV (a row per group and metric); None (no file) when empty."""
    if not table:
        return None
    fixed = [n for n in names if n not in RANDOM_AXES]
    with atomic_path(out) as tmp, tmp.open("w", newline="", encoding="utf-8") as fh:
        w = csv.writer(fh)
        w.writerow([*fixed, "metric", "unit", *COLUMNS])
        for row in table:
            count, *rest = row.values
            cells = [str(int(count)), *("" if math.isnan(v) else repr(v) for v in rest)]
            w.writerow([*row.group, row.metric, METRICS.get(row.metric, ""), *cells])
    return out


def console_lines(names: Sequence[str], table: list[Spread], limit: int = 4) -> list[str]:
    """A few lines for the terminal: per group (at most ``limit``), each metric's mean,
    deviation and 5/50/95th percentiles."""
    fixed = [n for n in names if n not in RANDOM_AXES]
    lines: list[str] = []
    groups = list(dict.fromkeys(r.group for r in table))
    for group in groups[:limit]:
        title = ", ".join(f"{n}={v}" for n, v in zip(fixed, group, strict=True)) or "all points"
        rows = [r for r in table if r.group == group]
        count = int(rows[0].values[0]) if rows else 0
        lines.append(f"distribution over the seeds ({title}; {count} finished points):")
        for r in rows:
            n_, mean, std, _, p5, p50, p95, _ = r.values
            if n_ == 0 or math.isnan(mean):
                continue
            lines.append(
                f"  {r.metric:38s} mean {mean:.4g} (std {std:.3g}); "
                f"p5 {p5:.4g}, p50 {p50:.4g}, p95 {p95:.4g}"
            )
    if len(groups) > limit:
        lines.append(f"  ... {len(groups) - limit} more groups in distribution.csv")
    return lines
