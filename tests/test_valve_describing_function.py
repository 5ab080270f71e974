"""The three-stage valve: linearised and reduced, against the describing function of the full
non-linear model from simulation (seed Summary: ≈ 5th order, main spool an integrator in its
position loop). The describing function N(a, ω) = X_m1/U_1 is taken from IDAS simulations of
the full DAE (flapper-nozzle pilot, algebraic main-spool chamber pressures), not from the
linearisation."""

from __future__ import annotations

import numpy as np
import pytest

from hydrodesign.components.supply import PressureSource, Tank
from hydrodesign.components.valve import ThreeStageValve
from hydrodesign.core import System
from hydrodesign.core.frequency import bode, fourier_coefficient
from hydrodesign.core.linearise import linearise
from hydrodesign.core.reduce import modal_truncation
from hydrodesign.core.simulate import simulate, sine
from hydrodesign.core.trim import trim

# 0.01 % of full command. The pilot spool's 1 µm radial clearance (0.2 % of its stroke, seed
# p. 45) makes the pilot flow gain at null 44 % higher than outside it; at 1 % command the pilot
# spool leaves that region and the describing function drifts by several degrees (the port
# geometry is the relevant non-linearity, seed Section 2.2.5). Small amplitude means inside it.
AMPLITUDE = 1e-4


@pytest.fixture(scope="module")
def valve():
    s = System("valve_rig", [ThreeStageValve("v"), PressureSource("sup"), Tank("tank")])
    s.connect("sup.P", "v.P")
    s.connect("tank.T", "v.T")
    s.connect("v.A", "v.B")  # load ports short-circuited: zero load pressure
    dae = s.flatten()
    return dae, trim(dae, at={"v.u": 0.0})


def test_reduced_model_matches_describing_function_of_the_full_model(valve):
    dae, op = valve
    ss = linearise(dae, op, inputs=["v.u"], outputs=["v.x_m"])
    reduced = modal_truncation(ss, f_max_hz=2500.0)
    assert ss.nstates > 5 and reduced.nstates == 5  # pilot 4th order + main-spool integrator
    f90 = bode(reduced, "v.u", "v.x_m", np.logspace(0, 3.5, 2000)).crossing(
        -90.0, relative_to_dc=True)
    freqs = np.array([0.1, 0.3, 0.6, 1.0, 1.5, 2.0]) * f90
    red = bode(reduced, "v.u", "v.x_m", freqs)
    for k, f in enumerate(freqs):
        periods_settle, periods_measure = 8, 4
        t_end = (periods_settle + periods_measure) / f
        t = np.linspace(0.0, t_end, 40 * (periods_settle + periods_measure) + 1)
        res = simulate(dae, t, inputs={"v.u": sine(f, AMPLITUDE)}, x0=op, rtol=1e-9,
                       atol=1e-10)
        keep = t >= periods_settle / f - 1e-12
        x1 = fourier_coefficient(t[keep], res["v.x_m"][keep] - op.value("v.x_m"), f)
        u1 = fourier_coefficient(t[keep], res["v.u"][keep], f)
        df = x1 / u1
        gain_err_db = 20 * np.log10(abs(df) / abs(red.h[k]))
        phase_err = np.degrees(np.angle(df / red.h[k]))
        assert abs(gain_err_db) < 0.5, f"{f:.0f} Hz: gain error {gain_err_db:.2f} dB"
        assert abs(phase_err) < 3.0, f"{f:.0f} Hz: phase error {phase_err:.2f}°"
