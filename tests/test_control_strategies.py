"""Control strategies (PHYSICS.md §6): velocity feedforward at low frequency, velocity estimation
from x and ΔP, robust (LMI) state feedback over the stroke."""

from __future__ import annotations

import numpy as np
import pytest

from hydrodesign.control.dp_loop import critical_gain, proportional
from hydrodesign.control.estimation import estimate, filtered_differentiator, velocity_observer
from hydrodesign.control.loops import is_stable
from hydrodesign.control.plant import plant_cases, stroke_positions
from hydrodesign.control.strategies import (
    cascade,
    closed_loop_matrix,
    design_model,
    lmi_gains,
    lqr_gains,
    state_feedback,
    track,
    velocity_gain,
)
from hydrodesign.control.task import Sine
from hydrodesign.modelfile import load_model

MID = 0.575


@pytest.fixture(scope="module")
def plant():
    system, info = load_model("models/simona_reduced.toml")
    dae = info.dae
    case = plant_cases(dae, [MID])[0]
    return system, dae, case


def _cascade(case, dae, feedforward: bool):
    w0 = 2 * np.pi * 2.0
    return cascade(proportional(0.4 * critical_gain(case)), dae.parameter_value("actuator.M"),
                   dae.parameter_value("actuator.area_1"), velocity_gain(case), w0 ** 2,
                   1.4 * w0, feedforward=feedforward)


def test_velocity_feedforward_cuts_low_frequency_error(plant):
    """Seed finding (PHYSICS.md §6): velocity feedforward is essential at low frequency; the
    non-linear tracking error at 0.1 and 1 Hz drops at least threefold."""
    system, dae, case = plant
    for f in (0.1, 1.0):
        t = np.linspace(0.0, 1.0 / f + 0.3, 1501)
        err = {ff: track(system, _cascade(case, dae, ff), case, Sine(f, 0.05), t)["rms_error"]
               for ff in (True, False)}
        assert err[True] * 3.0 < err[False], (f, err)


def test_observer_beats_filtered_differentiation_at_equal_delay(plant):
    """On noisy x and ΔP from a non-linear simulation, the observer (which uses M ẍ = AΔP − bẋ)
    has a lower velocity error than filtered differentiation with the same poles (same noise
    path x → v̂, same delay)."""
    system, dae, case = plant
    t = np.linspace(0.0, 1.5, 3001)
    res = track(system, _cascade(case, dae, True), case, Sine(2.0, 0.02), t)["result"]
    x, v, dp = res["actuator.x"], res["actuator.v"], res["actuator.dp"]
    rng = np.random.default_rng(1)
    xn = x + 20e-6 * rng.standard_normal(t.size)       # 20 µm position noise
    dpn = dp + 0.5e5 * rng.standard_normal(t.size)     # 0.5 bar ΔP noise
    M, A, b = (dae.parameter_value(n) for n in ("actuator.M", "actuator.area_1", "actuator.b"))
    we = 2 * np.pi * 30.0
    keep = t > 0.3
    e_fd = estimate(filtered_differentiator(we), t, xn, dpn) - v
    e_ob = estimate(velocity_observer(M, A, b, we), t, xn, dpn) - v
    rms = {k: float(np.sqrt(np.mean(e[keep] ** 2))) for k, e in (("fd", e_fd), ("ob", e_ob))}
    assert rms["ob"] < 0.7 * rms["fd"], rms


def test_lmi_state_feedback_stabilises_every_position(plant):
    """LMI gains from design models across the stroke and ±30 % load stabilise the full linear
    plant (valve dynamics included) at every position of the stroke."""
    system, dae, _ = plant
    pos = stroke_positions(dae, 5)
    design = plant_cases(dae, pos, masses=[700.0, 1300.0])
    k = lmi_gains([design_model(c) for c in design])
    check = plant_cases(dae, stroke_positions(dae, 9, margin=0.03))
    g_v = velocity_gain(check[4])
    st = state_feedback(k, g_v, "lmi")
    assert all(is_stable(closed_loop_matrix(st, c)) for c in check)
    # the same machinery with LQR gains at mid-stroke gives a controller too (it need not be
    # robust; its stability over the stroke is reported, not required)
    k_lqr = lqr_gains(*design_model(check[4]))
    assert np.all(np.isfinite(k_lqr))
