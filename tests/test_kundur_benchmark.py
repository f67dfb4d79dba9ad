"""Cross-tool benchmark: Kundur's two-area system with classical machines, mgsim's machine
model against ANDES's eigenvalues (tests/baselines/kundur_gencls_andes.csv, with its source).

The four machines are mgsim's two-axis model in its classical configuration (``x_d = x'_d =
x_q = x'_q``, so ``E'`` stays put; ``r_a = D = 0``): :class:`mgsim.physics.machine.TwoAxis`
gives the rates, its rest state comes from the power flow's terminal voltage and current,
the machine per unit (900 MVA) meets the system's (100 MVA) through the current base. The
network is written here from ANDES's ``kundur.raw`` (pi lines, transformers, the loads as
constant impedances at the power-flow voltages, as ANDES converts them) and is algebraic,
as ANDES's is: this is a machine-level benchmark. mgsim's plant cannot hold the case (one DG
on every bus, an inverter needed, no transformers); its dynamic lines would add network modes
of hundreds of hertz and move these sub-hertz ones by far less than the tolerance.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from mgsim.physics.machine import MachineData, TwoAxis, to_common, to_machine

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]
BASELINE = Path(__file__).resolve().parent / "baselines" / "kundur_gencls_andes.csv"

LINES = (  # from, to, r, x, b [pu on 100 MVA]: kundur.raw's branch data
    (5, 6, 5.0e-3, 5.0e-2, 0.075), (5, 6, 5.01e-3, 5.001e-2, 0.075),
    (6, 7, 2.0e-3, 2.0e-2, 0.03), (6, 7, 2.01e-3, 2.001e-2, 0.03),
    (7, 8, 2.201e-2, 2.2001e-1, 0.33), (7, 8, 2.202e-2, 2.2002e-1, 0.33),
    (7, 8, 2.2e-2, 2.2e-1, 0.33), (8, 9, 2.0e-3, 2.0e-2, 0.03), (8, 9, 2.01e-3, 2.001e-2, 0.03),
    (9, 10, 5.0e-3, 5.0e-2, 0.075), (9, 10, 5.01e-3, 5.001e-2, 0.075),
)  # fmt: skip
TRANSFORMERS = ((1, 5), (2, 6), (3, 9), (4, 10))  # 0.001 + j0.012 pu, ratio 1
LOADS = {7: 11.59 - 0.735j, 8: 15.75 - 0.899j}  # [pu on 100 MVA]
H = (13.0, 13.0, 12.35, 12.35)  # kundur_gencls.dyr [s, machine base]
X_D_T, S_MACHINE, S_SYSTEM = 0.25, 900.0, 100.0  # ZSORCE [pu, machine base], [MVA]


def _baseline() -> tuple[CArray, CArray]:
    """ANDES's bus voltages (phasors) and eigenvalues."""
    lines = [ln for ln in BASELINE.read_text().splitlines()[1:] if not ln.startswith("#")]
    rows = [ln.split(",") for ln in lines]
    v = np.array([float(r[2]) * np.exp(1j * float(r[3])) for r in rows if r[0] == "bus"])
    mu = np.array([complex(float(r[2]), float(r[3])) for r in rows if r[0] == "eig"])
    return v, mu


def _network(v: CArray) -> CArray:
    """The bus admittance matrix [pu] with the loads as impedances at the voltages ``v``."""
    Y = np.zeros((10, 10), dtype=np.complex128)

    def branch(f: int, t: int, z: complex, b: float) -> None:
        f, t, y = f - 1, t - 1, 1 / z
        Y[f, f] += y + 0.5j * b
        Y[t, t] += y + 0.5j * b
        Y[f, t] -= y
        Y[t, f] -= y

    for f, t, r, x, b in LINES:
        branch(f, t, complex(r, x), b)
    for f, t in TRANSFORMERS:
        branch(f, t, 1e-3 + 1.2e-2j, 0.0)
    for bus, s in LOADS.items():
        Y[bus - 1, bus - 1] += np.conj(s) / abs(v[bus - 1]) ** 2
    return Y


def test_kundur_electromechanical_modes_match_andes() -> None:
    """The three swing modes (one inter-area near 0.46 Hz, two local near 0.87 and 0.90 Hz)
    within 1e-5 of ANDES's (measured 3.8e-7: ANDES's power flow is stored to its own
    tolerance, 1e-8), the two zero modes of a system without damping or governors
    (the angles' and speeds' common motion) near zero."""
    v, andes = _baseline()
    Y = _network(v)
    s = v * np.conj(Y @ v)  # the generators' output at buses 1-4 [pu, 100 MVA]
    share = S_SYSTEM / S_MACHINE  # machine currents: system pu times S_system / S_machine
    units, rest, drives = [], [], []
    for g in range(4):
        data = MachineData(
            H=H[g], D=0.0, r_a=0.0, x_l=0.1, x_d=X_D_T, x_q=X_D_T, x_d_t=X_D_T, x_q_t=X_D_T,
            x_d_st=0.2, x_q_st=0.2, T_d0_t=8.0, T_q0_t=0.8, T_d0_st=0.03, T_q0_st=0.05,
            omega_b=2 * math.pi * 60,
        )  # fmt: skip
        machine = TwoAxis(data)
        x0, v_f, tau_m = machine.steady(complex(v[g]), complex(np.conj(s[g] / v[g]) * share))
        units.append(machine)
        rest.append(x0)
        drives.append((np.array(v_f), np.array(tau_m)))
    Yg = Y.copy()
    for g in range(4):  # each E' behind x'_d (system base) as a Norton source
        Yg[g, g] += 1 / (1j * X_D_T * share)

    def rates(flat: Array) -> Array:
        X = flat.reshape(4, 4)
        e = np.array([complex(to_common(complex(x[1], x[0]), x[2])) for x in X])
        inject = np.zeros(10, dtype=np.complex128)
        inject[:4] = e / (1j * X_D_T * share)
        terminal = np.linalg.solve(Yg, inject)
        out = []
        for g, x in enumerate(X):
            vm = complex(to_machine(terminal[g], x[2]))
            out.append(units[g].rates(x, np.array(vm.real), np.array(vm.imag), *drives[g]))
        return np.concatenate(out)

    x0 = np.array(rest).ravel()
    assert np.max(np.abs(rates(x0))) < 1e-7  # at rest (to ANDES's power-flow tolerance)
    shaft = [4 * g + k for g in range(4) for k in (2, 3)]  # delta, omega (E' stays put)
    h = 1e-7
    J = np.zeros((8, 8))
    for c, j in enumerate(shaft):
        e = np.zeros(16)
        e[j] = h
        J[:, c] = ((rates(x0 + e) - rates(x0 - e)) / (2 * h))[shaft]
    ours = np.linalg.eigvals(J)
    swing = np.sort(ours[ours.imag > 1e-3].imag)
    want = np.sort(andes[andes.imag > 1e-3].imag)
    assert len(swing) == len(want) == 3
    assert np.max(np.abs(swing - want) / want) < 1e-5, (swing, want)
    # the two zero modes: a double zero (a Jordan block), which the differences' 1e-8 error
    # splits by its square root (measured +-2.7e-4; ANDES's +-6e-8)
    assert np.max(np.abs(ours[np.abs(ours.imag) <= 1e-3])) < 1e-3
    assert np.max(np.abs(ours[ours.imag > 1e-3].real)) < 1e-9  # undamped, as in ANDES's
    f = want / (2 * np.pi)
    assert 0.4 < f[0] < 0.5 < 0.8 < f[1] < f[2] < 1.0  # inter-area, then the two local


def test_kundur_modes_with_dynamic_lines_as_mgsim_writes_them() -> None:
    """The same system written as mgsim's plant writes a network: every line an RL branch
    with its current as a state, every bus with charging a capacitor node (the loads' G and B
    at theirs), each machine in current form (:class:`mgsim.physics.machine.TwoAxisCurrentForm`:
    its stator ``x'_d`` in series with its transformer, one branch behind ``e'``). Where it
    differs from ANDES's algebraic network: the swing frequencies move by 7e-7 at most, and the
    modes, undamped there (``D = 0``), get real parts of a few 1e-3 1/s of either sign
    (damping ratios within 1.1e-3 of zero: the stator's and lines' transients with the speed
    voltage); the network adds its own modes near 60 Hz and above, which the lines'
    resistance damps."""
    from mgsim.physics.machine import TwoAxisCurrentForm

    v_flow, andes = _baseline()
    Y = _network(v_flow)  # the loads' admittances at ANDES's power-flow voltages
    v = v_flow.copy()  # the load buses' voltages solved again in this network (1e-5 off)
    v[4:] = np.linalg.solve(Y[4:, 4:], -Y[4:, :4] @ v[:4])
    s = v * np.conj(Y @ v)
    share, w_b = S_SYSTEM / S_MACHINE, 2 * math.pi * 60
    nodes = list(range(4, 10))  # buses 5-10 (0-based), the ones with charging
    b_node = np.zeros(10)
    for f, t, _, _, b in LINES:
        b_node[f - 1] += b / 2
        b_node[t - 1] += b / 2
    g_node = np.zeros(10)
    for bus, load in LOADS.items():  # the loads at the power-flow voltage: G and B
        y = np.conj(load) / abs(v_flow[bus - 1]) ** 2
        g_node[bus - 1], b_node[bus - 1] = y.real, b_node[bus - 1] + y.imag
    branches = [(f - 1, t - 1, r, x) for f, t, r, x, _ in LINES]
    units, rest = [], []
    for g in range(4):
        data = MachineData(
            H=H[g], D=0.0, r_a=0.0, x_l=0.1, x_d=X_D_T, x_q=X_D_T, x_d_t=X_D_T, x_q_t=X_D_T,
            x_d_st=0.2, x_q_st=0.2, T_d0_t=8.0, T_q0_t=0.8, T_d0_st=0.03, T_q0_st=0.05,
            omega_b=w_b,
        )  # fmt: skip
        machine = TwoAxisCurrentForm(data)
        i_g = np.conj(s[g] / v[g])
        r0, v_f, tau_m = machine.steady(complex(v[g]), complex(i_g * share))
        units.append((machine, float(v_f), float(tau_m)))
        rest.append((r0, i_g))
    to_bus = [t - 1 for _, t in TRANSFORMERS]
    x_branch = X_D_T * share + 1.2e-2  # stator and transformer in series [pu, 100 MVA]

    def pack() -> Array:
        parts = [np.concatenate([r0, [i.real, i.imag]]) for r0, i in rest]
        for f, t, r, x in branches:
            i = (v[f] - v[t]) / complex(r, x)
            parts.append(np.array([i.real, i.imag]))
        parts.append(np.concatenate([[v[n].real, v[n].imag] for n in nodes]))
        return np.concatenate(parts)

    def rates(z: Array) -> Array:
        out = np.zeros_like(z)
        volt = np.zeros(10, dtype=np.complex128)
        base = 4 * 6 + 2 * len(branches)
        for k, n in enumerate(nodes):
            volt[n] = complex(z[base + 2 * k], z[base + 2 * k + 1])
        into = np.zeros(10, dtype=np.complex128)
        for g, (machine, v_f, tau_m) in enumerate(units):
            rotor, i = z[6 * g : 6 * g + 4], complex(z[6 * g + 4], z[6 * g + 5])
            d_rotor, e = machine.rates(rotor, i * share, v_f, tau_m)
            di = (e - volt[to_bus[g]] - complex(1e-3, x_branch) * i) * w_b / x_branch
            out[6 * g : 6 * g + 4] = d_rotor
            out[6 * g + 4], out[6 * g + 5] = di.real, di.imag
            into[to_bus[g]] += i
        for k, (f, t, r, x) in enumerate(branches):
            j = 24 + 2 * k
            i = complex(z[j], z[j + 1])
            di = (volt[f] - volt[t] - complex(r, x) * i) * w_b / x
            out[j], out[j + 1] = di.real, di.imag
            into[f] -= i
            into[t] += i
        for k, n in enumerate(nodes):
            dv = (into[n] - (g_node[n] + 1j * b_node[n]) * volt[n]) * w_b / b_node[n]
            out[base + 2 * k], out[base + 2 * k + 1] = dv.real, dv.imag
        return out

    z0 = pack()
    assert np.max(np.abs(rates(z0))) < 1e-9  # at rest
    h = 1e-7
    J = np.column_stack(
        [(rates(z0 + h * e) - rates(z0 - h * e)) / (2 * h) for e in np.eye(len(z0))]
    )
    ours = np.linalg.eigvals(J)
    swing = np.sort(ours[(ours.imag > 1.0) & (ours.imag < 10.0)].imag)
    want = np.sort(andes[andes.imag > 1e-3].imag)
    assert len(swing) == 3, ours
    assert np.max(np.abs(swing - want) / want) < 1e-5, (swing, want)  # measured 6.7e-7
    modes = ours[(ours.imag > 1.0) & (ours.imag < 10.0)]
    zeta = -modes.real / np.abs(modes)
    # ANDES's (algebraic network, D = 0): exactly 0; here -3.05e-3 (inter-area), +1.14e-3 and
    # +1.19e-3 1/s (local): damping ratios 1.05e-3, -2.1e-4, -2.1e-4
    assert np.max(np.abs(modes.real)) < 5e-3 and np.max(np.abs(zeta)) < 2e-3, modes
