"""The model's describing function from its periodic steady state (identification.periodic):
against the closed-form describing function of a saturation followed by a lag; against the
linearised FRF of example_c's nominal model in a position loop beyond its margin at rest
(the orbit is found all the same) and of the embedded default model, an index-1 DAE; a
point without an orbit is counted as failed; and the orbit's parameter sensitivities of that
DAE against difference quotients."""

from __future__ import annotations

import math
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.core.system import Dae, Signal
from hydrodesign.core.trim import trim
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.identification.periodic import PeriodicResponse, run_describing_function
from hydrodesign.identification.rig import closed_loop, loop_rest, stepped_sine_run
from hydrodesign.identification.rig_model import model_from_campaign
from hydrodesign.identification.sidf import describing_function_saturation
from hydrodesign.modelfile import loads_model

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
needs_data = pytest.mark.skipif(not (DATA / "example_c").is_dir(),
                                reason=f"shared campaigns not found at {DATA}")


def _saturation_lag(limit: float, w_c: float) -> Dae:
    """ẋ = ω_c (sat(u) − x), y = x: a hard saturation at ±``limit`` before a first-order lag."""
    x, u, p, t = ca.SX.sym("x"), ca.SX.sym("u"), ca.SX.sym("w_c"), ca.SX.sym("t")
    sat = ca.fmin(ca.fmax(u, -limit), limit)
    return Dae(name="sat_lag", x=x, z=ca.SX(0, 1), u=u, p=p, t=t, f=p * (sat - x),
               g=ca.SX(0, 1), h=x, states=[Signal("lag.x", "1", "lag output")],
               algebraics=[], inputs=[Signal("lag.u", "1", "input")],
               outputs=[Signal("lag.y", "1", "output")],
               parameters=[Signal("lag.w_c", "1/s", "corner frequency")],
               p_values=np.array([w_c]))


@pytest.mark.parametrize("amplitude", [0.5, 2.0, 5.0])
def test_orbit_of_a_saturation_before_a_lag_has_the_closed_form_df(amplitude):
    """A static non-linearity followed by a linear lag passes each harmonic of its output on
    by the lag's FRF, so the describing function from u to y is N_sat(a)·ω_c/(jω + ω_c)
    exactly, N_sat of Gelb & Vander Velde (1968) in closed form: the orbit's first harmonics
    within 0.1 %, at and away from the corner. Below the limit the output is a pure sine
    (distortion ~ 0), above it the third harmonic shows."""
    limit, w_c = 1.0, 2 * math.pi * 5.0
    resp = PeriodicResponse(_saturation_lag(limit, w_c), "lag.u", ["lag.y"])
    for f in (1.0, 5.0, 40.0):
        orb = resp.orbit(f, amplitude, 0.0, resp.linear_guess(np.zeros(1), f, amplitude))
        assert orb.converged, orb
        u_k, y_k = resp.harmonics(orb, f, amplitude, 0.0, 5)
        ref = (describing_function_saturation(amplitude, limit)
               * w_c / (1j * 2 * math.pi * f + w_c))
        assert abs(y_k["lag.y"][0] / u_k[0] / ref - 1.0) < 1e-3, (f, amplitude)
        assert abs(abs(u_k[0]) - amplitude) < 1e-9 * amplitude
        dist = abs(y_k["lag.y"][2]) / abs(y_k["lag.y"][0])
        assert (dist < 1e-6) if amplitude < limit else (dist > 1e-3)


@needs_data
def test_periodic_df_of_a_loop_unstable_at_rest_is_the_linearised_frf():
    """example_c's nominal model in a position loop of kp = 3 1/m is unstable at rest (its
    11 Hz mode has a negative damping ratio; at the campaign's 2 1/m it is just stable, ζ ≈
    0.0006: the valve at null damps the resonance little); at a small excitation the
    periodic orbit still exists and is found by Newton, and its describing function Y₁/U₁
    (U the valve command the loop makes) is the open-loop plant's linearised FRF (CasADi
    Jacobians, python-control) within 0.05 dB and 0.3°, at and around that mode."""
    camp = read_campaign(DATA / "example_c")
    _, info = loads_model(model_from_campaign(camp), "nominal")
    dae = info.dae
    freqs = [2.0, 8.0, 11.0, 15.0, 20.0]
    run = stepped_sine_run("small", "actuator", freqs, 1e-4, ["x_p", "dp"],
                           piston_position=0.575, kp=3.0)
    cl = closed_loop(dae, 3.0)
    rest = loop_rest(dae, cl, run)
    ss_cl = linearise(cl, rest, inputs=["rig.r"], outputs=["actuator.x"])
    assert np.max(np.linalg.eigvals(np.asarray(ss_cl.A)).real) > 0.0
    table, orbits = run_describing_function(dae, run, 2000.0, ["x_p", "dp"])
    assert all(o.converged for o in orbits)
    op = trim(dae, at={"actuator.x": 0.575, "actuator.F_ext": 0.0}, free=["valve.u"])
    ss = linearise(dae, op, inputs=["valve.u"], outputs=["actuator.x", "actuator.dp"])
    for out, name in (("x_p", "actuator.x"), ("dp", "actuator.dp")):
        ref = bode(ss, "valve.u", name, np.array(freqs)).h
        got = np.array([p.gain for p in table.select(output=out)])
        ratio = got / ref
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.05, (out, ratio)
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 0.3, (out, ratio)


def test_periodic_df_of_an_index1_dae_is_its_linearised_frf():
    """The embedded default model is an index-1 DAE (its algebraic variables follow the
    states; IDAS with a consistent start): in a position loop at a small excitation its
    periodic describing function from the valve command is the linearised FRF with the
    algebraic variables eliminated, within 0.05 dB and 0.3°."""
    from hydrodesign.modelfile import load_model

    _, info = load_model(None)
    dae = info.dae
    assert dae.z.numel() > 0
    x0 = 0.5 * dae.parameter_value("actuator.stroke")
    freqs = [2.0, 10.0, 30.0]
    run = stepped_sine_run("small", "actuator", freqs, 1e-4, ["x_p", "dp"],
                           piston_position=x0, kp=2.0)
    table, orbits = run_describing_function(dae, run, 2000.0, ["x_p", "dp"])
    assert all(o.converged for o in orbits)
    op = trim(dae, at={"actuator.x": x0}, free=["valve.u"])
    ss = linearise(dae, op, inputs=["valve.u"], outputs=["actuator.x", "actuator.dp"])
    for out, name in (("x_p", "actuator.x"), ("dp", "actuator.dp")):
        ratio = (np.array([p.gain for p in table.select(output=out)])
                 / bode(ss, "valve.u", name, np.array(freqs)).h)
        assert np.max(np.abs(20 * np.log10(np.abs(ratio)))) < 0.05, (out, ratio)
        assert np.max(np.abs(np.degrees(np.angle(ratio)))) < 0.3, (out, ratio)


def test_a_point_without_an_orbit_is_counted_as_failed(monkeypatch):
    """A point whose orbit is not reached (here: a tolerance no residual meets) gives a NaN
    describing function, which ``frf_check`` counts as ``failed`` instead of checking or
    dropping it."""
    import hydrodesign.identification.periodic as periodic
    from hydrodesign.identification.validate import frf_check

    dae = _saturation_lag(1.0, 2 * math.pi * 5.0)
    run = stepped_sine_run("sat", "valve", [1.0, 5.0], 2.0, ["x_m"])
    cols = {"u": "lag.u", "x_m": "lag.y"}
    good, _ = run_describing_function(dae, run, 2000.0, ["x_m"], columns=cols)
    assert frf_check(good, good)["x_m"]["points"] == 2
    monkeypatch.setattr(periodic, "ORBIT_TOL", 0.0)
    monkeypatch.setattr(periodic, "ORBIT_MAX_ITER", 2)
    bad, orbits = run_describing_function(dae, run, 2000.0, ["x_m"], columns=cols)
    assert not any(o.converged for o in orbits)
    assert all(math.isnan(p.gain.real) for p in bad.rows)
    row = frf_check(good, bad)["x_m"]
    assert row["failed"] == 2 and row["points"] == 0


def test_orbit_sensitivities_of_an_index1_dae_are_the_difference_quotients():
    """∂log G/∂θ of the periodic describing function (variational equations of the orbit
    with the algebraic sensitivities, the orbit's start moving with θ) of the embedded
    default model, an index-1 DAE, in a position loop at 10 Hz: against central difference
    quotients of the gains (h = 1e-3 of b and E; measured within 5e-5 of derivatives of
    order 0.1 and 3)."""
    from hydrodesign.identification.periodic import run_gain_sensitivities
    from hydrodesign.modelfile import load_model

    _, info = load_model(None)
    dae = info.dae
    assert dae.z.numel() > 0
    run = stepped_sine_run("small", "actuator", [10.0], 1e-3, ["x_p", "dp"],
                           piston_position=0.5 * dae.parameter_value("actuator.stroke"),
                           kp=2.0)
    names = ["actuator.b", "actuator.E"]
    values = [dae.parameter_value(n) for n in names]
    base = run_gain_sensitivities(dae, run, ["x_p", "dp"], names, values)
    assert set(base) == {("x_p", 10.0), ("dp", 10.0)}
    h = 1e-3
    for j, name in enumerate(names):
        up, down = (run_gain_sensitivities(dae.with_parameters(**{name: values[j] * f}), run,
                                           ["x_p", "dp"], [], []) for f in (1 + h, 1 - h))
        for key, (_, d) in base.items():
            quotient = np.log(up[key][0] / down[key][0]) / (2 * h)
            assert abs(d[j] - quotient) < 5e-4, (name, key, d[j], quotient)
            assert abs(d[j]) > 0.05, (name, key)
