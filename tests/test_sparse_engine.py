"""The sparse engine (mgsim/engine/sparse.py, mgsim/engine/equilibrium.py) against the dense
exact maps, the matrix exponential and the continuous-time equilibrium equations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from numpy.typing import NDArray
from support import bundled, expm_extended
from typer.testing import CliRunner

from mgsim.assembly import Model, build_model
from mgsim.cli import app
from mgsim.engine.closed_loop import measure
from mgsim.engine.equilibrium import operating_point
from mgsim.engine.linear import scaled_increment
from mgsim.engine.rest_point import operating_point_at
from mgsim.engine.run import propagate_states, simulate
from mgsim.engine.segments import run_segments
from mgsim.engine.sparse import SparseModelTerms, step
from mgsim.engine.sparse_path import SparsePath
from mgsim.engine.steady import steady_state
from mgsim.scenario.engine_choice import (
    SHARED_NUMBERS_FROM_STATES,
    SPARSE_FROM_STATES,
    plant_state_count,
)
from mgsim.scenario.errors import InputError
from mgsim.scenario.generate import grid_scenario
from mgsim.scenario.loader import load_scenario, parse_override
from mgsim.scenario.scenario import Scenario

Array = NDArray[np.float64]
SPARSE = "simulation.engine=sparse"
runner = CliRunner()


def _pair(name: str, *sets: str) -> tuple[Model, Model]:
    dense = build_model(bundled(name, "simulation.engine=dense", *sets))
    sparse = build_model(bundled(name, SPARSE, *sets))
    assert not dense.plant.sparse and sparse.plant.sparse
    return dense, sparse


def _trajectory(model: Model, X0: Array) -> Array:
    """Scaled states at every sample from the SI state ``X0`` (no bound check)."""
    stored = np.arange(model.n_samples + 1, dtype=np.int64)

    def no_check(a: int, b: int, X: Array) -> None:
        del a, b, X

    out = run_segments(model, X0 / model.scale, stored, no_check, scaled_increment)
    assert out is not None
    return out


def _plain_iteration(model: Model, X0: Array) -> Array:
    """The reference: scaled states at every sample by plain iteration of the dense exact
    homogeneous map of each sample by its increment, ``[X; 1] <- [X; 1] + (Phi~ - I) [X; 1]``
    (rebuilt at every sample of a ramp, no fixed point, no powers and no chunks)."""
    out = np.empty((model.n_samples + 1, model.size + 1))
    out[0] = np.append(X0 / model.scale, 1.0)
    for seg in model.schedule.segments():
        assert seg.reset is None
        ref = model.references(np.array([seg.first]))[0]
        delta = None if seg.ramp else scaled_increment(model, seg.first, ref)
        for k in range(seg.first, seg.last):
            d = scaled_increment(model, k, ref) if delta is None else delta
            out[k + 1] = out[k] + d @ out[k]
    return out[:, :-1]


@pytest.mark.parametrize("name", ["three_dg.yaml", "three_dg_pi.yaml", "three_dg_mixed.yaml"])
def test_each_sparse_sample_matches_the_dense_map(name: str) -> None:
    """From states along the load-step transient, one sample of the sparse path (Taylor
    action, sparse law) against the dense exact homogeneous map: 1e-13 pu."""
    dense, sparse = _pair(name, "simulation.horizon=0.53")
    X0 = steady_state(dense)
    ref = _plain_iteration(dense, X0)
    path = SparsePath(sparse)
    k_event = dense.schedule.sample(0.5)
    worst = 0.0
    for k in [0, *range(k_event, dense.n_samples, 25)]:
        sys = path.system_at(k)
        X1 = step(path.terms, sys, (ref[k] * dense.scale)[:, None])[:, 0] / dense.scale
        worst = max(worst, float(np.max(np.abs(X1 - ref[k + 1]))))
    assert worst < 1e-13, worst


def test_sparse_runs_follow_the_dense_maps_of_the_pi_loop() -> None:
    """The same initial state through the load step, against plain iteration of the dense
    maps: with the PI loop they agree to round-off."""
    dense, sparse = _pair("three_dg_pi.yaml", "simulation.horizon=0.53")
    X0 = steady_state(dense)
    ref, b = _plain_iteration(dense, X0), _trajectory(sparse, X0)
    assert np.max(np.abs(ref - ref[0])) > 1e-3  # the step moves the state
    assert np.max(np.abs(ref - b)) < 1e-12, np.max(np.abs(ref - b))


LD = np.longdouble


def _extended_reference(model: Model) -> Array:
    """SI states at every sample of a run without ramps or resets: the deviation from each
    segment's operating point (:func:`operating_point`, checked against the equilibrium
    equations below) advanced in extended precision by the segment's one-sample map, from
    :func:`support.expm_extended` of the per-unit augmented generator and the law on the state,
    composed in extended precision. (The operating point itself is fixed by the data only
    to about 1e-9 pu: one rounding of the generator's entries moves it that much, the slow
    sharing mode's conditioning; the engines and this reference share it.)"""
    terms = SparseModelTerms(model)
    nx, nu, vb = terms.nx, 2 * terms.n, LD(terms.v_base)
    sc = model.scale.astype(LD)
    segs = list(model.schedule.segments())
    assert all(not seg.ramp and seg.reset is None for seg in segs)
    out = np.empty((model.n_samples + 1, len(sc)), dtype=LD)
    X = operating_point_at(model, 0).astype(LD) / sc
    out[0] = X
    for seg in segs:
        k = seg.first
        ref = model.references(np.array([k]))[0]
        p, q = model.loads.powers(np.array([k]))
        _, _, A_cl, e = terms.closed_loads(p[0], q[0], ref)
        E = expm_extended(terms.generator(A_cl, e).toarray() * model.T_s)
        G = terms.system(p[0], q[0], ref).G.toarray().astype(LD) * sc[None, :]
        # deviations of the scaled state: x+ = E_xx x + E_xu (u / V_base), z+ from the law
        plant = np.eye(nx, len(sc), dtype=LD)
        phi = np.vstack([E[:nx, :nx] @ plant + E[:nx, nx:-1] @ G[:nu] / vb, G[nu:] / sc[nx:, None]])
        rest = operating_point_at(model, k).astype(LD) / sc
        dX = X - rest
        for j in range(k, seg.last):
            dX = phi @ dX
            out[j + 1] = rest + dX
        X = rest + dX
    return (out * sc).astype(float)


@pytest.mark.parametrize("name", ["three_dg.yaml", "three_dg_mixed.yaml"])
def test_sparse_and_dense_runs_against_an_extended_precision_reference(name: str) -> None:
    """The proposed controller through its load step (2.5 s). Its sampled loop has a slow
    sharing mode (|lambda| = 1 - 1.1e-4 per sample, eigenvector condition 4e2), along which a
    rounding error of a formed one-sample map (a few 1e-15 projected) would be repeated every
    sample and build up over the mode's 1e4 samples (formed maps and their powers were 5e-10
    to 7e-10 pu off). The sparse path forms no map, and the dense path advances ``X + (Phi -
    I) X`` with the increment formed from the loop's continuous-time rate: both are about
    1e-11 pu off (their rounding falls on the state, differently every sample)."""
    dense, sparse = _pair(name)
    for model, tol in ((sparse, 1e-10), (dense, 1e-10)):
        ref = _extended_reference(model)  # from the model's own operating points
        assert np.max(np.abs(ref - ref[0]) / model.scale) > 1e-3  # the step moves the state
        X = propagate_states(model)[0]
        err = float(np.max(np.abs(X - ref) / model.scale))
        assert err < tol, (model.plant.sparse, err)


def _grid_pair(side: int) -> tuple[Model, Model]:
    """A ``side`` x ``side`` generated grid on the dense and on the sparse engine."""
    text = grid_scenario(side, side)
    return tuple(  # type: ignore[return-value]
        build_model(
            load_scenario("grid.yaml", text, overrides=(parse_override(f"simulation.engine={e}"),))
        )
        for e in ("dense", "sparse")
    )


def test_both_engines_build_the_same_law_and_rest_at_the_same_point() -> None:
    """From SHARED_NUMBERS_FROM_STATES plant states up the law is assembled once, sparse, and
    turned dense for the dense engine: the same numbers to the last bit, so both engines'
    operating points agree to round-off (the slow sharing mode makes the operating point
    sensitive to the law's rounding, condition 1e7: 1.5e-9 pu on this grid otherwise)."""
    dense, sparse = _grid_pair(10)
    assert dense.plant.nx >= SHARED_NUMBERS_FROM_STATES
    for name in ("D", "D_z", "F", "F_z"):
        np.testing.assert_array_equal(getattr(dense.law, name), getattr(sparse.law, name).toarray())
    X_dense, X_sparse = steady_state(dense), steady_state(sparse)
    assert np.max(np.abs(X_dense - X_sparse) / dense.scale) < 1e-11


@pytest.mark.slow
def test_sparse_path_follows_the_ramp_and_the_periodic_updates() -> None:
    """six_dg over its 3 s: a load step, a load ramp (the sample systems rebuilt at every
    sample) and the periodic secondary updates, against plain iteration of the whole
    homogeneous state (5.0e-10 pu measured) and against the dense engine (3.5e-10 pu). Where
    the whole state is advanced (the plain iteration; both engines during the ramp, which has
    no fixed point) ``(Phi - I) X`` and the offset cancel at rest, and their rounding, nearly
    the same every sample, adds up along the slow sharing mode."""
    dense, sparse = _pair("six_dg_inverter.yaml")
    X0 = steady_state(dense)
    ref, b = _plain_iteration(dense, X0), _trajectory(sparse, X0)
    assert np.max(np.abs(ref - b)) < 2e-9, np.max(np.abs(ref - b))
    X_dense = propagate_states(dense)[0] / dense.scale
    assert np.max(np.abs(X_dense - b)) < 2e-9, np.max(np.abs(X_dense - b))


@pytest.mark.slow
def test_the_engines_agree_on_the_100_dg_grid() -> None:
    """The generated 10 x 10 meshed grid (760 states) through its load step, 2.5 s: the
    dense engine (``X + (Phi - I) X`` per sample) and the sparse one (the Taylor action) agree
    to 1e-10 pu at every sample (4.3e-11 measured; 5.6e-10 when the dense engine iterated
    formed maps and their powers)."""
    dense, sparse = _grid_pair(10)
    a = propagate_states(dense)[0] / dense.scale
    b = propagate_states(sparse)[0] / sparse.scale
    assert np.max(np.abs(a - a[0])) > 1e-2  # the step moves the state
    assert np.max(np.abs(a - b)) < 1e-10, np.max(np.abs(a - b))


@pytest.mark.parametrize("name", ["three_dg.yaml", "three_dg_pi.yaml", "six_dg_inverter.yaml"])
def test_operating_point_solves_the_equilibrium_equations(name: str) -> None:
    """The equations of the plant with the control held, evaluated with the dense matrices:
    ``dx/dt = 0`` and ``z = F y + F_z z`` to round-off; the dense fixed point of the sampled
    map is the same operating point within its conditioning (1e-8 pu)."""
    dense, sparse = _pair(name)
    X = operating_point(sparse)
    pl, law, nx = dense.plant, dense.law, dense.plant.nx
    p, q = dense.loads.powers(np.array([0]))
    ref = dense.references(np.array([0]))
    y = measure(dense, X[None, :nx], p, q, ref)[0]
    u = law.D @ y + law.D_z @ X[nx:]
    i_l = y[nx : nx + 2 * pl.n]
    xdot = pl.net.A @ X[:nx] + pl.net.B_u @ u + pl.net.B_L @ i_l
    # per unit of each state's rate at the sample rate: 1 pu per sample would be 1 / T_s
    rate = np.abs(xdot) * dense.T_s / pl.scale
    assert np.max(rate) < 1e-12, np.max(rate)
    z_res = (law.F @ y + law.F_z @ X[nx:] - X[nx:]) / dense.scale[nx:]
    assert np.max(np.abs(z_res), initial=0.0) < 1e-12
    assert np.max(np.abs(X - steady_state(dense)) / dense.scale) < 1e-8
    # one sample of the sparse path leaves it in place
    path = SparsePath(sparse)
    X1 = step(path.terms, path.system_at(0), X[:, None])[:, 0]
    assert np.max(np.abs(X1 - X) / dense.scale) < 1e-13


def test_one_sample_action_matches_the_matrix_exponential() -> None:
    """The action on ``[x; u; 1]`` of one sample's generator (4 x 4 grid, 112 states) against
    scipy's dense ``expm``: within the stated backward error (2^-53 of ``||T M||_1``)."""
    sc = load_scenario("g.yaml", grid_scenario(4, 4), overrides=(parse_override(SPARSE),))
    model = build_model(sc)
    path = SparsePath(model)
    sys = path.system_at(0)
    action = sys.action
    M = sys.action.A.toarray()
    rng = np.random.default_rng(7)
    W = rng.standard_normal((M.shape[0], 3))
    W[-1] = 1.0
    exact = scipy.linalg.expm(model.T_s * M) @ W
    got, tail = action.apply(W, with_tail=True)
    err = np.abs(got - exact).sum(axis=0).max() / np.abs(exact).sum(axis=0).max()
    norm = np.abs(model.T_s * M).sum(axis=0).max()
    assert err < 100 * action.backward_error_bound * norm, (err, norm)
    assert tail < 1e-15 * np.abs(exact).sum(axis=0).max()


def _grid(side: int, *sets: str) -> Scenario:
    return load_scenario(
        "g.yaml", grid_scenario(side, side), overrides=tuple(parse_override(s) for s in sets)
    )


def test_auto_takes_the_sparse_engine_from_the_threshold() -> None:
    small, large = _grid(16), _grid(17)
    assert plant_state_count(small) < SPARSE_FROM_STATES <= plant_state_count(large)
    assert not build_model(small).plant.sparse
    assert build_model(large).plant.sparse
    # what the sparse engine cannot run stays dense under auto
    cpl = _grid(17, "buses[0].load.model=constant_power")
    assert not build_model(cpl).plant.sparse


def test_a_sparse_run_reports_its_path(tmp_path: Path) -> None:
    res = simulate(build_model(bundled("three_dg_pi.yaml", SPARSE, "simulation.horizon=0.51")))
    assert res.engine_path == "sparse"
    out = runner.invoke(
        app, ["run", "three_dg_pi", "-o", str(tmp_path / "o"), "--set", SPARSE, "--no-plots"]
    )
    assert out.exit_code == 0, out.output


@pytest.mark.parametrize(
    ("sets", "where", "words"),
    [
        (("buses[0].load.model=constant_power",), "simulation.engine", "constant-power"),
        (("simulation.control=continuous",), "simulation.control", "continuous"),
        (("simulation.hold=stationary_frame",), "simulation.hold", "stationary"),
        (("metrics.between_samples=true",), "metrics.between_samples", "between samples"),
    ],
)
def test_what_the_sparse_engine_cannot_run_is_refused(
    sets: tuple[str, ...], where: str, words: str, tmp_path: Path
) -> None:
    with pytest.raises(InputError) as info:
        bundled("three_dg.yaml", SPARSE, *sets)
    text = str(info.value)
    assert where in text and words in text and "engine 'sparse'" in text, text
    args = [a for s in (SPARSE, *sets) for a in ("--set", s)]
    out = runner.invoke(app, ["run", "three_dg", "-o", str(tmp_path / "out"), *args])
    assert out.exit_code == 2, out.output
    assert where in out.output, out.output
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name", ["three_dg.yaml", "six_dg_inverter.yaml"])
def test_sparse_eig_finds_the_slowest_modes_of_the_dense_spectrum(name: str) -> None:
    """ARPACK on the one-sample map as an operator (mgsim/analysis/sparse_eigen.py) against
    the dense decomposition of the same loop: the modes it finds are the slowest, to 1e-10."""
    from mgsim.analysis.eigen import spectrum

    dense, sparse = _pair(name)
    full, found = spectrum(dense), spectrum(sparse)
    assert found.of_states == sparse.size and 0 < len(found.modes) <= sparse.size
    lam = np.sort(np.abs(full.lam_values()))[::-1]
    assert abs(found.radius - lam[0]) < 1e-12
    assert abs(found.slowest - full.slowest) < 1e-6  # Re s = ln|lambda| / T_s
    for m in found.modes:
        assert np.min(np.abs(full.lam_values() - m.lam)) < 1e-10
        assert abs(m.lam) >= lam[len(found.modes) - 1] - 1e-10  # among the slowest
    out = runner.invoke(app, ["eig", name.removesuffix(".yaml"), "--set", SPARSE])
    assert out.exit_code == 0, out.output
    assert "slowest of" in out.output and "ARPACK" in out.output


def test_shift_invert_operator_inverts_phi_minus_identity() -> None:
    """``(Phi - I)^-1`` of mgsim/analysis/sparse_eigen.py (LU of the equilibrium Jacobian,
    GMRES on T phi_1(A T)) against the dense map: ``(Phi - I) w = v`` to the loop's
    conditioning (the slow sharing mode: 1e-8 relative)."""
    from mgsim.analysis.eigen import closed_loop_matrix
    from mgsim.analysis.sparse_eigen import _shift_invert

    dense, sparse = _pair("three_dg.yaml")
    phi = closed_loop_matrix(dense)
    n, op = _shift_invert(sparse, 0)
    v = np.random.default_rng(1).standard_normal(n)
    w = op.matvec(v)  # type: ignore[attr-defined]
    assert np.max(np.abs(phi @ w - w - v)) < 1e-8 * np.max(np.abs(v))


@pytest.mark.slow
def test_sparse_eig_separates_the_clustered_slow_modes_of_a_grid() -> None:
    """The 100-DG grid's 200 slow modes lie within 2e-5 of each other in |lambda|; in
    shift-invert form ARPACK finds the slowest ones, those of the dense decomposition."""
    from mgsim.analysis.eigen import spectrum

    text = grid_scenario(10, 10)
    dense = build_model(load_scenario("g.yaml", text))
    sparse = build_model(load_scenario("g.yaml", text, overrides=(parse_override(SPARSE),)))
    full, found = spectrum(dense), spectrum(sparse)
    lam = np.sort(np.abs(full.lam_values()))[::-1]
    assert abs(found.radius - lam[0]) < 1e-12
    for m in found.modes:
        assert np.min(np.abs(full.lam_values() - m.lam)) < 1e-11
        assert abs(m.lam) >= lam[len(found.modes) - 1] - 1e-11
