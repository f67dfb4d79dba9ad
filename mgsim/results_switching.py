"""``/switching`` of the results file: the bridge settings, over-modulation and the waveform
windows of a switch-level run (:class:`mgsim.switching_report.SwitchingReport`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from mgsim.switching_report import DISTORTION_SIGNALS, WAVEFORM_SIGNALS

if TYPE_CHECKING:
    from mgsim.results import Results
    from mgsim.results_file import ScaleWriter


def write_switching(w: ScaleWriter, f: Any, res: Results) -> None:
    """``/switching`` (nothing for an averaged run): attributes ``carriers_per_sample``,
    ``T_c`` [s], ``V_dc`` [V], ``modulation``, ``angle``, ``start``, ``period_samples``,
    ``start_distance_pu`` and ``repeat_error_pu`` (nan where not measured), the bases
    ``i_base_A``, ``v_base_V`` and ``f_nominal_Hz``;
    ``overmodulation`` (time, dg) at the stored samples and ``overmodulated_share`` (dg)
    over every carrier period; one group ``window_<i>`` per waveform window."""
    rep = res.switching
    if rep is None:
        return
    g = f.require_group("switching")
    for key, value in (("carriers_per_sample", rep.carriers), ("T_c", rep.T_c),
                       ("V_dc", rep.V_dc), ("modulation", rep.modulation),
                       ("angle", rep.angle), ("start", rep.start),
                       ("period_samples", rep.period), ("start_distance_pu", rep.start_distance),
                       ("repeat_error_pu", rep.repeat_error)):  # fmt: skip
        g.attrs[key] = value
    pu = res.model.plant.pu
    g.attrs["i_base_A"], g.attrs["v_base_V"] = pu.i_base, pu.v_base
    g.attrs["f_nominal_Hz"] = res.model.scenario.base.f_nominal
    topo = res.model.plant.topology
    w.scale("switching", "time", res.time, "s")
    w.scale("switching", "dg", list(topo.dg_ids))
    w.data("switching", "overmodulation", rep.overmodulation[res.sample], ("time", "dg"), "1")
    w.data("switching", "overmodulated_share", rep.overmodulated_share(), ("dg",), "1")
    names = {"dg": topo.dg_ids, "bus": topo.bus_ids, "line": topo.line_ids}
    for i, wave in enumerate(rep.waveforms):
        group = f"switching/window_{i}"
        f.require_group(group).attrs.update({"start": wave.start, "end": wave.end})
        w.scale(group, "t", wave.time, "s")
        w.scale(group, "phase", ["a", "b", "c"])
        for kind, ids in names.items():
            w.scale(group, kind, list(ids))
        for name, (kind, unit, meaning) in WAVEFORM_SIGNALS.items():
            w.data(group, name, wave.signals[name], ("t", kind, "phase"), unit)
            f[f"{group}/{name}"].attrs["description"] = meaning
        for name in DISTORTION_SIGNALS:
            kind, unit, _ = WAVEFORM_SIGNALS[name]
            w.data(group, f"thd_{name}", wave.thd[name], (kind,), "1")
            w.data(group, f"ripple_{name}", wave.ripple[name], (kind,), unit)
