"""Small-signal analysis of the closed loop: modes, continuous equivalents, participation.

The closed loop of a scenario (plant (1)-(6) + loads + primary control law) is, between two
breakpoints, the affine map ``X_{k+1} = Phi X_k + c`` (sampled control, ZOH) or the LTI system
``dX/dt = G X + g`` (``simulation.control: continuous``). Its modes are the eigenvalues of
``Phi`` (``lambda``) or ``G`` (``s``), on the per-unit scaled state so that eigenvectors and
participation factors compare states of different units. Constant-power loads are linearized
at the operating point (the fixed point for the loads and references at the chosen time).

For a sampled loop each ``lambda`` has the continuous equivalent ``s = ln(lambda) / T_s``
(principal branch: ``|Im s| <= pi / T_s``, a negative real ``lambda`` sits at the Nyquist
frequency). Frequency ``|Im s| / 2 pi`` [Hz], damping ratio ``zeta = -Re s / |s|``.
Participation factor of state ``i`` in mode ``k``: ``|l_ik r_ik|`` normalized over ``i``
(left and right eigenvectors with ``l_k^T r_k = 1``).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from mgsim.analysis.modes import Mode, Spectrum
from mgsim.assembly import Model
from mgsim.engine.closed_loop import with_identity
from mgsim.engine.continuous import scaled_generator
from mgsim.engine.linear import scaled_map
from mgsim.model.gensets import PREFIX
from mgsim.physics.network_genset import REFERENCES

__all__ = [
    "Mode",
    "Spectrum",
    "closed_loop_matrix",
    "format_rows",
    "mode_table",
    "modes_of",
    "participation",
    "spectrum",
]

Array = NDArray[np.float64]
CArray = NDArray[np.complex128]


def _operating_map(model: Model, k: int) -> Array:
    """``Phi~`` (scaled) at sample ``k``; constant-power loads linearized at the fixed point,
    gensets at the initial operating point (:func:`mgsim.engine.genset_field.linearized`).

    Raises
    ------
    ValueError
        For a model with gensets at ``k > 0``.
    """
    ref = model.references(np.array([k]))[0]
    if model.plant.gensets is not None:
        if k != 0:
            raise ValueError(
                "with a genset the machines are linearized at the initial operating point "
                "only: use --at 0"
            )
        from mgsim.engine.steady import steady_state

        return _linearized_map(model, k, steady_state(model))
    if not model.loads.nonlinear:
        return scaled_map(model, k, ref)
    from mgsim.engine.steady import linearized_step

    p, q = model.loads.powers(np.array([k]))
    X = np.zeros(model.size)
    X[model.plant.layout.span("v_od", "v_oq")] = ref  # the linearization starts at v*
    delta = np.zeros((model.size + 1, model.size + 1))
    for _ in range(30):  # Newton on the fixed point, loads linearized at the iterate
        X_new, delta = linearized_step(model, X, ref, p[0], q[0])
        done = bool(np.max(np.abs(X_new - X) / model.scale) < 1e-12)
        X = X_new
        if done:
            break
    return with_identity(delta)


def closed_loop_matrix(model: Model, time: float = 0.0) -> Array:
    """The scaled closed-loop matrix at ``time`` [s]: ``Phi`` (sampled) or ``G`` (continuous),
    shape ``(N, N)`` with ``N = nx + nz``."""
    k = int(np.clip(round(time / model.T_s), 0, max(model.n_samples - 1, 0)))
    model = model.at(k)  # the network in effect then (lines out after a trip)
    if model.scenario.simulation.control == "continuous":
        if model.loads.nonlinear:
            raise ValueError("continuous control is not available with constant-power loads")
        G = scaled_generator(model, k, model.references(np.array([k]))[0])
        return G[:-1, :-1]
    return _operating_map(model, k)[:-1, :-1]


def participation(left: CArray, right: CArray) -> Array:
    """Participation factors ``|l_ik r_ik|``, each column (mode) normalized to sum 1."""
    p = np.abs(left.conj() * right)
    out: Array = p / np.maximum(p.sum(axis=0, keepdims=True), 1e-300)
    return out


def modes_of(
    matrix: Array, T_s: float, names: list[str], continuous: bool, time: float = 0.0, top: int = 3
) -> Spectrum:
    """Eigen-decompose a closed-loop matrix into a :class:`Spectrum`.

    Parameters
    ----------
    matrix
        ``Phi`` [-] or ``G`` [1/s], ``(N, N)``.
    T_s
        Sample time [s].
    names
        State names (``StateLayout.names()``), length ``N``.
    continuous
        Whether ``matrix`` is the generator ``G``.
    time
        Operating-point time, for the record [s].
    top
        How many participating states to keep per mode.
    """
    import scipy.linalg  # here: a run's check after it needs only eigvals (start-up)

    w, vl, vr = scipy.linalg.eig(matrix, left=True, right=True)
    P = participation(vl, vr)
    if continuous:
        s = w.astype(np.complex128)
        lam = np.exp(s * T_s)
    else:
        lam = w.astype(np.complex128)
        with np.errstate(divide="ignore"):
            s = np.log(lam) / T_s
    modes = []
    for k in range(len(w)):
        order = np.argsort(-P[:, k])[:top]
        parts = tuple((names[i], float(P[i, k])) for i in order)
        modes.append(Mode(complex(lam[k]), complex(s[k]), parts))
    modes.sort(key=lambda m: (-m.s.real, -m.s.imag))
    return Spectrum(tuple(modes), T_s, "continuous" if continuous else "sampled", time)


def spectrum(model: Model, time: float = 0.0, top: int = 3) -> Spectrum:
    """Modes of a model's closed loop at the operating point of ``time`` [s]: all of them
    (dense decomposition), or the slowest of a sparse model's (ARPACK on the map as an
    operator)."""
    if model.plant.sparse:
        from mgsim.analysis.sparse_eigen import sparse_spectrum

        return sparse_spectrum(model, time, top=top)
    cont = model.scenario.simulation.control == "continuous"
    matrix, names = closed_loop_matrix(model, time), model.layout.names()
    if model.plant.gensets is not None:
        matrix, names = _without_references(model, matrix)
    return modes_of(matrix, model.T_s, names, cont, time, top)


def _without_references(model: Model, matrix: Array) -> tuple[Array, list[str]]:
    """A scaled closed-loop matrix and the state names without the gensets' reference
    states (constants, not modes: an eigenvalue 1 each)."""
    rotors, names = model.plant.gensets, model.layout.names()
    assert rotors is not None
    fixed = {model.layout.index(PREFIX + r, d) for r in REFERENCES for d in rotors.ids}
    keep = np.array([i for i in range(len(names)) if i not in fixed], dtype=np.intp)
    return matrix[np.ix_(keep, keep)], [names[i] for i in keep]


def linearized_matrix(model: Model, k: int, X: Array) -> tuple[Array, list[str]]:
    """The scaled one-sample map at sample ``k`` of a model with gensets linearized at the
    closed-loop state ``X`` [SI] (:func:`mgsim.engine.genset_field.linearized`), without the
    reference states, and the state names."""
    return _without_references(model, _linearized_map(model, k, X)[:-1, :-1])


def _linearized_map(model: Model, k: int, X: Array) -> Array:
    """``Phi~`` (scaled) at sample ``k`` of a model with gensets linearized at ``X`` [SI]."""
    from mgsim.engine.genset_field import linearized

    return scaled_map(linearized(model, X), k, model.references(np.array([k]))[0])


def mode_table(spec: Spectrum, limit: int | None = 12) -> list[list[str]]:
    """Rows for printing: one per mode (a complex pair once, ``+-`` in the frequency column),
    slowest first; ``limit`` rows at most (None: all). First row is the header."""
    rows = [["#", "|lambda|", "Re s [1/s]", "f [Hz]", "zeta", "participating states"]]
    shown = 0
    for m in spec.modes:
        if m.s.imag < 0 and abs(m.s.imag) * spec.T_s < np.pi * (1 - 1e-12):
            continue  # the conjugate of a shown mode
        if limit is not None and shown >= limit:
            break
        shown += 1
        pair = "+-" if m.s.imag > 0 and abs(m.s.imag) * spec.T_s < np.pi * (1 - 1e-12) else ""
        states = ", ".join(f"{n} {share:.2f}" for n, share in m.participation)
        rows.append(
            [
                str(shown),
                f"{abs(m.lam):.8f}",
                f"{m.s.real:.5g}",
                f"{pair}{m.frequency_hz:.4g}",
                f"{m.damping:.3f}",
                states,
            ]
        )
    return rows


def format_rows(rows: list[list[str]]) -> str:
    """Plain-text table with aligned columns."""
    widths = [max(len(r[c]) for r in rows) for c in range(len(rows[0]))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(r, widths, strict=True)) for r in rows]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(line.rstrip() for line in lines)
