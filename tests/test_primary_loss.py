"""Packet loss on the primary consensus term (communication.loss, on_loss hold | drop).

The engine's inverter voltages are checked sample by sample against eqs (14)/(17) written
out per DG, with each neighbour's error as the receiver has it: the message of that sample
(``d`` samples old on a delayed link) when it arrives, else the last one used (hold) or no
term at all (drop). The lost messages are read from the schedule; the draws themselves are
checked against their documented stream and their loss rate.
"""

from __future__ import annotations

import numpy as np
import pytest
from support import (
    ANALYTIC,
    FBL,
    THREE_DG,
    addresses,
    clip_magnitude,
    fake_secondary,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    plant_rhs,
)

from mgsim.assembly import build_model
from mgsim.engine.run import simulate
from mgsim.physics.packet_loss import LossChains, delivered
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario
from mgsim.scenario.scenario import Scenario

DELAY = {(0, 1): 2}
"""DG1-DG2 delays its messages by 2 samples; the other links by none."""
IDS = ("DG1", "DG2", "DG3")


def _comm(loss: str, on_loss: str) -> str:
    return f"""
communication:
  seed: 9
  loss: {loss}
  on_loss: {on_loss}
  edges:
    - {{from: DG1, to: DG2, delay: 0.2 ms}}
    - {{from: DG2, to: DG3}}
    - {{from: DG3, to: DG1}}
"""


def _scenario(controller: str, loss: str, on_loss: str, horizon: float = 0.008) -> Scenario:
    text = THREE_DG.format(
        horizon=horizon, stride=1, controller=controller,
        events="[{kind: load_step, time: 3 ms, bus: B1, P: 0.61}]",
        m1="constant_impedance", m2="constant_impedance", m3="constant_impedance",
        q1=0.0, q3=0.0,
    )  # fmt: skip
    return load_scenario("loss.yaml", text + _comm(loss, on_loss))


def _errors(sc: Scenario, x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    at = addresses(sc)
    return np.stack([x[at["v_od"]] - ref[:3], x[at["v_oq"]] - ref[3:]], axis=-1)


def _reference_voltages(
    sc: Scenario,
    model: object,
    xs: np.ndarray,
    hold: bool,
    i_max: float = np.inf,
    v_max: float = np.inf,
) -> np.ndarray:
    """Eq (17) with backward-difference i* at every sample, per DG and direction; with
    limits [A, V], i* and v_a of each DG scaled down to them."""
    refs = model.references(np.arange(len(xs)))  # type: ignore[attr-defined]
    T_s = sc.simulation.T_s
    a0 = (np.ones((3, 3)) - np.eye(3)) * 0.7 * sc.controller.K_v  # type: ignore[union-attr]
    held = np.repeat(_errors(sc, xs[0], refs[0])[None], 3, axis=0)  # steady state before 0
    out, prev = [], None
    for k in range(len(xs) - 1):
        lost = model.schedule.network(k).lost  # type: ignore[attr-defined]
        a, got = a0.copy(), np.empty((3, 3, 2))
        for i in range(3):
            for j in range(3):
                old = max(k - DELAY.get((min(i, j), max(i, j)), 0), 0)
                message = _errors(sc, xs[old], refs[old])[j]
                if f"{IDS[i]}<{IDS[j]}" not in lost:
                    got[i, j] = message
                elif hold:
                    got[i, j] = held[i, j]
                else:
                    a[i, j], got[i, j] = 0.0, 0.0
        held = got.copy()
        p = np.array([0.61 if k >= 30 else 0.51, 0.51, 0.6])
        iL = load_current(sc, xs[k], p, np.zeros(3))
        now = fbl_reference_current(sc, xs[k], iL, refs[k], a, got)
        for i in range(3):
            now[i], now[3 + i] = clip_magnitude(np.array([now[i], now[3 + i]]), i_max)[0]
        rate = np.zeros(6) if prev is None else (now - prev) / T_s
        prev = now
        v = fbl_inverter_voltage(sc, xs[k], now, rate)
        for i in range(3):
            v[i], v[3 + i] = clip_magnitude(np.array([v[i], v[3 + i]]), v_max)[0]
        out.append(v)
    return np.array(out)


def _rates(sc: Scenario, f: object, x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """``(d v_od/dt, d v_oq/dt)`` of every DG along the model at ``x`` [V/s], shape (3, 2)."""
    at = addresses(sc)
    fx = f(x, np.zeros(6), load_current(sc, x, p, np.zeros(3)))  # type: ignore[operator]
    return np.stack([fx[at["v_od"]], fx[at["v_oq"]]], axis=-1)


def _analytic_hold_voltages(sc: Scenario, model: object, xs: np.ndarray) -> np.ndarray:
    """Eq (17) with the analytic d i*/dt and held messages: a message that arrives now on
    an undelayed link moves with the state (its rate is in the derivative along the model);
    an old or held one is a constant, and its rate, sent with it, is added."""
    refs = model.references(np.arange(len(xs)))  # type: ignore[attr-defined]
    f, h = plant_rhs(sc), 1e-6
    a = (np.ones((3, 3)) - np.eye(3)) * 0.7 * sc.controller.K_v  # type: ignore[union-attr]
    held_e = np.repeat(_errors(sc, xs[0], refs[0])[None], 3, axis=0)
    held_r = np.zeros((3, 3, 2))  # the steady state: every rate zero
    out = []
    for k in range(len(xs) - 1):
        lost = model.schedule.network(k).lost  # type: ignore[attr-defined]
        p = np.array([0.61 if k >= 30 else 0.51, 0.51, 0.6])
        moving = np.zeros((3, 3), dtype=bool)
        fixed_e, fixed_r = np.zeros((3, 3, 2)), np.zeros((3, 3, 2))
        for i in range(3):
            for j in range(3):
                d = DELAY.get((min(i, j), max(i, j)), 0)
                old = max(k - d, 0)
                if f"{IDS[i]}<{IDS[j]}" in lost:
                    fixed_e[i, j], fixed_r[i, j] = held_e[i, j], held_r[i, j]
                elif d == 0:
                    moving[i, j] = True
                else:
                    po = np.array([0.61 if old >= 30 else 0.51, 0.51, 0.6])
                    fixed_e[i, j] = _errors(sc, xs[old], refs[old])[j]
                    fixed_r[i, j] = _rates(sc, f, xs[old], po)[j]

        def i_star(
            y: np.ndarray,
            k: int = k,
            p: np.ndarray = p,
            moving: np.ndarray = moving,
            fixed_e: np.ndarray = fixed_e,
        ) -> np.ndarray:
            got = np.where(moving[..., None], _errors(sc, y, refs[k])[None], fixed_e)
            iL = load_current(sc, y, p, np.zeros(3))
            return fbl_reference_current(sc, y, iL, refs[k], a, got)

        x = xs[k]
        fx = f(x, np.zeros(6), load_current(sc, x, p, np.zeros(3)))
        rate = (i_star(x + h * fx) - i_star(x - h * fx)) / (2 * h)
        for i in range(3):
            C = sc.dgs[i].filter.C
            rate[i] += C * sum(a[i, j] * fixed_r[i, j, 0] for j in range(3) if not moving[i, j])
            rate[3 + i] += C * sum(a[i, j] * fixed_r[i, j, 1] for j in range(3) if not moving[i, j])
        now_e, now_r = _errors(sc, x, refs[k]), _rates(sc, f, x, p)
        held_e = np.where(moving[..., None], now_e[None], fixed_e)
        held_r = np.where(moving[..., None], now_r[None], fixed_r)
        out.append(fbl_inverter_voltage(sc, x, i_star(x), rate))
    return np.array(out)


def test_held_messages_and_rates_match_the_analytic_law() -> None:
    sc = _scenario(ANALYTIC, "{model: bernoulli, p: 0.3}", "hold")
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    ours = _analytic_hold_voltages(sc, model, res.x)
    err = np.max(np.abs(ours - res.u[: len(ours)])) / model.plant.pu.v_base
    assert err < 1e-10, err


@pytest.mark.parametrize("on_loss", ["hold", "drop"])
def test_lossy_consensus_law_matches_per_dg_equations(on_loss: str) -> None:
    sc = _scenario(FBL, "{model: bernoulli, p: 0.3}", on_loss)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    lost = [model.schedule.network(k).lost for k in range(model.n_samples)]
    assert sum(len(s) for s in lost) > 50  # losses happen, on many samples
    ours = _reference_voltages(sc, model, res.x, hold=on_loss == "hold")
    err = np.max(np.abs(ours - res.u[: len(ours)])) / model.plant.pu.v_base
    assert err < 1e-9, err
    plain = simulate(build_model(_scenario(FBL, "null", on_loss), secondary=fake_secondary()))
    assert np.max(np.abs(plain.u - res.u)) / model.plant.pu.v_base > 1e-7  # the loss is felt


def test_held_messages_are_states_owned_by_the_receiver() -> None:
    model = build_model(_scenario(FBL, "{model: bernoulli, p: 0.3}", "hold"))
    owners = model.layout.block("rx_e_d").owners
    assert "DG1<DG2@2" in owners and "DG1<DG2@held" in owners and "DG2<DG3@held" in owners
    drop = build_model(_scenario(FBL, "{model: bernoulli, p: 0.3}", "drop"))
    assert "DG2<DG3@held" not in drop.layout.block("rx_e_d").owners  # drop needs no state


@pytest.mark.parametrize("controller", [FBL, ANALYTIC], ids=["backward_difference", "analytic"])
def test_no_loss_and_total_loss_are_the_plain_cases(controller: str) -> None:
    def run(loss: str, on_loss: str, extra: str = "") -> np.ndarray:
        sc = _scenario(controller, loss, on_loss)
        if extra:
            sc = sc.model_copy(
                update={"controller": sc.controller.model_copy(update={"a_ij": 0.0})}
            )
        return simulate(build_model(sc, secondary=fake_secondary())).u

    plain = run("null", "hold")
    v_base = build_model(_scenario(controller, "null", "hold")).plant.pu.v_base
    # same loop, other state sizes: round-off of the non-normal FBL loop (~1e-10 pu)
    assert np.max(np.abs(run("{model: bernoulli, p: 0.0}", "hold") - plain)) < 1e-9 * v_base
    alone = run("null", "hold", extra="a_ij=0")
    every = run("{model: bernoulli, p: 1.0}", "drop")
    assert np.max(np.abs(every - alone)) < 1e-9 * v_base  # nothing arrives: no consensus
    assert np.max(np.abs(plain - alone)) > 1e-6 * v_base


def test_the_draws_follow_the_documented_stream() -> None:
    sc = _scenario(FBL, "{model: gilbert_elliott, p_gb: 0.1, p_bg: 0.4}", "hold", horizon=0.5)
    model = build_model(sc, secondary=fake_secondary())
    names = sorted(f"{a}<{b}" for a in IDS for b in IDS if a != b)
    chains = LossChains(*(np.full(6, v) for v in (0.1, 0.4, 0.0, 1.0)))
    rng = np.random.default_rng(np.random.SeedSequence(9, spawn_key=(0,)))
    arrives = delivered(chains, model.n_samples, rng)
    for k in range(model.n_samples):
        expected = {n for n, ok in zip(names, arrives[k], strict=True) if not ok}
        assert model.schedule.network(k).lost == expected, k
    bad = 0.1 / 0.5
    lam = 1 - 0.5
    sigma = np.sqrt(bad * (1 - bad) * (1 + lam) / (1 - lam) / arrives.size)
    assert abs((~arrives).mean() - bad) < 4.5 * sigma


def test_loss_with_continuous_control_is_refused() -> None:
    with pytest.raises(InputError) as err:
        load_scenario(
            "loss.yaml",
            THREE_DG.format(
                horizon=0.01, stride=1, controller=FBL, events="[]",
                m1="constant_impedance", m2="constant_impedance", m3="constant_impedance",
                q1=0.0, q3=0.0,
            ).replace("output_stride: 1}", "output_stride: 1, control: continuous}")
            + "communication: {loss: {model: bernoulli, p: 0.1}}\n",
        )  # fmt: skip
    assert "communication.loss" in str(err.value) and "continuous" in str(err.value)


@pytest.mark.parametrize("on_loss", ["hold", "drop"])
def test_limits_with_delays_and_loss_match_the_per_dg_equations(on_loss: str) -> None:
    sc = _scenario(FBL, "{model: bernoulli, p: 0.3}", on_loss)
    data = sc.model_dump(by_alias=True)
    for dg in data["dgs"]:
        dg["limits"] = {"current": 3.15, "voltage": 1.25}
    sc = Scenario.model_validate(data)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    pu = model.plant.pu
    ours = _reference_voltages(
        sc, model, res.x, on_loss == "hold", 3.15 * pu.i_base, 1.25 * pu.v_base
    )
    err = np.max(np.abs(ours - res.u[: len(ours)])) / pu.v_base
    assert err < 1e-9, err
    free = simulate(build_model(_scenario(FBL, "{model: bernoulli, p: 0.3}", on_loss),
                                secondary=fake_secondary()))  # fmt: skip
    assert np.max(np.abs(free.u - res.u)) / pu.v_base > 1e-3  # the limits act
