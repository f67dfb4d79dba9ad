"""Resources estimated before allocating (issue 14, item 5): the estimator against measured
runs, and ``mgsim run`` / ``mgsim sweep`` refusing what the machine cannot hold (exit 2, with
the numbers) quickly, unless ``--force``."""

from __future__ import annotations

import time
import tracemalloc
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from mgsim import resources
from mgsim.assembly import build_model
from mgsim.cli import app
from mgsim.engine.run import simulate
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.scenario.scenario import Scenario

runner = CliRunner()


def ring_scenario(n: int) -> str:
    """A ring of ``n`` DGs (one per bus), written as compactly as the format allows."""
    dgs = ["- {id: G0, bus: B0, P_max: 1, filter: &f {r: 0.5 ohm, L: 4.2 mH, C: 20 uF}}"]
    dgs += [f"- {{id: G{k}, bus: B{k}, P_max: 1, filter: *f}}" for k in range(1, n)]
    buses = [f"- {{id: B{k}}}" for k in range(n)]
    lines = [
        f"- {{id: L{k}, from: B{k}, to: B{(k + 1) % n}, r: 0.15 ohm, L: 0.4 mH}}" for k in range(n)
    ]
    return "\n".join(
        [
            "schema_version: 1",
            f"name: ring{n}",
            "base: {s_base: 10 kVA, v_ll_rms: 380 V}",
            "simulation: {horizon: 2.5 s, T_s: 100 us, output_stride: 10}",
            "dgs:",
            *dgs,
            "buses:",
            *buses,
            "lines:",
            *lines,
            "controller: {kind: consensus_fbl}",
        ]
    )


def _scenario(root: Path, name: str, *sets: str) -> Scenario:
    return load_scenario(
        root / "scenarios" / name, overrides=tuple(parse_override(s) for s in sets)
    )


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("three_dg.yaml", ()),
        ("three_dg_pi.yaml", ()),
        ("six_dg_inverter.yaml", ()),
        ("three_dg_mixed.yaml", ()),
        ("three_dg.yaml", ("controller.di_ref_dt=backward_difference",)),
        ("three_dg.yaml", ("controller.di_ref_dt=two_sample_difference",)),
    ],
)
def test_sizes_match_the_built_model(root: Path, name: str, sets: tuple[str, ...]) -> None:
    sc = _scenario(root, name, *sets)
    model = build_model(sc)
    z = resources.sizes(sc)
    assert z.states == model.size
    assert z.samples == model.n_samples + 1
    assert z.between_samples == model.between_samples
    assert z.per_sample == model.loads.nonlinear


@pytest.mark.parametrize("horizon", [2.5, 10.0])
def test_memory_estimate_bounds_the_measured_peak(root: Path, horizon: float) -> None:
    """The estimate is conservative, and within 3x of the traced peak of a real run."""
    sc = _scenario(root, "three_dg.yaml", f"simulation.horizon={horizon} s")
    est = resources.estimate_run(sc)
    tracemalloc.start()
    try:
        t0 = time.perf_counter()
        simulate(build_model(sc))
        seconds = time.perf_counter() - t0
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak <= est.memory <= 3.0 * peak, (peak, est.memory)
    assert est.seconds > 0.1 * seconds  # same order (the machine is shared: loose)


@pytest.mark.slow
def test_memory_grows_with_samples_and_squared_states(root: Path) -> None:
    short = resources.estimate_run(_scenario(root, "three_dg.yaml"))
    long = resources.estimate_run(_scenario(root, "three_dg.yaml", "simulation.horizon=25 s"))
    assert long.memory > 6 * short.memory and long.dominant == "samples"
    text = ring_scenario(1500)
    dense = (parse_override("simulation.engine=dense"),)
    big = resources.estimate_run(load_scenario("ring.yaml", text, overrides=dense))
    assert big.dominant == "dense" and big.memory > 16 * 2**30  # 9,000 states
    assert big.sizes.states == 9000
    # the same network on the sparse engine (auto from 2,000 plant states): linear in size
    thin = resources.estimate_run(load_scenario("ring.yaml", text))
    assert thin.sizes.sparse and thin.dominant == "samples" and thin.memory < big.memory / 2


def test_constant_power_loads_cost_microseconds_per_sample(root: Path) -> None:
    """The per-sample path runs compiled (mgsim/engine/cpl_kernel.py; measured 0.14 s for
    three_dg with two constant-power loads over its 2.5 s with the model build, 5.6 us per
    sample, against 0.02 s on the linear path): its estimate is within a factor of two of that
    and above the linear path's (an estimate 7 times the measured run)."""
    sets = ("buses[0].load.model=constant_power", "buses[1].load.model=constant_power")
    slow = resources.estimate_run(_scenario(root, "three_dg.yaml", *sets))
    fast = resources.estimate_run(_scenario(root, "three_dg.yaml"))
    assert slow.sizes.per_sample and not fast.sizes.per_sample
    assert 0.07 < slow.seconds < 0.28 and fast.seconds < 1.0
    assert slow.seconds > 1.2 * fast.seconds


def test_constant_power_estimate_without_numba(root: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """With the numpy version (MGSIM_NO_NUMBA) the estimate is the Python loop's: three_dg
    with two constant-power loads measured 6.4 s over its 2.5 s (0.26 ms per sample)."""
    monkeypatch.setenv("MGSIM_NO_NUMBA", "1")
    sets = ("buses[0].load.model=constant_power", "buses[1].load.model=constant_power")
    est = resources.estimate_run(_scenario(root, "three_dg.yaml", *sets))
    assert not resources.compiled_constant_power()
    assert 3.2 < est.seconds < 12.8


def test_available_memory_is_read() -> None:
    avail = resources.available_memory()
    assert avail is not None and 2**20 < avail < 2**50


def _run(args: list[str]) -> tuple[int, str, float]:
    t0 = time.perf_counter()
    out = runner.invoke(app, args)
    assert out.exception is None or isinstance(out.exception, SystemExit), out.exception
    return out.exit_code, out.stderr, time.perf_counter() - t0


def test_tiny_sample_time_is_refused(root: Path, tmp_path: Path) -> None:
    s = str(root / "scenarios" / "three_dg.yaml")
    code, err, _ = _run(["run", s, "--set", "simulation.T_s=1e-12", "-o", str(tmp_path)])
    assert code == 2 and "simulation.T_s" in err and "Traceback" not in err


def test_hour_horizon_is_refused_before_running(root: Path, tmp_path: Path) -> None:
    s = str(root / "scenarios" / "three_dg.yaml")
    hour = ["run", s, "--set", "simulation.horizon=3600 s", "-o", str(tmp_path), "--no-plots"]
    code, err, _ = _run([*hour, "--set", "simulation.output_stride=1"])
    assert code == 2 and "output_stride >= 18" in err
    code, err, seconds = _run([*hour, "--set", "simulation.output_stride=20"])
    assert code == 2, err
    assert "needs an estimated" in err and "available" in err and "36000001 control" in err
    assert "shorten simulation.horizon" in err and "--force" in err
    assert seconds < 2.0 and not list(tmp_path.iterdir())


def test_billion_point_sweep_is_refused_at_once(root: Path, tmp_path: Path) -> None:
    s = str(root / "scenarios" / "three_dg.yaml")
    axes = ["controller.K_v=1:1000:1", "controller.K_i=1:1000:1", "controller.a_ij=0.001:1:0.001"]
    args = ["sweep", s, *(a for x in axes for a in ("--param", x)), "-o", str(tmp_path / "s")]
    tracemalloc.start()
    try:
        code, err, seconds = _run(args)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert code == 2, err
    assert "1,000,000,000 points" in err and "limit of 1,000,000" in err
    assert seconds < 1.0 and peak < 50 * 2**20
    assert not (tmp_path / "s").exists()


@pytest.mark.slow
def test_two_thousand_dg_network_is_refused_quickly(tmp_path: Path) -> None:
    """2,000 DGs are more values than a scenario may hold; 1,500 load, and their dense maps
    (9,000 states, forced with engine: dense; auto takes the sparse engine, which runs them in
    under a minute) exceed this machine: both exit 2 with one message, no traceback."""
    for n, expect in ((2000, "values"), (1500, "needs an estimated")):
        path = tmp_path / f"ring{n}.yaml"
        path.write_text(ring_scenario(n))
        args = ["run", str(path), "-o", str(tmp_path / "o"), "--no-plots"]
        code, err, seconds = _run([*args, "--set", "simulation.engine=dense"])
        assert code == 2, err
        assert expect in err and "Traceback" not in err and len(err.splitlines()) == 1
        assert seconds < 5.0
    assert "dense closed-loop maps" in err and "9000 states" in err


def test_force_runs_past_the_memory_refusal(
    root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(resources, "available_memory", lambda: 2**20)
    s = str(root / "scenarios" / "three_dg.yaml")
    args = ["run", s, "--t-end", "0.6", "-o", str(tmp_path), "--no-plots", "-q"]
    code, err, _ = _run(args)
    assert code == 2 and "more than 80% of the 1 MiB available" in err
    assert not (tmp_path / "three_dg.h5").exists()
    code, err, _ = _run([*args, "--force"])
    assert code == 0, err
    assert "going on (--force)" in err and (tmp_path / "three_dg.h5").exists()


def test_sweep_refuses_and_forces_on_memory(
    root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(resources, "available_memory", lambda: 2**20)
    s = str(root / "scenarios" / "three_dg.yaml")
    args = ["sweep", s, "--aij", "0.5,0.7", "-o", str(tmp_path / "s"), "--no-plots", "-q"]
    args += ["--executor", "serial", "--set", "simulation.horizon=0.6 s"]
    code, err, _ = _run(args)
    assert code == 2 and "needs an estimated" in err and not (tmp_path / "s").exists()
    code, err, _ = _run([*args, "--force"])
    assert code == 0, err
    assert "going on (--force)" in err and (tmp_path / "s" / "sweep.h5").exists()


def test_long_run_prints_its_estimate(
    root: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    s = str(root / "scenarios" / "three_dg.yaml")
    args = ["run", s, "--t-end", "0.6", "-o", str(tmp_path), "--no-plots"]
    code, err, _ = _run(args)
    assert code == 0 and "expect about" not in err
    monkeypatch.setattr(resources, "REPORT_SECONDS", 0.0)
    code, err, _ = _run([*args, "--force"])
    assert code == 0 and "expect about" in err and "18 states" in err


def test_ring_yaml_is_valid() -> None:
    data = yaml.safe_load(ring_scenario(4))
    assert len(data["dgs"]) == 4 and data["dgs"][3]["filter"]["C"] == "20 uF"


def test_a_sweep_point_costs_what_its_samples_and_ramps_cost(root: Path) -> None:
    from mgsim.resources import T_SWEEP_RAMP_SAMPLE, sweep_point_seconds
    from mgsim.scenario.loader import load_scenario, parse_override

    path = root / "scenarios" / "six_dg_inverter.yaml"
    base = load_scenario(path)
    no_ramp = load_scenario(path, overrides=(parse_override("events=[]"),))
    # the 1 s ramp at T_s = 100 us: 10,000 samples on the per-sample path, on top of the rest
    extra = sweep_point_seconds(base) - sweep_point_seconds(no_ramp)
    assert extra >= 10_000 * T_SWEEP_RAMP_SAMPLE
    longer = load_scenario(path, overrides=(parse_override("simulation.horizon=6"),))
    assert sweep_point_seconds(longer) > sweep_point_seconds(base)


def test_a_run_needing_most_of_the_memory_is_refused_with_headroom(root: Path) -> None:
    """The estimate can be low for huge networks: what needs more than 80 % is refused."""
    from mgsim.scenario.loader import load_scenario

    est = resources.estimate_run(load_scenario(root / "scenarios" / "three_dg.yaml"))
    fits = int(est.memory / resources.MEMORY_HEADROOM) + 1
    assert resources.refusal(est, fits) is None
    assert resources.refusal(est, int(est.memory / 0.9)) is not None  # fits, but no headroom
    assert resources.refusal(est, None) is None  # unknown: not refused
