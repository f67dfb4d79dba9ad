"""``--t-end``: a shortened run is the full run cut at t_end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mgsim.api import build_model, load_scenario, simulate
from mgsim.scenario.events import LoadRamp
from mgsim.schedule.truncate import with_horizon


def test_events_after_t_end_are_dropped_and_ramps_cut(root: Path) -> None:
    sc = load_scenario(root / "scenarios" / "six_dg_inverter.yaml")
    short = with_horizon(sc, 2.0)
    assert short.simulation.horizon == 2.0
    assert len(short.events) == 2
    ramp = short.events[1]
    assert isinstance(ramp, LoadRamp)
    assert ramp.end == 2.0 and ramp.P_to == pytest.approx(0.56, abs=1e-12)
    assert [e.kind for e in with_horizon(sc, 0.4).events] == []


def test_short_run_matches_the_full_run_on_its_span(root: Path) -> None:
    sc = load_scenario(root / "scenarios" / "six_dg_inverter.yaml")
    sc = with_horizon(sc, 1.8)  # keeps a ramp 1.5 -> 1.8 s
    full = simulate(build_model(sc))
    cut = simulate(build_model(with_horizon(sc, 1.6)))
    k = len(cut.time)
    np.testing.assert_array_equal(cut.time, full.time[:k])
    np.testing.assert_allclose(cut.bus_v_dq, full.bus_v_dq[:k], rtol=0, atol=1e-9)
    np.testing.assert_allclose(cut.line_i_dq, full.line_i_dq[:k], rtol=0, atol=1e-9)


def test_t_end_must_be_positive(root: Path) -> None:
    with pytest.raises(ValueError, match=r"^simulation\.horizon: "):
        with_horizon(load_scenario(root / "scenarios" / "three_dg.yaml"), 0.0)
