"""Link delays on the primary consensus term (communication.delay, edges[].delay).

The engine's inverter voltages are checked sample by sample against eqs (14)/(17) written
out per DG (support.fbl_reference_current) with every delayed neighbour's error taken from
the run's own states ``d`` samples back: independent of the shift registers that carry the
delay in the model. A link failure on a delayed link drops its term from the failure on.
"""

from __future__ import annotations

import numpy as np
import pytest
from support import (
    ANALYTIC,
    FBL,
    THREE_DG,
    addresses,
    bundled,
    fake_secondary,
    fbl_inverter_voltage,
    fbl_reference_current,
    load_current,
    plant_rhs,
)

from mgsim.analysis import delay_margin
from mgsim.analysis import experiments as ex
from mgsim.analysis.eigen import closed_loop_matrix
from mgsim.assembly import build_model
from mgsim.engine.closed_loop import measure
from mgsim.engine.run import simulate
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario
from mgsim.scenario.scenario import Scenario

DELAYS = {(0, 1): 1, (1, 2): 3}
"""Delays [samples] of DG1-DG2 and DG2-DG3; DG3-DG1 has none."""
COMM = """
communication:
  edges:
    - {from: DG1, to: DG2, delay: 0.1 ms}
    - {from: DG2, to: DG3, delay: 0.3 ms}
    - {from: DG3, to: DG1}
"""
EVENTS = "[{kind: load_step, time: 3 ms, bus: B1, P: 0.61}, " \
    "{kind: link_fail, from: DG2, to: DG3, time: 6 ms}]"  # fmt: skip
FAIL_AT = 60


def _scenario(controller: str, comm: str = COMM, events: str = EVENTS) -> Scenario:
    text = THREE_DG.format(
        horizon=0.009, stride=1, controller=controller, events=events,
        m1="constant_impedance", m2="constant_impedance", m3="constant_impedance",
        q1=0.0, q3=0.0,
    )  # fmt: skip
    return load_scenario("delays.yaml", text + comm)


def _loads(k: int) -> np.ndarray:
    return np.array([0.61 if k >= 30 else 0.51, 0.51, 0.6])


def _delay(i: int, j: int) -> int:
    return DELAYS.get((min(i, j), max(i, j)), 0)


def _weights(sc: Scenario, k: int) -> np.ndarray:
    a = np.ones((3, 3)) - np.eye(3)
    if k >= FAIL_AT:
        a[1, 2] = a[2, 1] = 0.0
    return a * 0.7 * sc.controller.K_v  # type: ignore[union-attr]


def _errors(sc: Scenario, x: np.ndarray, ref: np.ndarray) -> np.ndarray:
    at = addresses(sc)
    return np.stack([x[at["v_od"]] - ref[:3], x[at["v_oq"]] - ref[3:]], axis=-1)


def _received(sc: Scenario, xs: np.ndarray, refs: np.ndarray, k: int, x: np.ndarray) -> np.ndarray:
    """``received[i, j]``: DG j's error as DG i has it at sample k, the current one taken
    from ``x`` (so a central difference moves it), delayed ones from the run's history
    (the steady state before sample 0)."""
    now = _errors(sc, x, refs[k])
    out = np.empty((3, 3, 2))
    for i in range(3):
        for j in range(3):
            d = _delay(i, j)
            out[i, j] = now[j] if d == 0 else _errors(sc, xs[max(k - d, 0)], refs[max(k - d, 0)])[j]
    return out


def _reference_voltages(
    sc: Scenario, xs: np.ndarray, refs: np.ndarray, analytic: bool
) -> np.ndarray:
    """Eq (17) at every sample from the run's states, per DG and link."""
    f, at, T_s = plant_rhs(sc), addresses(sc), sc.simulation.T_s
    out, prev = [], None
    for k in range(len(xs) - 1):
        x, a = xs[k], _weights(sc, k)
        p = _loads(k)

        def i_star(y: np.ndarray, k: int = k, a: np.ndarray = a, p: np.ndarray = p) -> np.ndarray:
            iL = load_current(sc, y, p, np.zeros(3))
            return fbl_reference_current(sc, y, iL, refs[k], a, _received(sc, xs, refs, k, y))

        now = i_star(x)
        if analytic:
            h = 1e-6
            fx = f(x, np.zeros(6), load_current(sc, x, p, np.zeros(3)))
            rate = (i_star(x + h * fx) - i_star(x - h * fx)) / (2 * h)
            for i in range(3):  # the delayed neighbours' rates, sent with their errors
                for j in range(3):
                    d = _delay(i, j)
                    if d and a[i, j]:
                        old = max(k - d, 0)
                        iL = load_current(sc, xs[old], _loads(old), np.zeros(3))
                        fo = f(xs[old], np.zeros(6), iL)
                        C = sc.dgs[i].filter.C
                        rate[i] += C * a[i, j] * fo[at["v_od"][j]]
                        rate[3 + i] += C * a[i, j] * fo[at["v_oq"][j]]
        else:
            # steady state before sample 0: i*_{-1} = i*_0 of the steady loop
            rate = np.zeros(6) if prev is None else (now - prev) / T_s
        prev = now
        out.append(fbl_inverter_voltage(sc, x, now, rate))
    return np.array(out)


@pytest.mark.parametrize("controller", [FBL, ANALYTIC], ids=["backward_difference", "analytic"])
def test_delayed_consensus_law_matches_per_dg_equations(controller: str) -> None:
    sc = _scenario(controller)
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    refs = model.references(np.arange(model.n_samples + 1))
    ours = _reference_voltages(sc, res.x, refs, analytic="analytic" in controller)
    v_base = model.plant.pu.v_base
    err = np.max(np.abs(ours - res.u[: len(ours)])) / v_base
    assert err < 1e-9, err
    # and the delay is felt: the same run without delays differs
    plain = simulate(build_model(_scenario(controller, comm=""), secondary=fake_secondary()))
    assert np.max(np.abs(plain.u - res.u)) / v_base > 1e-7


def test_register_states_are_owned_per_link_and_age() -> None:
    model = build_model(_scenario(FBL), secondary=fake_secondary())
    block = model.layout.block("rx_e_d")
    assert block.owners == ("DG1<DG2@1", "DG2<DG1@1", "DG2<DG3@1", "DG2<DG3@2", "DG2<DG3@3",
                            "DG3<DG2@1", "DG3<DG2@2", "DG3<DG2@3")  # fmt: skip
    assert "rx_de_d" not in model.layout  # rates are sent only for the analytic d i*/dt


def test_a_delay_that_is_not_whole_samples_is_refused() -> None:
    with pytest.raises(InputError) as err:
        _scenario(FBL, comm=COMM.replace("0.3 ms", "0.25 ms"))
    text = str(err.value)
    assert "communication.edges[1].delay" in text, text
    assert "not a whole number of control samples" in text and "0.0002 s or 0.0003 s" in text


def _map(controller: str, samples: int) -> tuple[np.ndarray, object]:
    comm = f"\ncommunication: {{delay: {samples * 1e-4!r}}}\n"
    model = build_model(_scenario(controller, comm=comm, events="[]"), secondary=fake_secondary())
    return closed_loop_matrix(model), model


@pytest.mark.parametrize("controller", [FBL, ANALYTIC], ids=["backward_difference", "analytic"])
def test_delayed_eigenvalues_solve_the_characteristic_equation(controller: str) -> None:
    """Eigenvalues with d = 4 samples against det(I - z^-d T(z)) = 0, T(z) read off the map
    with one sample of delay (docs/communication.md): the registers are the delay."""
    phi1, m1 = _map(controller, 1)
    rx = np.concatenate([np.arange(b.start, b.stop) for b in m1.layout.blocks  # type: ignore[attr-defined]
                         if b.name.startswith("rx_")])  # fmt: skip
    core = np.setdiff1d(np.arange(phi1.shape[0]), rx)
    cc, cr, rc = phi1[np.ix_(core, core)], phi1[np.ix_(core, rx)], phi1[np.ix_(rx, core)]
    phi4, _ = _map(controller, 4)
    vals = np.linalg.eigvals(phi4)
    far = vals[np.min(np.abs(vals[:, None] - np.linalg.eigvals(cc)[None, :]), axis=1) > 1e-3]
    far = far[np.abs(far) > 0.2][:20]
    assert far.size >= 5
    for z in far:
        T = rc @ np.linalg.solve(z * np.eye(len(core)) - cc, cr)
        smallest = np.linalg.svd(np.eye(len(rx)) - T / z**4, compute_uv=False)[-1]
        assert smallest < 1e-8, (z, smallest)
    # and a point that is not an eigenvalue is not a zero
    T = rc @ np.linalg.solve(0.5 * np.eye(len(core)) - cc, cr)
    assert np.linalg.svd(np.eye(len(rx)) - T / 0.5**4, compute_uv=False)[-1] > 1e-3


def test_delay_free_gain_certifies_what_the_scan_finds() -> None:
    """The paper's weight: the gain is below 1 and no scanned delay is unstable; a weight
    with a finite margin has a gain above 1 (a sufficient condition cannot hold there)."""
    scan = delay_margin.scan(ex.VARIANT, delays=(0, 1, 3, 10))
    assert scan.gain < 1.0 and scan.first_unstable is None
    strong = ex.PROPOSED.with_overrides(
        "controller.a_ij=20", "controller.di_ref_dt=backward_difference"
    )
    big = delay_margin.scan(strong, delays=(0, 1, 2, 3))
    assert big.gain > 1.0
    assert big.radius[0] < 1.0 and max(big.radius) > 1.0  # delay destabilizes it


def test_stored_inverter_voltages_follow_the_law_after_a_link_failure() -> None:
    """Outputs are computed with each sample's own network (a failed link's law): a
    regression test, they used the law of the start."""
    sc = _scenario(FBL, comm="")
    model = build_model(sc, secondary=fake_secondary())
    res = simulate(model)
    after = model.at(FAIL_AT + 5)
    k = FAIL_AT + 5
    p = _loads(k)
    iL = load_current(sc, res.x[k], p, np.zeros(3))
    assert not np.allclose(after.law.D, model.law.D)
    assert np.allclose(res.i_load[k], iL)
    mi_ref = model.references(np.array([k]))[0]
    y = measure(after, res.x[k : k + 1], p[None], np.zeros((1, 3)), mi_ref[None])[0]
    u = after.law.D @ y + after.law.D_z @ res.z[k]
    assert np.max(np.abs(u - res.u[k])) / model.plant.pu.v_base < 1e-12


def test_mixed_controllers_delay_only_the_consensus_links() -> None:
    """A DG group on the PI keeps no registers: only links between two consensus_fbl DGs
    carry a consensus term to delay; the combined law still runs."""
    sc = bundled("three_dg_mixed.yaml", "communication.delay=0.0002")
    fbl = {
        d for _, spec, dgs in sc.controller_groups() if spec.kind == "consensus_fbl" for d in dgs
    }
    model = build_model(sc, secondary=fake_secondary())
    owners = [o for b in model.layout.blocks if b.name.startswith("rx_") for o in b.owners]
    assert owners, "no registers"
    for o in owners:
        receiver, rest = o.split("<")
        assert receiver in fbl and rest.split("@")[0] in fbl, o
    assert 0 < len(fbl) < len(sc.dgs)
    res = simulate(model)
    assert np.all(np.isfinite(res.x))


def test_sparse_registers_match_dense() -> None:
    """The sparse assembly of the registers is the dense one."""
    sc = _scenario(ANALYTIC)
    dense = build_model(sc, secondary=fake_secondary())
    from mgsim.control.assembly import build_primary_law
    from mgsim.model.plant import build_plant

    plant = build_plant(sc, sparse=True)
    law = build_primary_law(plant, sc.controller_groups(), sc.simulation.T_s)
    for name in ("D", "D_z", "F", "F_z"):
        assert np.array_equal(getattr(law, name).toarray(), getattr(dense.law, name)), name
