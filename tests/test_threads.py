"""BLAS thread limits (mgsim.threads): the count chosen by problem size, and the limit in
force inside the engine's entry points. No timings here (benchmarks/bench_load.py has them)."""

from __future__ import annotations

from collections.abc import Sequence
from types import SimpleNamespace

import pytest
from support import scenario
from threadpoolctl import threadpool_info, threadpool_limits  # type: ignore[import-untyped]

import mgsim.engine.batched as batched
import mgsim.threads as threads
from mgsim.api import build_model, simulate
from mgsim.engine.batched import simulate_batch
from mgsim.threads import (
    ENV_VAR,
    PARALLEL_MIN_STATES,
    blas_limited,
    blas_threads,
    blas_threads_for,
    current_blas_threads,
    free_cores,
    limited_blas,
)


def _blas_counts() -> list[int]:
    return [int(i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]


@pytest.fixture(autouse=True)
def _size_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    """The size rule, whatever the environment sets."""
    monkeypatch.delenv(ENV_VAR, raising=False)


def test_small_problems_get_one_thread() -> None:
    for n in (0, 18, 100, PARALLEL_MIN_STATES - 1):
        assert blas_threads_for(n, free=8) == 1


def test_large_problems_get_the_free_cores() -> None:
    assert blas_threads_for(PARALLEL_MIN_STATES, free=8) == 8
    assert blas_threads_for(10 * PARALLEL_MIN_STATES, free=2) == 2
    assert blas_threads_for(10 * PARALLEL_MIN_STATES, free=1) == 1
    assert free_cores() >= 1


def test_environment_variable_overrides_the_size_rule(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(ENV_VAR, "3")
    assert blas_threads_for(18) == 3
    monkeypatch.setenv(ENV_VAR, "0")
    with pytest.raises(ValueError, match=ENV_VAR):
        blas_threads_for(18)


def test_limits_never_raise_the_count_and_restore_it() -> None:
    with threadpool_limits(limits=2):
        assert current_blas_threads() == 2
        with limited_blas(18) as inside:
            assert inside == 1
            assert set(_blas_counts()) == {1}
            with blas_threads(4) as nested:  # an inner request cannot raise an outer limit
                assert nested == 1
                assert set(_blas_counts()) == {1}
        assert set(_blas_counts()) == {2}


def test_decorator_sizes_by_the_first_argument(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[int] = []
    free = [2]
    monkeypatch.setattr(threads, "free_cores", lambda: free[0])
    monkeypatch.delenv(threads.ENV_VAR, raising=False)

    @blas_limited
    def run(models: Sequence[object], tag: str = "") -> str:
        seen.append(current_blas_threads())
        return tag

    big = SimpleNamespace(size=10 * PARALLEL_MIN_STATES)
    with threadpool_limits(limits=2):
        assert run([SimpleNamespace(size=18)], tag="a") == "a"
        run(models=[SimpleNamespace(size=18), SimpleNamespace(size=30)])
        with blas_threads(2):
            run([big])  # large, 2 cores free: both
            free[0] = 1
            run([big])  # large, 1 core free: one
    assert seen == [1, 1, 2, 1]
    assert run.__wrapped__ is not None  # type: ignore[attr-defined]


def test_simulate_runs_on_one_blas_thread() -> None:
    model = build_model(scenario())
    seen: list[list[int]] = []
    with threadpool_limits(limits=2):
        simulate(model, progress=lambda _: seen.append(_blas_counts()))
        assert set(_blas_counts()) == {2}  # restored
    assert seen
    assert all(set(c) == {1} for c in seen)


def test_simulate_batch_runs_on_one_blas_thread(monkeypatch: pytest.MonkeyPatch) -> None:
    seen: list[list[int]] = []
    run_group = batched._run_group

    def spy(*args: object, **kwargs: object) -> object:
        seen.append(_blas_counts())
        return run_group(*args, **kwargs)  # type: ignore[arg-type]

    monkeypatch.setattr(batched, "_run_group", spy)
    models = [build_model(scenario()) for _ in range(2)]
    with threadpool_limits(limits=2):
        out = simulate_batch(models)
        assert set(_blas_counts()) == {2}
    assert len(out) == 2
    assert seen
    assert all(set(c) == {1} for c in seen)
