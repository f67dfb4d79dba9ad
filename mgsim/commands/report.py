"""Terminal rendering of results, shared by ``run`` and ``inspect``: the metrics table (one
row per metric, with its unit; one column per window, in as many blocks of columns as the
width needs, so no row wraps) and the overcurrent check."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # loaded by the functions that need them (start-up: mgsim/cli.py)
    import numpy as np
    from rich.console import Console

    from mgsim.results_read import StoredResults

GAP = 2
"""Spaces between columns."""
BETWEEN_NOTE = "between samples: the peak of the exact solution inside the sample intervals"


def _fmt(value: float, digits: int = 4) -> str:
    if not math.isfinite(value):
        return "-"
    return f"{value:.{digits}g}"


def _argmax_name(values: np.ndarray, names: tuple[str, ...]) -> tuple[float, str]:
    import numpy as np

    if values.size == 0:
        return float("nan"), ""
    k = int(np.nanargmax(values)) if np.isfinite(values).any() else 0
    return float(values[k]), names[k]


def _largest(values: np.ndarray) -> float:
    """The largest value, nan for none."""
    import numpy as np

    finite = values[np.isfinite(values)]
    return float(finite.max()) if finite.size else float("nan")


def metric_rows(stored: StoredResults) -> list[tuple[str, list[str]]]:
    """``(metric [unit], one cell per window)`` of the metrics table: Table III and beyond,
    the worst component of each, for the whole run and then each event's window."""
    import numpy as np

    m, lines = stored.metrics, stored.overview.line_names
    cont = "line_peak_continuous" in m
    band = float(stored.attrs.get("metrics.settling_band", 0.02))
    rows: list[tuple[str, list[str]]] = []

    def add(label: str, cells: list[str]) -> None:
        rows.append((label, cells))

    windows = range(len(stored.window_labels))
    peaks = [_argmax_name(m["line_peak"][w], lines) for w in windows]
    add("peak |i_l| [pu] (line)", [f"{_fmt(p)} {name}".rstrip() for p, name in peaks])
    if cont:
        add(
            "  between samples [pu]",
            [_fmt(_largest(m["line_peak_continuous"][w])) for w in windows],
        )
    add("peak |v - v*| [pu]", [_fmt(_largest(m["v_dev_vec"][w])) for w in windows])
    if cont:
        add(
            "  between samples [pu]",
            [_fmt(_largest(m["v_dev_vec_continuous"][w])) for w in windows],
        )
    add("peak ||v| - |v*|| [pu]", [_fmt(_largest(m["v_dev_mag"][w])) for w in windows])
    add(
        "i_l overshoot [% of the change]",
        [_percent(_largest(m["line_overshoot"][w])) for w in windows],
    )
    settling = []
    for w in windows:
        s = m["p_settling"][w]
        settling.append("unsettled" if np.isnan(s).any() else _fmt(_largest(s)))
    add(f"P_G settling, {100 * band:g} % band [s]", settling)
    add("|P_G - P_G*| at the end [pu]", [_fmt(_largest(m["sharing_error"][w])) for w in windows])
    return rows


def metrics_lines(stored: StoredResults, width: int) -> list[str]:
    """The metrics table as plain lines no longer than ``width`` (the console's) where the
    metric column and one window fit: windows beyond the width go to a further block."""
    rows = metric_rows(stored)
    headers = list(stored.window_labels)
    label_w = max(len("metric"), *(len(label) for label, _ in rows))
    col_w = [max(len(h), *(len(cells[k]) for _, cells in rows)) for k, h in enumerate(headers)]
    blocks: list[list[int]] = [[]]
    used = label_w
    for k, w in enumerate(col_w):
        if blocks[-1] and used + GAP + w > width:
            blocks.append([])
            used = label_w
        blocks[-1].append(k)
        used += GAP + w
    out = ["Transient metrics, at every control sample (pu: of the scenario base)"]
    for block in blocks:
        out.append(_line(label_w, col_w, block, "metric", headers))
        out += [_line(label_w, col_w, block, label, cells) for label, cells in rows]
    if "line_peak_continuous" in stored.metrics:
        out.append(BETWEEN_NOTE)
    return out


def _line(label_w: int, col_w: list[int], block: list[int], label: str, cells: list[str]) -> str:
    """One row of the table: the label, then the cells of the windows in ``block``."""
    parts = [label.ljust(label_w), *(cells[k].rjust(col_w[k]) for k in block)]
    return (" " * GAP).join(parts).rstrip()


def _percent(ratio: float) -> str:
    """A ratio as a percentage: 3 significant digits, whole numbers from 100 % on."""
    if not math.isfinite(ratio):
        return "-"
    pct = 100 * ratio
    return f"{pct:.0f}" if abs(pct) >= 100 else f"{pct:.3g}"


def protection_line(stored: StoredResults) -> str:
    """One line on the overcurrent check: which lines reach the pickup, and when."""
    pickup = float(stored.attrs.get("metrics.overcurrent_pickup_pu", float("nan")))
    times = stored.metrics["overcurrent_time"]
    hits = [
        f"{name} at {t:.4g} s"
        for name, t in zip(stored.overview.line_names, times, strict=True)
        if math.isfinite(t)
    ]
    if not hits:
        return f"protection: no line current reaches the {pickup:g} pu pickup"
    return f"protection: line current reaches the {pickup:g} pu pickup on " + ", ".join(hits)


def consensus_line(stored: StoredResults) -> str | None:
    """One line on a secondary consensus explicit in time: its iterations and the largest
    disagreement with the exact utilization level it left; None when it is not explicit."""
    import numpy as np

    sec = stored.secondary
    if sec.iteration_time is None or sec.consensus_error is None or not len(sec.update_time):
        return None
    steps = sec.iteration_time.shape[1] - 1
    period = float(sec.iteration_time[0, 1] - sec.iteration_time[0, 0]) if steps else 0.0
    worst = int(np.argmax(sec.consensus_error))
    line = (
        f"secondary consensus: explicit in time, {steps} iterations of {1e3 * period:.4g} ms "
        f"per update; largest |K_u,i - K_u| {sec.consensus_error[worst]:.3g} "
        f"(the update applied at {sec.update_time[worst]:.4g} s)"
    )
    rates = sec.consensus_rate
    if rates is None or not np.isfinite(rates).any():
        return line
    slow = float(np.nanmax(rates))
    if slow >= 1.0:
        return (
            f"{line}\nwarning: the delayed secondary consensus does not converge: its "
            f"disagreement grows by |z| = {slow:.4g} per iteration without losses (>= 1); "
            "lower secondary.consensus.step or the delays (docs/communication.md, Levin-May)"
        )
    return f"{line}; without losses the disagreement shrinks by |z| = {slow:.4g} per iteration"


def frequency_lines(stored: StoredResults) -> list[str]:
    """The bus frequencies (PLL, every control sample): nadir, peak, RoCoF and settling over
    the run, then the same in each event window."""
    a = stored.attrs
    if "frequency_nadir_value" not in a:
        return []
    line = (
        f"frequency (PLL {float(a['frequency_pll_bandwidth_hz']):g} Hz, every sample): nadir "
        f"{float(a['frequency_nadir_value']):.4f} Hz at {a['frequency_nadir_bus']} "
        f"{float(a['frequency_nadir_time']):.4f} s, peak {float(a['frequency_peak_value']):.4f}"
        f" Hz at {a['frequency_peak_bus']} {float(a['frequency_peak_time']):.4f} s, RoCoF "
        f"{float(a['frequency_rocof_value']):.3g} Hz/s over "
        f"{1e3 * float(a['frequency_rocof_window_s']):g} ms"
    )
    if "frequency_window_label" not in a:  # a file written before the windows
        return [line]
    band = float(a["frequency_settling_band_hz"])
    lines = [f"{line}; settled within {band:g} Hz after {float(a['frequency_settling_s']):.4f} s"]
    labels = [str(x) for x in a["frequency_window_label"]]
    for k in range(1, len(labels)):
        value = {n: float(a[f"frequency_window_{n}_value"][k]) for n in ("nadir", "peak", "rocof")}
        lines.append(
            f"  {labels[k]}: nadir {value['nadir']:.4f} Hz at {a['frequency_window_nadir_bus'][k]}"
            f", peak {value['peak']:.4f} Hz at {a['frequency_window_peak_bus'][k]}, RoCoF "
            f"{value['rocof']:.3g} Hz/s, settled within {band:g} Hz after "
            f"{float(a['frequency_window_settling_s'][k]):.4f} s"
        )
    return lines


def print_metrics(stored: StoredResults, console: Console) -> None:
    """Print the metrics table (fitted to the console's width) and the protection check."""
    for text in metrics_lines(stored, console.width):
        console.print(text, soft_wrap=True)
    console.print(protection_line(stored), soft_wrap=True)
    consensus = consensus_line(stored)
    if consensus is not None:
        console.print(consensus, soft_wrap=True)
    for text in stored.limiters:
        console.print(f"limiter: {text}", soft_wrap=True)
    for text in stored.switching:
        console.print(f"switching: {text}", soft_wrap=True)
    for text in frequency_lines(stored):
        console.print(text, soft_wrap=True)
    for text in relay_lines(stored):
        console.print(text, soft_wrap=True)
    for d in stored.resets:
        lost = f"; {d.energy:.4g} J of stored energy discarded by the ideal breaker"
        console.print(f"at {d.time:.4f} s: {d.what}{lost if d.energy else ''}", soft_wrap=True)


def _closest(stored: StoredResults) -> list[str]:
    """The element of the overcurrent and of the ride-through relays nearest to operating
    (:func:`mgsim.protection.nearest_margin`)."""
    from mgsim.protection import nearest_margin

    out = []
    for prefix in ("OC-", "RT-", "FRT-", "UVLS-"):
        m = nearest_margin(stored.margins, prefix)
        if m is not None:
            unit = "Hz" if prefix == "FRT-" else "pu"
            out.append(
                f"{m.relay} {m.element}: {100 * m.progress:.3g} % of its operate time, "
                f"measured {m.extreme:.4g} {unit} against {m.threshold:g} {unit}"
            )
    return out


RELAYS_LISTED = 20
"""At most this many relay operations are printed (the results file holds every one)."""


def relay_lines(stored: StoredResults) -> list[str]:
    """The trip log of ``protection.relays`` (nothing when the scenario has none), and what
    the acting relays did (``protection.act``)."""
    if not stored.relays:
        return []
    acts = str(stored.attrs.get("protection_actions", ""))
    how = "they watch and report; they do not act"
    if acts:
        how = "the relays act: the trips and sheds they made are in the run's events"
    if not stored.trips:
        return [f"relays: none would operate ({how})"] + [
            f"  closest: {text}" for text in _closest(stored)
        ]
    lines = [f"relays: {len(stored.trips)} would operate ({how})"]
    lines += [f"  {t.describe()}" for t in stored.trips[:RELAYS_LISTED]]
    if len(stored.trips) > RELAYS_LISTED:
        lines.append(f"  ... {len(stored.trips) - RELAYS_LISTED} more in /protection of the file")
    lines += [f"  action: {line}" for line in acts.splitlines()]
    return lines
