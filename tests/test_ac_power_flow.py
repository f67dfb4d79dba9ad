"""``secondary.power_flow.kind: ac``: the AC power flow of the secondary control.

References written here: the active power of each line from its end voltages,
``P_ft = V_f^2 g - V_f V_t (g cos d_ft + b sin d_ft)`` with ``g + j b = 1 / (r + j x)``
summed per bus (no bus admittance matrix); and, at the closed loop's operating point, the
DGs' generation ``3/2 v_o . i_a`` against their references.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray
from support import bundled

from mgsim.assembly import build_model
from mgsim.engine.steady import SteadyStateError, steady_state
from mgsim.secondary.ac_power_flow import PowerFlowError, ac_power_flow
from mgsim.secondary.power_flow import dc_power_flow

Array = NDArray[np.float64]

FROM = np.array([0, 1, 2, 3, 0, 1], dtype=np.intp)
TO = np.array([1, 2, 3, 4, 4, 3], dtype=np.intp)
R = np.array([0.05, 0.08, 0.03, 0.06, 0.04, 0.07])
X = np.array([0.12, 0.20, 0.09, 0.15, 0.10, 0.18])


def line_injections(v: Array, d: Array) -> Array:
    """Active power injected at each bus [pu], summed line by line."""
    out = np.zeros(len(v))
    for f, t, r, x in zip(FROM, TO, R, X, strict=True):
        y = 1 / (r + 1j * x)
        g, b = y.real, -y.imag  # y = g - j b with b > 0 for an inductive line
        for a, c in ((f, t), (t, f)):
            dd = d[a] - d[c]
            out[a] += v[a] ** 2 * g - v[a] * v[c] * (g * np.cos(dd) - b * np.sin(dd))
    return out


def test_the_angles_give_the_injections_line_by_line() -> None:
    v = np.array([1.0, 1.02, 0.98, 1.01, 0.99])
    p = np.array([0.0, -0.8, 0.5, -0.6, 0.4])  # bus 0 the slack
    d = ac_power_flow(p, FROM, TO, R, X, 0, v)
    assert d[0] == 0.0
    got = line_injections(v, d)
    assert np.max(np.abs(got[1:] - p[1:])) < 1e-11
    losses = got.sum()
    assert losses > 0  # the slack covers the losses: its injection is the rest plus them
    dc = dc_power_flow(p, FROM, TO, X / (R**2 + X**2), 0, v_mag=v)
    assert 1e-4 < np.max(np.abs(d - dc)) < 0.05  # the DC flow is the first approximation


def test_small_lossless_flows_approach_the_dc_flow() -> None:
    v = np.ones(5)
    p = 1e-3 * np.array([0.0, -0.8, 0.5, -0.6, 0.4])
    tiny = np.full(6, 1e-9)
    d = ac_power_flow(p, FROM, TO, tiny, X, 0, v)
    dc = dc_power_flow(p, FROM, TO, 1 / X, 0, v_mag=v)
    assert np.max(np.abs(d - dc)) < 1e-6 * np.max(np.abs(dc))  # the sines' cubic term


def test_more_than_the_lines_carry_is_reported() -> None:
    p = np.array([0.0, -20.0, 5.0, -6.0, 4.0])
    with pytest.raises(PowerFlowError, match="did not converge") as info:
        ac_power_flow(p, FROM, TO, R, X, 0, np.ones(5))
    assert isinstance(info.value, SteadyStateError)  # mgsim run: located, exit 2 (below)


@pytest.mark.parametrize("name", ["three_dg.yaml", "three_dg_pi.yaml", "six_dg_inverter.yaml"])
def test_every_dg_but_the_slack_delivers_its_reference(name: str) -> None:
    """At the closed loop's operating point with the AC references every DG but the slack
    generates its ``P_G*`` (to the operating point's own round-off); with the DC flow they
    miss it by what the linearization leaves out."""
    misses = {}
    for kind in ("dc", "ac"):
        model = build_model(bundled(name, f"secondary.power_flow.kind={kind}"))
        X0 = steady_state(model)
        pl = model.plant
        lay = pl.layout
        v = X0[lay["v_od"]] + 1j * X0[lay["v_oq"]]
        i = X0[lay["i_ad"]] + 1j * X0[lay["i_aq"]]
        p_gen = 1.5 * (v * np.conj(i)).real / pl.pu.s_base
        update = model.updates[0]
        slack = (
            model.plant.topology.dg_ids.index(model.scenario.secondary.slack)
            if (model.scenario.secondary.slack != "auto")
            else int(np.argmax([dg.P_max for dg in model.scenario.dgs]))
        )
        keep = np.arange(pl.n) != slack
        misses[kind] = float(np.max(np.abs(p_gen[keep] - update.P_ref[keep])))
    assert misses["ac"] < 1e-8, misses  # measured 2.7e-10 / 2.7e-13 / 1.3e-9
    assert misses["dc"] > 1e3 * misses["ac"], misses  # measured 5.1e-6 / 5.1e-6 / 1.5e-5


def test_mgsim_run_reports_a_power_flow_that_does_not_converge_where_it_is_asked(
    tmp_path: Path,
) -> None:
    """Lines far too weak for the dispatch: one located line at ``power_flow.kind``, exit 2,
    no file (with a genset at B3, whose bus the flow makes a PV bus)."""
    from genset_reference import genset_text
    from typer.testing import CliRunner

    from mgsim.cli import app

    text = genset_text(0.01).replace("P_max: 0.3", "P_max: 3.0")
    for weak in (
        "r: 0.151 ohm, L: 0.42 mH",
        "r: 0.152 ohm, L: 0.41 mH",
        "r: 0.154 ohm, L: 0.414 mH",
    ):
        text = text.replace(weak, "r: 5 ohm, L: 60 mH")
    text = text.replace("{P: 0.51, Q: 0.1}", "{P: 1.9}").replace("{P: 0.30, Q: 0.05}", "{P: 0.01}")
    path = tmp_path / "weak.yaml"
    path.write_text(text)
    out = CliRunner().invoke(app, ["run", str(path), "-o", str(tmp_path / "o"), "--no-plots"])
    assert out.exit_code == 2, out.output
    assert "Traceback" not in out.output
    line = out.stderr.strip()
    assert line.startswith(f"{path}:") and "secondary.power_flow.kind:" in line, line
    assert "did not converge" in line and len(out.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o" / "g3.h5").exists()
