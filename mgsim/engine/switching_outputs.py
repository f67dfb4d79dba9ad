"""The switch-level run's report from its states at every sample: the modulator is replayed
on the stored commands (deterministic, so nothing is recorded while the run advances), and
the windows' waveforms come from the exact solution inside each sample
(:meth:`mgsim.engine.stationary.ModalPlant.waveform`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.assembly import Model
from mgsim.engine.closed_loop import outputs
from mgsim.engine.periodic import PeriodicStartError, common_period
from mgsim.engine.stationary import vector_positions
from mgsim.engine.switching import SwitchingPath, averaged_start, dc_links, modulator
from mgsim.physics.pwm import PHASES, duty_ratios
from mgsim.scenario.pwm import WaveformWindow
from mgsim.switching_report import DISTORTION_SIGNALS, SwitchingReport, Waveform, distortion

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]

ROWS = 4096
"""Samples whose commands are recomputed at once."""


def commands(model: Model, X: Array) -> Array:
    """The dq inverter commands ``u`` [V] at every sample from the SI states ``X``."""
    ks = np.arange(len(X), dtype=np.int64)
    p, q = model.loads.powers(ks)
    ref = model.references(ks)
    u = np.empty((len(X), 2 * model.plant.n))
    for a in range(0, len(X), ROWS):
        b = min(a + ROWS, len(X))
        u[a:b] = outputs(model, ks[a:b], X[a:b], p[a:b], q[a:b], ref[a:b])[1]
    return u


def overmodulation(model: Model, u: Array) -> Array:
    """Per sample and DG, the fraction of its carrier periods that clip [-] (``(N+1, n)``,
    the last sample 0: it starts no period)."""
    mod, n = modulator(model), model.plant.n
    angles = mod.angles(mod.omega * model.T_s * np.arange(len(u), dtype=np.float64))
    v = (u[:, :n] + 1j * u[:, n:])[:, :, None] * np.exp(1j * angles)[:, None, :]
    _, clipped = duty_ratios(v, dc_links(model)[None, :, None], mod.modulation)
    out: Array = clipped.mean(axis=-1)
    out[-1] = 0.0
    return out


def _post_reset(model: Model, k: int, x: Array) -> Array:
    """The state at sample ``k`` after its reset (if any), from which the sample starts."""
    for at, reset in model.schedule.resets:
        if at == k:
            x = x.copy()
            x[reset.indices] = reset.values
    return x


def _phase_signals(model: Model, s: CArray, legs: Array, v_dc: Array) -> dict[str, Array]:
    """The phase values of the stationary space vectors ``s`` ``(P, m)`` per signal, and
    the bridge phase voltages from the legs' states ``legs`` ``(P, n, 3)``."""
    layout, nx = model.plant.layout, model.plant.nx
    out = {}
    for name, block in (("i_a", "i_ad"), ("v_o", "v_od"), ("i_l", "i_ld")):
        cols = vector_positions(layout, nx, block) if block in layout else np.zeros(0, np.intp)
        out[name] = np.real(s[:, cols, None] * PHASES[None, None, :])
    pole = legs * v_dc[None, :, None]
    out["v_inv"] = pole - pole.mean(axis=-1, keepdims=True)
    return out


def window_waveform(model: Model, X: Array, u: Array, window: WaveformWindow) -> Waveform:
    """The waveforms of one window from the SI states ``X`` and commands ``u`` at every
    sample."""
    mod, n, nx = modulator(model), model.plant.n, model.plant.nx
    P = window.points_per_carrier
    tau = (np.arange(mod.carriers * P) / P) * mod.T_c
    first = int(np.ceil(window.start / model.T_s - 1e-9))
    last = min(int(np.floor(window.end / model.T_s + 1e-9)), model.n_samples)
    paths: dict[object, SwitchingPath] = {}
    times, states, legs = [], [], []
    v_dc = dc_links(model)
    for k in range(first, last):
        network = model.schedule.network(k)
        if network not in paths:
            paths[network] = SwitchingPath(model.in_network(network))
        prep = paths[network].prepared(k)
        theta = mod.omega * k * model.T_s
        zeta = prep.plant.to_modal(_post_reset(model, k, X[k, :nx]), theta)
        on, off, _ = paths[network].pulses(prep, zeta, theta, u[k])
        modal = paths[network].inside(prep, zeta, theta, on, off, tau)
        states.append(modal @ prep.plant.V.T)
        t = tau[:, None, None, None]
        legs.append(((on[None] <= t) & (t < off[None])).any(axis=-1))
        times.append(k * model.T_s + tau)
    time = np.concatenate(times) if times else np.zeros(0)
    s = np.concatenate(states) if states else np.zeros((0, nx // 2), complex)
    leg = np.concatenate(legs).astype(float) if legs else np.zeros((0, n, 3))
    signals = _phase_signals(model, s, leg, v_dc)
    thd, ripple = {}, {}
    for name in DISTORTION_SIGNALS:
        values = signals[name][:, :, 0]
        if len(time) and values.shape[1]:
            thd[name], ripple[name] = distortion(time, values, mod.omega, P)
        else:
            thd[name] = ripple[name] = np.full(values.shape[1], np.nan)
    return Waveform(window.start, window.end, time, signals, thd, ripple)


def start_facts(model: Model, X: Array) -> tuple[int, float, float]:
    """``(period, start distance, repeat error)`` of :class:`SwitchingReport` from the SI
    states ``X`` at every sample."""
    try:
        L = common_period(model.scenario.base.f_nominal, model.T_s)
    except PeriodicStartError:
        return 0, float("nan"), float("nan")
    if model.scenario.simulation.switching.start != "periodic":
        return L, float("nan"), float("nan")
    scale = model.scale
    distance = float(np.abs((X[0] - averaged_start(model)) / scale).max())
    quiet = len(X) > L and not [k for k in model.breakpoints() if 0 < k < L]
    repeat = float(np.abs((X[L] - X[0]) / scale).max()) if quiet else float("nan")
    return L, distance, repeat


def switching_report(model: Model, X: Array) -> SwitchingReport:
    """The report of a switch-level run from its SI states ``X`` at every sample."""
    sw = model.scenario.simulation.switching
    u = commands(model, X)
    mod = modulator(model)
    period, distance, repeat = start_facts(model, X)
    return SwitchingReport(
        carriers=mod.carriers,
        T_c=mod.T_c,
        V_dc=sw.V_dc,
        modulation=sw.modulation,
        angle=sw.angle,
        overmodulation=overmodulation(model, u),
        waveforms=tuple(window_waveform(model, X, u, w) for w in sw.waveforms),
        start=sw.start,
        period=period,
        start_distance=distance,
        repeat_error=repeat,
    )
