"""The secondary consensus explicit in time: iterations, delays and packet loss.

References written here: matrix powers of ``W`` (no delay, no loss), the Levin-May bound
``mu < 2 cos(d pi / (2d + 1))`` and the roots of ``z^(d+1) - z^d + mu`` (uniform delay), the
exact first and second moments of the Bernoulli-drop iteration (Monte Carlo inside their
confidence intervals), the stationary loss rate and burst length of the Gilbert-Elliott chain,
and a per-agent loop with hold-last.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

import h5py
import numpy as np
import pytest
from support import SCENARIOS
from typer.testing import CliRunner

from mgsim import api
from mgsim.cli import app
from mgsim.physics.packet_loss import LossChains, delivered
from mgsim.scenario.errors import InputError
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.scenario.scenario import Scenario
from mgsim.secondary import SecondaryController
from mgsim.secondary.consensus import consensus_weights
from mgsim.secondary.explicit import ExplicitConsensus
from mgsim.secondary.timed import (
    directed_links,
    disagreement_rate,
    iteration_matrix,
    timed_consensus,
)

RING4 = np.array([[0, 1, 0, 1], [1, 0, 1, 0], [0, 1, 0, 1], [1, 0, 1, 0]], dtype=float)
"""A ring of four agents: with Metropolis weights 1/3, I - W has eigenvalues 0, 2/3, 2/3, 4/3."""

X0 = np.array([0.3, -1.0, 0.8, 0.1])


def _scenario(block: str, horizon: str = "0.05 s") -> Scenario:
    text = (SCENARIOS / "three_dg.yaml").read_text(encoding="utf-8")
    text = text.replace("  horizon: 2.5 s", f"  horizon: {horizon}")
    text = text.replace("time: 0.5 s", "time: 0.02 s")
    old = "secondary:\n  update: {policy: on_events}\n  slack: auto\n"
    assert old in text
    return load_scenario("timed.yaml", text.replace(old, block))


TIMED = """secondary:
  update: {policy: on_events}
  delay: 10 ms
  consensus:
    iteration_period: 0.5 ms
    step: 0.5
    delay: 0.8 ms
    loss: {model: bernoulli, p: 0.3}
    on_loss: drop
communication: {seed: 4}
"""


def test_without_delay_or_loss_the_iterations_are_powers_of_w() -> None:
    w = consensus_weights(RING4, "metropolis")
    out = timed_consensus(X0, w, 12)
    for m in range(13):
        np.testing.assert_allclose(
            out.trajectory[m, :, 0], np.linalg.matrix_power(w, m) @ X0, rtol=0, atol=1e-14
        )


def test_symmetric_delays_keep_the_average_exactly() -> None:
    w = consensus_weights(RING4, "metropolis")
    delay = np.array([[0, 1, 0, 3], [1, 0, 2, 0], [0, 2, 0, 0], [3, 0, 0, 0]])
    out = timed_consensus(X0, 0.4 * w + 0.6 * np.eye(4), 400, delay)
    means = out.trajectory[:, :, 0].mean(axis=1)
    np.testing.assert_allclose(means, X0.mean(), rtol=0, atol=1e-15)
    np.testing.assert_allclose(out.estimates[:, 0], X0.mean(), rtol=0, atol=1e-9)


def _growth(d: int, mu: float) -> float:
    """Largest root modulus of y(m+1) = y(m) - mu y(m-d): z^(d+1) - z^d + mu = 0."""
    coefficients = np.zeros(d + 2)
    coefficients[0] = 1.0
    coefficients[1] -= 1.0
    coefficients[-1] += mu  # d = 0: z - 1 + mu
    return float(np.max(np.abs(np.roots(coefficients))))


def _mode(d: int, mu: float, y0: float, steps: int) -> np.ndarray:
    """y(m+1) = y(m) - mu y(m-d) from m = d on, y(0..d) = y0 (no message before m = d)."""
    y = [y0] * (d + 1)
    while len(y) < steps + 1:
        y.append(y[-1] - mu * y[-1 - d])
    return np.array(y[: steps + 1])


@pytest.mark.parametrize("d", [1, 2, 3, 4])
@pytest.mark.parametrize("side", [0.95, 1.05])
def test_a_uniform_delay_obeys_the_levin_may_bound(d: int, side: float) -> None:
    bound = 2 * np.cos(d * np.pi / (2 * d + 1))
    assert (_growth(d, side * bound) < 1) == (side < 1)  # the bound is where a root crosses
    step = side * bound / (4 / 3)  # the largest mode of I - step (I - W) sits at side * bound
    w = np.eye(4) - step * (np.eye(4) - consensus_weights(RING4, "metropolis"))
    steps = 1500
    out = timed_consensus(X0, w, steps, np.full((4, 4), d))
    spread = np.abs(out.trajectory[:, :, 0] - X0.mean()).max(axis=1)
    assert (spread[-1] < 1e-2 * spread[0]) == (side < 1), (d, side, spread[-1])
    alternating = np.array([1.0, -1.0, 1.0, -1.0]) / 2  # the eigenvector of mu = 4/3
    y = out.trajectory[:, :, 0] @ alternating
    expected = _mode(d, side * bound, float(X0 @ alternating), steps)
    np.testing.assert_allclose(y, expected, rtol=0, atol=1e-11 * np.abs(expected).max())


def _moments(w: np.ndarray, q: float, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Exact mean and covariance after ``steps`` iterations when each directed message
    arrives independently with probability ``q`` and a lost one drops its term."""
    n = len(w)
    terms = []
    for i in range(n):
        for j in range(n):
            if i != j and w[i, j] > 0:
                b = np.zeros((n, n))
                b[i, j], b[i, i] = w[i, j], -w[i, j]
                terms.append(b)
    mean_map = np.eye(n) + q * sum(terms)
    second = np.kron(mean_map, mean_map) + q * (1 - q) * sum(np.kron(b, b) for b in terms)
    x = X0.copy()
    xx = np.outer(X0, X0).ravel()
    for _ in range(steps):
        x, xx = mean_map @ x, second @ xx
    return x, xx.reshape(n, n) - np.outer(x, x)


def test_bernoulli_drop_monte_carlo_inside_the_exact_moments() -> None:
    w = consensus_weights(RING4, "metropolis")
    p, steps, runs = 0.3, 6, 4000
    rx, _ = directed_links(w)
    chains = LossChains.bernoulli(np.full(len(rx), p))
    finals = np.array(
        [
            timed_consensus(
                X0, w, steps, None, delivered(chains, steps, np.random.default_rng(s)), False
            ).estimates[:, 0]
            for s in range(runs)
        ]
    )
    mean, cov = _moments(w, 1 - p, steps)
    var = np.diag(cov)
    assert np.all(np.abs(finals.mean(axis=0) - mean) < 4.5 * np.sqrt(var / runs))
    dev = finals - finals.mean(axis=0)
    fourth = (dev**4).mean(axis=0)
    sample_var = finals.var(axis=0, ddof=1)
    assert np.all(np.abs(sample_var - var) < 4.5 * np.sqrt((fourth - var**2) / runs))
    assert np.all(var > 1e-4)  # the loss does spread the outcome


def test_gilbert_elliott_rate_and_bursts_match_the_chain() -> None:
    p_gb, p_bg, packets = 0.05, 0.25, 200_000
    chains = LossChains(np.array([p_gb]), np.array([p_bg]), np.array([0.0]), np.array([1.0]))
    lost = ~delivered(chains, packets, np.random.default_rng(11))[:, 0]
    bad = p_gb / (p_gb + p_bg)
    lam = 1 - p_gb - p_bg  # the chain's second eigenvalue: losses are correlated
    sigma = np.sqrt(bad * (1 - bad) * (1 + lam) / (1 - lam) / packets)
    assert abs(lost.mean() - bad) < 4.5 * sigma
    edges = np.diff(np.concatenate(([0], lost.astype(int), [0])))
    bursts = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert abs(bursts.mean() - 1 / p_bg) < 4.5 * np.sqrt((1 - p_bg) / p_bg**2 / len(bursts))


def _hold_reference(x0: np.ndarray, w: np.ndarray, d: int, arrive: np.ndarray) -> np.ndarray:
    """Per agent and neighbour: the newest message received, compared at its time stamp."""
    n, steps = len(x0), arrive.shape[0]
    hist = [x0.copy()]
    links = [(i, j) for i in range(n) for j in range(n) if i != j and w[i, j] > 0]
    stamp = dict.fromkeys(links, -1)
    for m in range(steps):
        new = hist[-1].copy()
        for e, (i, j) in enumerate(links):
            sent = m - d
            if sent >= 0 and arrive[sent, e]:
                stamp[(i, j)] = sent
            s = stamp[(i, j)]
            if s >= 0:
                new[i] += w[i, j] * (hist[s][j] - hist[s][i])
        hist.append(new)
    return np.array(hist)


def test_hold_last_matches_a_per_agent_loop() -> None:
    w = 0.5 * consensus_weights(RING4, "metropolis") + 0.5 * np.eye(4)
    rng = np.random.default_rng(5)
    arrive = rng.random((80, 8)) > 0.4
    out = timed_consensus(X0, w, 80, np.full((4, 4), 2), arrive, hold=True)
    np.testing.assert_allclose(
        out.trajectory[:, :, 0], _hold_reference(X0, w, 2, arrive), rtol=0, atol=1e-13
    )


def test_timed_and_instant_consensus_agree_once_converged() -> None:
    instant = SecondaryController(_scenario("secondary: {update: {policy: on_events}}\n"))
    block = "secondary:\n  delay: 40 ms\n  consensus: {iteration_period: 0.1 ms}\n"
    timed = SecondaryController(_scenario(block))
    loads = np.array([0.51, 0.51, 0.6])
    a, b = instant.update(0.0, loads), timed.update(0.0, loads)
    assert b.iterations == 400 and b.converged
    np.testing.assert_allclose(b.K_u, a.K_u, rtol=0, atol=1e-9)
    assert b.K_u_iterations is not None and b.K_u_iterations.shape == (401, 3)
    np.testing.assert_allclose(b.K_u_iterations[-1], b.K_u, rtol=0, atol=0)
    assert a.consensus_error < 1e-9 and b.consensus_error < 1e-9


def test_step_scales_the_weights() -> None:
    sc = _scenario("secondary: {consensus: {step: 0.25}}\n")
    w = consensus_weights(SecondaryController(sc).topology.comm_adjacency, "metropolis")
    expected = np.eye(3) - 0.25 * (np.eye(3) - w)
    np.testing.assert_allclose(SecondaryController(sc).weights, expected, rtol=0, atol=1e-15)


def test_the_draws_follow_the_seed_and_the_update_time() -> None:
    sc = _scenario(TIMED)
    ec = ExplicitConsensus.of(sc, SecondaryController(sc).topology)
    assert ec is not None and ec.iterations == 20 and int(ec.delay[0, 1]) == 1
    w = SecondaryController(sc).weights
    values = np.column_stack((X0[:3], [0.9, 0.8, 1.0]))
    once, again = ec.run(0.5, values, w), ec.run(0.5, values, w)
    np.testing.assert_array_equal(once.trajectory, again.trajectory)
    other_time = ec.run(0.6, values, w)
    other_seed = dataclasses.replace(ec, seed=5).run(0.5, values, w)
    assert not np.array_equal(once.trajectory, other_time.trajectory)
    assert not np.array_equal(once.trajectory, other_seed.trajectory)


def test_a_run_stores_the_seed_and_the_iterations(tmp_path: Path) -> None:
    sc = _scenario(TIMED)
    results = api.simulate(api.build_model(sc))
    path = api.write_results(
        results, api.results_metrics(results), tmp_path, api.Provenance("python")
    )
    with h5py.File(path, "r") as f:
        assert "seed: 4" in f["scenario_effective"][()].decode()
        k_u = f["secondary/K_u_iterations"][()]
        assert k_u.shape == (2, 21, 3)
        np.testing.assert_array_equal(k_u[:, -1], f["secondary/K_u"][()])
        times = f["secondary/iteration_time"][()]
        np.testing.assert_allclose(np.diff(times, axis=1), 0.5e-3, rtol=1e-12)
        assert np.all(f["secondary/consensus_error"][()] > 1e-6)


@pytest.mark.parametrize(
    ("block", "where", "says"),
    [
        (
            "secondary:\n  consensus: {delay: 1 ms}\n",
            "secondary.consensus.delay",
            "needs secondary.consensus.iteration_period",
        ),
        (
            "secondary:\n  consensus: {iteration_period: 1 ms}\n",
            "secondary.delay",
            "no time to iterate",
        ),
        (
            "secondary:\n  delay: 5 ms\n  consensus:\n    iteration_period: 1 ms\n"
            "    edges: [{from: DG1, to: DG4}]\n",
            "secondary.consensus.edges[0]",
            "not a communication link",
        ),
        (
            "secondary:\n  delay: 5 ms\n  consensus:\n    iteration_period: 1 ms\n"
            "    loss: {model: gilbert_elliott, p_gb: 0.1, p_bg: 0}\n",
            "secondary.consensus.loss",
            "greater than 0",
        ),
    ],
)
def test_bad_timing_is_refused_where_it_is(block: str, where: str, says: str) -> None:
    with pytest.raises(InputError) as err:
        _scenario(block)
    text = str(err.value)
    assert where in text and says in text, text


def test_a_seed_sweep_gives_the_distribution(tmp_path: Path) -> None:
    scenario = tmp_path / "timed.yaml"
    text = (SCENARIOS / "three_dg.yaml").read_text(encoding="utf-8")
    old = "secondary:\n  update: {policy: on_events}\n  slack: auto\n"
    scenario.write_text(text.replace(old, TIMED).replace("  horizon: 2.5 s", "  horizon: 0.6 s"))
    args = ["sweep", str(scenario), "--param", "communication.seed=1:12:1", "--param"]
    args += ["secondary.consensus.step=0.3,0.5", "-o", str(tmp_path / "out"), "--no-plots"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "distribution over the seeds (secondary.consensus.step=0.3; 12 finished" in res.output
    with (tmp_path / "out" / "distribution.csv").open(encoding="utf-8") as fh:
        rows = list(csv.DictReader(fh))
    with (tmp_path / "out" / "summary.csv").open(encoding="utf-8") as fh:
        points = list(csv.DictReader(fh))
    for step in (0.3, 0.5):
        (row,) = [
            r
            for r in rows
            if r["metric"] == "max_consensus_error" and float(r["secondary.consensus.step"]) == step
        ]
        mine = [p for p in points if float(p["secondary.consensus.step"]) == step]
        values = np.array([float(p["max_consensus_error"]) for p in mine])
        assert int(row["count"]) == 12 and np.ptp(values) > 0  # the seeds do change it
        assert float(row["mean"]) == pytest.approx(values.mean(), rel=1e-12)
        assert float(row["std"]) == pytest.approx(values.std(ddof=1), rel=1e-12)
        assert float(row["p50"]) == pytest.approx(np.median(values), rel=1e-12)
        assert float(row["min"]) <= float(row["p5"]) <= float(row["p95"]) <= float(row["max"])


def _metropolis(adjacency: np.ndarray) -> np.ndarray:
    """Metropolis-Hastings weights, written out: 1 / (1 + max(d_i, d_j)) on each link."""
    degree = adjacency.sum(axis=1)
    w = np.zeros_like(adjacency)
    for i, j in zip(*np.nonzero(adjacency), strict=True):
        w[i, j] = 1.0 / (1.0 + max(degree[i], degree[j]))
    out: np.ndarray = w + np.diag(1.0 - w.sum(axis=1))
    return out


def test_after_a_link_failure_the_consensus_converges_at_the_remaining_graphs_rate() -> None:
    sets = (
        "secondary.consensus.delay=0",
        "secondary.consensus.loss=null",
        "secondary.consensus.edges=[]",
        "secondary.delay=0.6",
        "secondary.consensus.step=1",
    )
    sc = load_scenario(
        SCENARIOS / "six_dg_comm.yaml", overrides=tuple(parse_override(s) for s in sets)
    )
    update = SecondaryController(sc).update(1.0, np.array([0.85, 0.52, 0.55, 0.4, 0.4, 0.15]))
    assert update.K_u_iterations is not None and update.iterations == 300
    links = [(0, 2), (0, 3), (1, 2), (1, 4), (2, 5)]  # six_dg_comm's graph without DG1-DG2
    adjacency = np.zeros((6, 6))
    for i, j in links:
        adjacency[i, j] = adjacency[j, i] = 1.0
    modulus = np.sort(np.abs(np.linalg.eigvalsh(_metropolis(adjacency))))
    rate = modulus[-2]  # the slowest mode: 1 - lambda_2 of I - W, or the most negative one
    error = np.abs(update.K_u_iterations - update.K_u_iterations[-1]).max(axis=1)
    measured = (error[150] / error[100]) ** (1 / 50)
    assert measured == pytest.approx(rate, abs=2e-3), (measured, rate)
    full = np.sort(np.abs(np.linalg.eigvalsh(_metropolis(adjacency + _one(0, 1)))))[-2]
    assert abs(full - rate) > 0.02  # the intact graph converges at a clearly other rate


def _one(i: int, j: int) -> np.ndarray:
    out = np.zeros((6, 6))
    out[i, j] = out[j, i] = 1.0
    return out


def test_a_sweep_over_seeds_alone_draws_histograms(tmp_path: Path) -> None:
    scenario = tmp_path / "timed.yaml"
    text = (SCENARIOS / "three_dg.yaml").read_text(encoding="utf-8")
    old = "secondary:\n  update: {policy: on_events}\n  slack: auto\n"
    scenario.write_text(text.replace(old, TIMED).replace("  horizon: 2.5 s", "  horizon: 0.6 s"))
    out = tmp_path / "out"
    args = ["sweep", str(scenario), "--param", "communication.seed=1:8:1", "-o", str(out)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    assert "distribution over the seeds (all points; 8 finished points)" in res.output
    figure = out / "max_consensus_error.png"
    assert figure.stat().st_size > 10_000
    assert (out / "distribution.csv").exists()


@pytest.mark.parametrize("d", [0, 1, 2, 3])
def test_the_disagreement_rate_is_the_largest_root_of_the_delayed_modes(d: int) -> None:
    step = 0.4
    w = np.eye(4) - step * (np.eye(4) - consensus_weights(RING4, "metropolis"))
    expected = max(_growth(d, mu) for mu in step * np.array([2 / 3, 4 / 3]))
    assert disagreement_rate(w, np.full((4, 4), d)) == pytest.approx(expected, abs=1e-10)


def test_the_history_map_is_the_iteration_with_mixed_delays() -> None:
    w = 0.5 * consensus_weights(RING4, "metropolis") + 0.5 * np.eye(4)
    delay = np.array([[0, 1, 0, 3], [1, 0, 2, 0], [0, 2, 0, 0], [3, 0, 0, 0]])
    out = timed_consensus(X0, w, 60, delay).trajectory[:, :, 0]
    M = iteration_matrix(w, delay)
    for m in range(3, 59):  # every message has arrived: the iteration is the map
        history = np.concatenate([out[m - age] for age in range(4)])
        np.testing.assert_allclose((M @ history)[:4], out[m + 1], rtol=0, atol=1e-15)
    z = np.abs(np.linalg.eigvals(M))
    assert disagreement_rate(w, delay) == pytest.approx(np.sort(z)[-2], abs=1e-12)


def test_a_run_warns_when_the_delayed_consensus_cannot_converge(tmp_path: Path) -> None:
    text = (SCENARIOS / "three_dg.yaml").read_text(encoding="utf-8")
    old = "secondary:\n  update: {policy: on_events}\n  slack: auto\n"
    block = TIMED.replace("step: 0.5", "step: 1.0").replace("delay: 0.8 ms", "delay: 1.2 ms")
    scenario = tmp_path / "diverging.yaml"
    scenario.write_text(text.replace(old, block).replace("  horizon: 2.5 s", "  horizon: 0.6 s"))
    res = CliRunner().invoke(app, ["run", str(scenario), "-o", str(tmp_path / "out")])
    assert res.exit_code == 0, res.output
    assert "the delayed secondary consensus does not converge" in res.output


def test_the_rate_of_a_split_graph_is_its_slowest_part() -> None:
    """One consensus mode per part is left out: two rings apart converge at the slower
    ring's rate (each part's rate from the same closed form on its own)."""
    a = np.eye(4) - 0.3 * (np.eye(4) - consensus_weights(RING4, "metropolis"))
    b = np.eye(4) - 0.6 * (np.eye(4) - consensus_weights(RING4, "metropolis"))
    w = np.block([[a, np.zeros((4, 4))], [np.zeros((4, 4)), b]])
    d = 1
    mus = [step * m for step in (0.3, 0.6) for m in (2 / 3, 4 / 3)]
    expected = max(_growth(d, mu) for mu in mus)
    assert disagreement_rate(w, np.full((8, 8), d)) == pytest.approx(expected, abs=1e-10)
