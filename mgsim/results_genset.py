"""``/genset`` of the results file: each genset's rotor speed and angle, its mechanical and
electrical power and its field voltage at the stored samples (nothing without a genset)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from mgsim.model.gensets import PREFIX
from mgsim.physics.power import magnitude

if TYPE_CHECKING:
    from mgsim.assembly import Model
    from mgsim.results import Results
    from mgsim.results_file import ScaleWriter

Array = NDArray[np.float64]

SIGNALS = {
    "omega": ("pu", "rotor speed (1 pu: the nominal frequency)"),
    "f_rotor": ("Hz", "rotor speed as an electrical frequency, omega f_nominal"),
    "delta": ("rad", "rotor angle: the q axis against the common frame's d axis"),
    "p_m": ("pu", "mechanical power tau_m omega, pu of the scenario base s_base"),
    "p_e": ("pu", "electrical power at the terminal, pu of the scenario base s_base"),
    "v_f": ("pu", "field voltage, pu of the machine base"),
}
"""The datasets of ``/genset`` (time, genset): unit and meaning."""


def genset_signals(res: Results) -> dict[str, Array]:
    """The :data:`SIGNALS` of every genset at the stored samples, ``(time, genset)``."""
    model = res.model
    rotors = model.plant.gensets
    assert rotors is not None
    f_n = model.scenario.base.f_nominal
    s_base = model.plant.pu.s_base
    bus_v, p_g = res.bus_v_dq, res.dg_p  # pu; a DG's bus has its index
    out: dict[str, list[Array]] = {name: [] for name in SIGNALS}
    for g, (unit, idx) in enumerate(zip(rotors.units, rotors.indices(model.plant.layout),
                                        strict=True)):  # fmt: skip
        xg = res.x[:, idx]
        omega, delta = xg[:, unit.states.index("omega")], xg[:, unit.states.index("delta")]
        k = int(rotors.at[g])
        V_t = magnitude(bus_v[:, k, 0], bus_v[:, k, 1])
        drive = np.array([unit.drive(row, float(vt)) for row, vt in zip(xg, V_t, strict=True)])
        share = float(rotors.s_rated[g]) / s_base
        out["omega"].append(omega)
        out["f_rotor"].append(omega * f_n)
        out["delta"].append(delta)
        out["p_m"].append(drive[:, 0] * omega * share)
        out["v_f"].append(drive[:, 1])
        out["p_e"].append(p_g[:, k])
    return {name: np.stack(cols, axis=1) for name, cols in out.items()}


def write_gensets(w: ScaleWriter, f: Any, res: Results) -> None:
    """``/genset`` of a run held in memory (nothing without a genset):
    :func:`write_genset_signals` of :func:`genset_signals`."""
    if res.model.plant.gensets is not None:
        write_genset_signals(w, f, res.model, res.time, genset_signals(res))


def write_genset_signals(
    w: ScaleWriter, f: Any, model: Model, time: Array, signals: dict[str, Array]
) -> None:
    """``/genset``: the :data:`SIGNALS` ``(time, genset)`` at the stored times ``time`` [s],
    each with its ``description``; attributes ``S_rated_VA`` per genset and the state names
    ``states`` (the plant layout's ``gen_*`` blocks). A streamed run gathers ``signals``
    chunk by chunk (:class:`mgsim.stream.sink.StreamSink`)."""
    rotors = model.plant.gensets
    assert rotors is not None
    g = f.require_group("genset")
    g.attrs["S_rated_VA"] = np.asarray(rotors.s_rated)
    g.attrs["states"] = [PREFIX + s for s in rotors.names()]
    w.scale("genset", "time", time, "s")
    w.scale("genset", "genset", list(rotors.ids))
    for name, values in signals.items():
        unit, meaning = SIGNALS[name]
        w.data("genset", name, values, ("time", "genset"), unit)
        f[f"genset/{name}"].attrs["description"] = meaning
