"""Under-voltage load shedding: each stage operates its delay after the bus voltage went
below its threshold (within one sample), acts as a load_shed of its fraction of the load the
bus has then, and bad settings are located."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mgsim.acting import acted_scenario, relay_trips
from mgsim.api import build_model, simulate
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.scenario.scenario import Scenario
from mgsim.schedule.truncate import with_horizon

ROOT = Path(__file__).resolve().parent.parent
STAGES = (
    "[{threshold: 0.9, delay: 0.02, fraction: 0.2}, {threshold: 0.8, delay: 0.05, fraction: 0.3}]"
)
FAULT = "events=[{kind: bus_fault, time: 0.1, clear: 0.3, bus: B2, R: 0.5, X: 0.3}]"


def _scenario(*sets: str, act: bool = True) -> Scenario:
    base = (FAULT, f"protection.act={'true' if act else 'false'}")
    overrides = tuple(map(parse_override, base + sets))
    return with_horizon(
        load_scenario(ROOT / "scenarios" / "three_dg_pi.yaml", overrides=overrides), 0.4
    )


def test_each_stage_operates_its_delay_after_the_dip() -> None:
    relays = f"protection.relays=[{_uvls('B2', STAGES)}]"
    sc = _scenario(relays, act=False)
    trips = {t.relay: t for t in relay_trips(sc)}
    assert set(trips) == {"UVLS-B2-1", "UVLS-B2-2"}
    for name, delay in (("UVLS-B2-1", 0.02), ("UVLS-B2-2", 0.05)):
        trip = trips[name]
        assert trip.pickup_time + delay - 1e-9 <= trip.time < trip.pickup_time + delay + 1e-4
        assert trip.value < trip.threshold and trip.device == "load B2"
    # the measured dip itself, from a run's stored voltages: below 0.8 pu from the fault on
    res = simulate(build_model(sc.model_copy(update={"simulation": sc.simulation.model_copy(
        update={"output_stride": 1})})))  # fmt: skip
    v = np.hypot(res.bus_v_dq[:, 1, 0], res.bus_v_dq[:, 1, 1])
    first_below = res.time[np.argmax(v < 0.8)]
    assert trips["UVLS-B2-2"].pickup_time == pytest.approx(first_below, abs=1e-4)


def test_acting_stages_shed_their_fraction_of_what_is_left() -> None:
    relays = f"protection.relays=[{_uvls('B2', STAGES)}]"
    sc = _scenario(relays)
    acted, actions = acted_scenario(sc)
    sheds = [e for e in acted.events if e.kind == "load_shed"]
    assert [(e.bus, e.fraction) for e in sheds] == [("B2", 0.2), ("B2", 0.3)]
    for act, shed in zip(actions, sheds, strict=True):
        assert shed.time == pytest.approx(act.operated + 0.05)  # the breaker time
        assert "shed" in act.describe() and "load B2" in act.describe()
    res = simulate(build_model(acted))
    p_set, t = res.p_set[:, 1], res.time
    before = float(p_set[0])
    assert p_set[t < sheds[0].time - 1e-9].max() == pytest.approx(before, rel=1e-12)
    between = p_set[(t > sheds[0].time + 1e-9) & (t < sheds[1].time - 1e-9)]
    assert between == pytest.approx(before * 0.8, rel=1e-12)
    assert p_set[t > sheds[1].time + 1e-9] == pytest.approx(before * 0.8 * 0.7, rel=1e-12)


def _uvls(bus: str, stages: str) -> str:
    return f"{{kind: under_voltage_load_shedding, bus: {bus}, stages: {stages}}}"


ONE = "[{threshold: 0.9, delay: 0.1, fraction: 0.2}]"


@pytest.mark.parametrize(
    ("relay", "where", "says"),
    [
        (_uvls("B9", ONE), "protection.relays[0].bus", "unknown bus 'B9'"),
        (_uvls("B1", "[]"), "protection.relays[0].stages", "at least 1"),
        (
            _uvls("B1", ONE.replace("0.2}", "1.5}")),
            "protection.relays[0].stages[0].fraction",
            "less than or equal to 1",
        ),
    ],
)
def test_bad_shedding_is_located(relay: str, where: str, says: str) -> None:
    with pytest.raises(InputError) as err:
        _scenario(f"protection.relays=[{relay}]")
    text = str(err.value)
    assert where in text and says in text, text


def test_two_shedding_relays_on_one_bus_are_refused() -> None:
    with pytest.raises(InputError) as err:
        _scenario(f"protection.relays=[{_uvls('all', ONE)}, {_uvls('B1', ONE)}]")
    assert "already has a under_voltage_load_shedding relay" in str(err.value)
