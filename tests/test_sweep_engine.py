"""The batched engine against the single-point engine (mgsim.engine.run.simulate)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from mgsim.assembly import Model, build_model
from mgsim.engine.batched import advance_constant_batch, shared_scaled_map, simulate_batch
from mgsim.engine.linear import scaled_map
from mgsim.engine.run import SimulationError, simulate
from mgsim.results import Results
from mgsim.scenario.loader import load_scenario, parse_override


def _models(root: Path, name: str, sets: list[str]) -> list[Model]:
    path = root / "scenarios" / f"{name}.yaml"
    short = parse_override("simulation.horizon=0.6")
    return [build_model(load_scenario(path, overrides=(short, parse_override(s)))) for s in sets]


@pytest.mark.parametrize(
    ("name", "sets"),
    [
        ("three_dg", [f"controller.a_ij={a}" for a in (0.0, 0.35, 1.0)]),
        ("three_dg_pi", ["controller.feedforward=0.9", "controller.feedforward=0.95"]),
    ],
)
def test_batched_matches_single_point_engine(root: Path, name: str, sets: list[str]) -> None:
    models = _models(root, name, sets)
    batched = simulate_batch(models)
    for model, res in zip(models, batched, strict=True):
        ref = simulate(model)
        assert isinstance(res, Results)
        np.testing.assert_array_equal(res.sample, ref.sample)
        # the blocked powers round differently from the per-stride ones; the FBL loop is
        # strongly non-normal, so round-off reaches ~1e-9 pu (both are that far from an
        # extended-precision reference)
        err = np.max(np.abs(res.x - ref.x) / model.plant.scale)
        assert err < 1e-8
        np.testing.assert_allclose(res.u, ref.u, rtol=0, atol=1e-8 * model.plant.pu.v_base)


def test_shared_discretization_gives_the_engines_maps_exactly(root: Path) -> None:
    models = _models(root, "three_dg", ["controller.a_ij=0.2", "controller.a_ij=0.9"])
    cache: dict[bytes, object] = {}
    for m in models:
        for k in (0, 5000):
            ref = m.references(np.array([k]))[0]
            np.testing.assert_array_equal(shared_scaled_map(m, k, cache), scaled_map(m, k, ref))  # type: ignore[arg-type]
    assert len(cache) == 2  # one discretization per load setting, shared by both points


def test_blocked_advance_equals_repeated_products() -> None:
    rng = np.random.default_rng(1)
    phi = rng.normal(size=(3, 5, 5)) * 0.3
    X0 = rng.normal(size=(3, 5))
    stored = np.array([0, 3, 6, 9, 12, 15, 18, 20], dtype=np.int64)
    rec, X = advance_constant_batch(phi, X0, 1, 20, stored, block=2)
    want, x = [], X0.copy()
    for k in range(1, 20):
        x = np.einsum("bij,bj->bi", phi, x)
        if k + 1 in stored:
            want.append(x)
    np.testing.assert_allclose(rec, np.stack(want, axis=1), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(X, x, rtol=1e-12, atol=1e-12)


def test_a_point_that_diverges_fails_alone_with_the_engines_message(root: Path) -> None:
    sets = ["controller.a_ij=0.5", "controller.consensus_sign=plus"]
    path = root / "scenarios" / "three_dg.yaml"
    good = build_model(load_scenario(path, overrides=(parse_override(sets[0]),)))
    bad_sc = load_scenario(
        path,
        overrides=(parse_override("controller.a_ij=5"), parse_override(sets[1])),
    )
    bad = build_model(bad_sc)
    out = simulate_batch([good, bad])
    assert isinstance(out[0], Results)
    assert isinstance(out[1], SimulationError)
    with pytest.raises(SimulationError) as info:
        simulate(bad)
    assert str(out[1]) == str(info.value)


def test_result_of_a_point_does_not_depend_on_its_batch(root: Path) -> None:
    models = _models(root, "three_dg", [f"controller.a_ij={a}" for a in (0.1, 0.2, 0.3)])
    alone = simulate_batch(models[1:2])[0]
    together = simulate_batch(models)[1]
    assert isinstance(alone, Results) and isinstance(together, Results)
    np.testing.assert_array_equal(alone.x, together.x)
