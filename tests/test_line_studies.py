"""The transmission-line design studies (studies/line_design.py, dp_sensor_placement.py,
line_modes_needed.py) in quick mode, checked against facts from outside the code:

- (a) the first line mode lies between the open-end c/(4L) and the closed-end c/(2L) of the
  line, c = √(E/ρ) (valve nearly a flow source, chamber between closed and open, PHYSICS.md §4),
  and falls with the length;
- (b) at low frequency the line is a short capacitance and both ΔP transducers agree within
  0.5 dB; the valve-side response has an anti-resonance between the lossless driving-point
  zeros θ tan θ = V_l/V_c, f_a = θc/(2πL), of the two lines (from the four-pole,
  P_i/Q_i ∝ 1 + Z_cY_c tanh Γ, PHYSICS.md §4), below the first line mode;
- (c) the N the study reports meets 1 dB / 5° against ``line_exact.chamber_terminated`` (the
  exact four-pole, computed here directly) while N − 1 does not.
"""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrodesign.components import FlowSource, ModalLine
from hydrodesign.components.line_exact import chamber_terminated
from hydrodesign.core import System
from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.core.trim import trim
from hydrodesign.modelfile import load_model
from hydrodesign.study import check_result, load_study

RHO, E = 870.0, 1.4e9  # models/simona_actuator.toml [fluid]


def test_line_design_first_mode_between_quarter_and_half_wave(tmp_path):
    res = check_result(load_study("line_design").run(tmp_path, True), "line_design")
    rows = list(csv.DictReader(open(res["csv"][0], encoding="utf-8")))
    c = math.sqrt(E / RHO)
    assert len(rows) >= 3
    for r in rows:
        L, f1 = float(r["L_m"]), float(r["f1_modal_Hz"])
        assert c / (4 * L) < f1 < c / (2 * L), r
        assert c / (4 * L) < float(r["f1_lossless_Hz"]) < c / (2 * L), r
    f1s = [float(r["f1_modal_Hz"]) for r in sorted(rows, key=lambda r: float(r["L_m"]))]
    assert all(b < a for a, b in zip(f1s, f1s[1:], strict=False)), f1s


def _f_a(length: float, diameter: float, v_c: float) -> float:
    """First zero of the lossless driving-point impedance: θ tan θ = V_l/V_c."""
    v_l = math.pi * diameter**2 / 4 * length
    th = brentq(lambda t: t * math.tan(t) - v_l / v_c, 1e-9, math.pi / 2 - 1e-9)
    return th * math.sqrt(E / RHO) / (2 * math.pi * length)


def test_dp_sensor_placement_agrees_at_low_frequency(tmp_path):
    res = check_result(load_study("dp_sensor_placement").run(tmp_path, True),
                       "dp_sensor_placement")
    _, info = load_model(None)
    act = info.base.components["actuator"].values
    x = info.operating_point["actuator.x"]
    v1 = act["V_10"] + act["area_1"] * x
    v2 = act["V_20"] + act["area_2"] * (act["stroke"] - x)
    l1, l2 = (next(ln for ln in info.lines if ln.name == n) for n in ("line_1", "line_2"))
    fa1, fa2 = _f_a(l1.length, l1.inner_diameter, v1), _f_a(l2.length, l2.inner_diameter, v2)
    rows = list(csv.DictReader(open(res["csv"][0], encoding="utf-8")))
    f = np.array([float(r["f_Hz"]) for r in rows])
    dev = np.array([float(r["exact_valve_dB"]) - float(r["exact_chamber_dB"]) for r in rows])
    low = f <= fa1 / 5
    assert low.sum() > 10
    assert np.max(np.abs(dev[low])) < 0.5
    n = res["numbers"]
    assert fa1 < n["f_dip_valve_Hz"] < fa2
    assert n["f_dip_valve_Hz"] < n["f1_line_1_Hz"]


def _modal_error(line, v_c, modes, f):
    ml = ModalLine("line", modes=modes, **line.params())
    s = System("rig", [FlowSource("qa"), ml, FlowSource("qb")])
    s.connect("qa.P", "line.a")
    s.connect("qb.P", "line.b")
    dae = s.flatten()
    op = trim(dae, at={"qa.Q": 0.0, "line.V_c": v_c, "line.p_0": 1e7}, free=["qb.Q"])
    ss = linearise(dae, op, inputs=["qa.Q"], outputs=["line.p_chamber"])
    r = bode(ss, "qa.Q", "line.p_chamber", f_hz=f).h / chamber_terminated(
        line.geometry, 2j * np.pi * f, "dissipative", v_c)[0]
    return (np.max(np.abs(20 * np.log10(np.abs(r)))), np.max(np.abs(np.degrees(np.angle(r)))))


def test_line_modes_needed_is_the_smallest_meeting_the_accuracy(tmp_path):
    mod = load_study("line_modes_needed")
    res = check_result(mod.run(tmp_path, True), "line_modes_needed")
    n = res["numbers"]["N_needed_chamber_1000Hz"]
    assert n == int(n) and 2 <= n <= 10
    _, info = load_model(None)
    line = next(ln for ln in info.lines if ln.name == "line_1")
    act = info.base.components["actuator"].values
    v_c = act["V_10"] + act["area_1"] * info.operating_point["actuator.x"]
    f = np.geomspace(1.0, 1000.0, 7000)
    e_n = _modal_error(line, v_c, int(n), f)
    e_prev = _modal_error(line, v_c, int(n) - 1, f)
    assert e_n[0] <= 1.0 and e_n[1] <= 5.0, e_n
    assert e_prev[0] > 1.0 or e_prev[1] > 5.0, e_prev


@pytest.mark.parametrize("name", ["line_design", "dp_sensor_placement", "line_modes_needed"])
def test_line_studies_are_listed(name):
    from hydrodesign.study import list_studies

    assert name in [s.name for s in list_studies()]
