"""The sweep's engine and reduction against the single-point engine and the full metrics.

References: repeated one-sample products (for the projected propagation), the per-sample
engine :func:`mgsim.engine.run.propagate_states` (for the kept states), and
:func:`mgsim.results.results_metrics` of :func:`mgsim.engine.run.simulate` (for the
headline metrics, as ``mgsim run`` reports them).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from mgsim.assembly import Model, build_model
from mgsim.engine.projected import Projection, advance_projected
from mgsim.engine.run import SimulationError, propagate_states, simulate
from mgsim.results import results_metrics
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.sweep.engine import SweepRun, projection, run_points
from mgsim.sweep.records import METRICS
from mgsim.sweep.reduce import HeadlineSink, point_result, sharing_error


def _models(root: Path, name: str, sets: list[str], horizon: float = 0.6) -> list[Model]:
    path = root / "scenarios" / f"{name}.yaml"
    short = parse_override(f"simulation.horizon={horizon}")
    return [build_model(load_scenario(path, overrides=(short, parse_override(s)))) for s in sets]


@pytest.mark.parametrize(
    ("n", "block", "chunk"), [(200, 64, 32), (64, 64, 32), (7, 64, 32), (130, 8, 3), (97, 4, 5)]
)
def test_projected_advance_equals_repeated_products(
    n: int, block: int, chunk: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    import mgsim.engine.projected as projected

    monkeypatch.setattr(projected, "BLOCK", block)
    monkeypatch.setattr(projected, "CHUNK_BLOCKS", chunk)
    rng = np.random.default_rng(3)
    M, B, k0 = 6, 3, 11
    phi = rng.normal(size=(B, M, M)) * 0.35
    e0 = rng.normal(size=(B, M))
    cols = np.array([4, 0, 2], dtype=np.intp)
    rows = np.unique(np.array([0, 5, 11, 12, 40, 75, k0 + n, k0 + n + 3], dtype=np.int64))
    proj = Projection(cols, rows)
    offset = rng.normal(size=(B, len(cols)))
    chunks: list[tuple[int, np.ndarray]] = []
    got_rows, e1, finite = advance_projected(
        phi, e0, k0, k0 + n, proj, offset, lambda k, y: chunks.append((k, y.copy()))
    )
    assert [k for k, _ in chunks] == sorted(k for k, _ in chunks) and chunks[0][0] == k0 + 1
    y = np.concatenate([c for _, c in chunks], axis=2) - offset[:, :, None]
    x, want_y, want_rows = e0.copy(), [], []
    for k in range(k0 + 1, k0 + n + 1):
        x = np.einsum("bij,bj->bi", phi, x)
        want_y.append(x[:, cols])
        if k in rows:
            want_rows.append(x.copy())
    np.testing.assert_allclose(y, np.stack(want_y, axis=2), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(got_rows, np.stack(want_rows, axis=1), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(e1, x, rtol=1e-10, atol=1e-12)
    assert finite.all()


class Collect:
    """A sink that keeps every streamed sample (the reference to compare with)."""

    def __init__(self, models: Sequence[Model]) -> None:
        m0 = models[0]
        self.y = np.full((len(models), m0.plant.nx, m0.n_samples + 1), np.nan)
        self.seen = np.zeros((len(models), m0.n_samples + 1), dtype=int)

    def consume(self, points: NDArray[np.intp], k: int, y: NDArray[np.float64]) -> None:
        self.y[points, :, k : k + y.shape[2]] = y
        self.seen[points, k : k + y.shape[2]] += 1

    def results(self) -> list[object]:
        assert (self.seen == 1).all()  # every sample streamed once, none twice
        return list(self.y)


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("three_dg", [f"controller.a_ij={a}" for a in (0.0, 0.35, 1.0)]),
        ("three_dg_pi", ["controller.feedforward=0.9", "controller.feedforward=0.95"]),
        (
            "six_dg_inverter",
            ["controller.a_ij=0.4", "controller.a_ij=0.8"],
        ),  # ramp, periodic updates
    ],
)
def test_streamed_states_match_the_per_sample_engine(
    root: Path, name: str, sets: list[str]
) -> None:
    horizon = 2.6 if name == "six_dg_inverter" else 0.6  # six_dg: its ramp runs 1.5-2.5 s
    models = _models(root, name, sets, horizon)
    runs = run_points(models, 40, Collect)
    for model, run in zip(models, runs, strict=True):
        assert isinstance(run, SweepRun)
        X, _ = propagate_states(model)
        Xs = X / model.scale
        # blocked products round differently; the FBL loop is strongly non-normal, so
        # round-off reaches ~1e-9 pu (as for the batched engine, tests/test_sweep_engine.py)
        np.testing.assert_allclose(run.reduced, Xs[:, : model.plant.nx].T, rtol=0, atol=1e-8)
        np.testing.assert_allclose(run.rows, Xs[::40], rtol=0, atol=1e-8)
        np.testing.assert_allclose(run.final, Xs[-1], rtol=0, atol=1e-8)


def _headline_of_run(model: Model) -> dict[str, float]:
    errors = [u.consensus_error for u in model.updates]  # mgsim run stores them per update
    return {**results_metrics(simulate(model)).headline(), "max_consensus_error": max(errors)}


def _assert_metrics(got: dict[str, float], want: dict[str, float], rel: float) -> None:
    for key in set(METRICS) - {"diverging"}:  # diverging: tests/test_divergence.py
        if np.isnan(want[key]):
            assert np.isnan(got[key]), key
        else:
            assert got[key] == pytest.approx(want[key], rel=rel, abs=1e-12), key


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("three_dg", ["controller.a_ij=0.2", "controller.a_ij=0.9"]),
        ("three_dg", ["metrics.overcurrent_pickup=0.9", "metrics.overcurrent_pickup=5"]),
        ("three_dg_pi", ["controller.feedforward=0.9"]),
        ("three_dg_mixed", ["simulation.T_s=100 us"]),
        ("six_dg_inverter", ["controller.a_ij=0.5"]),
    ],
)
def test_sweep_metrics_equal_what_mgsim_run_reports(root: Path, name: str, sets: list[str]) -> None:
    models = _models(root, name, sets, 2.6 if name == "six_dg_inverter" else 0.6)
    runs = run_points(models, None, HeadlineSink)
    points = [point_result(m, r, None) for m, r in zip(models, runs, strict=True)]  # type: ignore[arg-type]
    for model, point in zip(models, points, strict=True):
        _assert_metrics(point.metrics, _headline_of_run(model), 1e-9)
    trips = [p.metrics["first_trip_s"] for p in points]
    if "metrics.overcurrent_pickup=0.9" in sets:
        assert np.isfinite(trips[0]) and np.isnan(trips[1])  # the low pickup trips


@pytest.mark.parametrize("chunk", [1, 5, 10_000])
def test_reduction_alone_equals_the_metrics_on_identical_states(root: Path, chunk: int) -> None:
    """Same states into both, in chunks of any size: only the squared comparisons may
    differ (round-off)."""
    models = _models(root, "three_dg", ["controller.a_ij=0.5", "controller.a_ij=0.05"])
    states = [propagate_states(m)[0] / m.scale for m in models]
    sink = HeadlineSink(models)
    nx = models[0].plant.nx
    for a in range(0, len(states[0]), chunk):
        y = np.stack([X[a : a + chunk, :nx].T for X in states])
        sink.consume(np.arange(2), a, y)
    for model, X, got in zip(models, states, sink.results(), strict=True):
        got = {**got, "max_sharing_error_pu": sharing_error(model, X[-1])}
        got["max_consensus_error"] = max(u.consensus_error for u in model.updates)
        _assert_metrics(got, _headline_of_run(model), 1e-13)


def test_series_rows_of_the_sweep_are_the_stored_outputs(root: Path) -> None:
    (model,) = _models(root, "three_dg", ["controller.a_ij=0.3"])
    (run,) = run_points([model], 50, HeadlineSink)
    point = point_result(model, run, 50)  # type: ignore[arg-type]
    ref = simulate(model)
    rows = ref.sample % 50 == 0
    np.testing.assert_allclose(point.series["line/i_dq"], ref.line_i_dq[rows], atol=1e-8)
    np.testing.assert_allclose(point.series["dg/p"], ref.dg_p[rows], atol=1e-8)


def test_a_diverging_point_fails_with_the_engines_message(root: Path) -> None:
    path = root / "scenarios" / "three_dg.yaml"
    over = (parse_override("controller.a_ij=5"), parse_override("controller.consensus_sign=plus"))
    bad = build_model(load_scenario(path, overrides=over))
    good = build_model(load_scenario(path, overrides=(parse_override("controller.a_ij=0.5"),)))
    out = run_points([good, bad], None, HeadlineSink)
    assert isinstance(out[0], SweepRun)
    assert isinstance(out[1], SimulationError)
    with pytest.raises(SimulationError) as info:
        simulate(bad)
    assert str(out[1]) == str(info.value)


@pytest.mark.slow
def test_a_constant_power_point_takes_the_per_sample_path(root: Path) -> None:
    (model,) = _models(root, "three_dg", ["buses[0].load.model=constant_power"])
    (run,) = run_points([model], None, HeadlineSink)
    assert isinstance(run, SweepRun)
    point = point_result(model, run, None)
    _assert_metrics(point.metrics, _headline_of_run(model), 1e-12)


def test_projection_keeps_the_plant_and_the_series_rows(root: Path) -> None:
    (model,) = _models(root, "three_dg", ["controller.a_ij=0.3"])
    proj = projection(model, 100)
    np.testing.assert_array_equal(proj.columns, np.arange(model.plant.nx))
    np.testing.assert_array_equal(proj.rows, np.arange(0, model.n_samples + 1, 100))
    assert len(projection(model, None).rows) == 0


@pytest.mark.slow
def test_a_sweep_flags_the_points_that_still_grow(root: Path, tmp_path: Path) -> None:
    """The issue's case: the '+' consensus sign; a_ij = 0.7 grows at the horizon (3 pu and
    rising), a_ij = 0 does not (tests/test_divergence.py judges single runs the same way)."""
    from typer.testing import CliRunner

    from mgsim.cli import app

    args = ["sweep", "three_dg", "--aij", "0,0.7", "--set", "controller.consensus_sign=plus"]
    res = CliRunner().invoke(app, [*args, "-o", str(tmp_path), "-q"])
    assert res.exit_code == 0, res.output
    assert "1 point still grows at the horizon" in res.stderr and ": 1;" in res.stderr
    rows = (tmp_path / "summary.csv").read_text().splitlines()
    column = rows[0].split(",").index("diverging")
    assert [r.split(",")[column] for r in rows[1:]] == ["0.0", "1.0"]


@pytest.mark.slow
def test_the_diverging_figure_is_a_yes_no_axis_with_the_count(root: Path, tmp_path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mgsim.sweep import make_plan, run_sweep
    from mgsim.sweep.report import _flag_axis

    sets = ("controller.consensus_sign=plus",)
    plan = make_plan(root / "scenarios" / "three_dg.yaml", "0,0.7", sets=sets)
    outcome = run_sweep(plan, tmp_path, batch_size=2)
    assert outcome.diverging == (1,) and tmp_path / "diverging.png" in outcome.files
    fig, ax = plt.subplots()
    _flag_axis(ax, np.array([0.0, 1.0, np.nan, 1.0]), "three_dg", "diverging")
    assert [t.get_text() for t in ax.get_yticklabels()] == ["no", "yes"]
    assert "2 of 3 points" in ax.get_title()
    plt.close(fig)
