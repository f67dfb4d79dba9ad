"""Generated sequences of trips, faults, link and plug-and-play events never crash.

Every sequence either runs (finite states, every stored sample) or is refused with a
located message: an :class:`InputError` whose every problem names an input line and the
field path (``events[k]...`` or another field). No traceback of any other kind escapes.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from support import FBL, PI, THREE_DG

from mgsim.assembly import build_model
from mgsim.engine.run import simulate
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario

LINES = ("L12", "L23", "L31") * 3 + ("L99",)
DGS = ("DG1", "DG2", "DG3") * 3 + ("DG7",)
BUSES = ("B1", "B2", "B3") * 3 + ("B9",)
"""Mostly existing parts, sometimes one that does not exist."""
HORIZON = 0.004
"""40 samples: long enough for several switches, short enough for many examples."""

OPEN_CLOSE = {"line": ("line_trip", "line_reclose"), "dg": ("dg_trip", "dg_reconnect"),
              "agent": ("dg_leave", "dg_join"), "link": ("link_fail", "link_restore")}  # fmt: skip
GRID = [round(1e-4 * k, 4) for k in range(1, 40)]
"""Event times on the sample grid inside the 4 ms horizon [s]."""


@st.composite
def _story(draw: st.DrawFn) -> list[str]:
    """One part opened (and, often, closed again later), or a fault, or a shed."""
    what = draw(st.sampled_from([*OPEN_CLOSE, "fault", "shed"]))
    t1 = draw(st.sampled_from(GRID[:-1]))
    t2 = draw(st.sampled_from([t for t in GRID if t > t1]))
    if what == "fault":
        bus, r = draw(st.sampled_from(BUSES)), draw(st.sampled_from([0.0, 0.05, 1.0]))
        return [f"{{kind: bus_fault, time: {t1}, clear: {t2}, bus: {bus}, R: {r}, X: 0.01}}"]
    if what == "shed":
        bus, fraction = draw(st.sampled_from(BUSES)), draw(st.sampled_from([0.3, 1.0]))
        return [f"{{kind: load_shed, time: {t1}, bus: {bus}, fraction: {fraction}}}"]
    opens, closes = OPEN_CLOSE[what]
    if what == "line":
        part = f"line: {draw(st.sampled_from(LINES))}"
    elif what == "link":
        a, b = draw(st.permutations(["DG1", "DG2", "DG3"]))[:2]
        part = f"from: {a}, to: {draw(st.sampled_from([b, b, b, 'DG7']))}"
    else:
        part = f"dg: {draw(st.sampled_from(DGS))}"
    out = [f"{{kind: {opens}, time: {t1}, {part}}}"]
    if draw(st.booleans()):
        out.append(f"{{kind: {closes}, time: {t2}, {part}}}")
    return out


MUTATIONS = ("time: 0.0005", "time: 0.0", "time: 0.009", "clear: 0.0001", "fraction: 1.5")
"""Edits that may make an event invalid (a time off the grid rules, past the horizon, ...)."""


@st.composite
def sequences(draw: st.DrawFn) -> tuple[str, str]:
    events = [e for story in draw(st.lists(_story(), min_size=1, max_size=4)) for e in story]
    if draw(st.integers(0, 3)) == 0:  # now and then, break one event
        k = draw(st.integers(0, len(events) - 1))
        field, value = draw(st.sampled_from(MUTATIONS)).split(": ")
        head, sep, tail = events[k].partition(f"{field}: ")
        if sep:
            events[k] = head + sep + value + tail[tail.find(",") if "," in tail else -1 :]
    controller = draw(st.sampled_from([FBL, PI]))
    return controller, "[" + ", ".join(events) + "]"


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(sequences())
def test_generated_trip_sequences_run_or_are_refused_where_they_are(
    case: tuple[str, str],
) -> None:
    controller, events = case
    text = THREE_DG.format(
        horizon=HORIZON, stride=1, controller=controller, events=events,
        m1="constant_impedance", m2="constant_impedance", m3="constant_impedance",
        q1=0.0, q3=0.0,
    )  # fmt: skip
    try:
        sc = load_scenario("trips.yaml", text)
    except InputError as err:
        assert err.problems, events
        for problem in err.problems:
            assert problem.line is not None and problem.line > 0, (events, str(err))
            assert problem.path, (events, str(err))
        return
    res = simulate(build_model(sc))
    assert np.isfinite(res.x).all(), events
    assert len(res.time) == round(HORIZON / 1e-4) + 1, events
