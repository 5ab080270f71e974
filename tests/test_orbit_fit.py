"""The grey-box fit on the model's periodic orbits (``identification.orbit_fit``).

Facts from outside the code: the withheld truth of a virtual-rig campaign (the bearing
leakage and the valve's laminar null leakage set away from the nominal model's), and the
definition of the correction (at its fixed point the fit's residuals are the orbit's) and of a
derivative (difference quotients).
"""

from __future__ import annotations

import numpy as np
import pytest

from hydrodesign.cli import main
from hydrodesign.identification import rig
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.identification.fit import GreyBoxFit, fit_points, static_points
from hydrodesign.identification.orbit_fit import (
    ORBIT_DISTORTION_MAX,
    ORBIT_OUTPUTS,
    ORBIT_PASSES,
    orbit_fit,
    orbit_jacobian,
    predicted,
)
from hydrodesign.identification.rig_model import model_from_campaign
from hydrodesign.identification.sidf import estimate_sidf
from hydrodesign.modelfile import loads_model

DATA = "../shared/data"
#: the withheld truth, factors on the nominal model of example_c's facts
TRUTH = {"actuator.C_lb": 1.4, "valve.G_m": 0.6}


@pytest.fixture(scope="module")
def small_run_fits():
    """A virtual rig (example_c's nominal model with TRUTH) measured with a small stepped sine
    at mid-stroke, 1–4 Hz, shaped for 3 bar of ΔP: the main spool swings through its null
    region, as in example_c's smallest run. Both leakages fitted from the nominal start on
    every output, chamber pressures included: the quasi-linear fit, then on the orbits."""
    c0 = read_campaign(f"{DATA}/example_c")
    _, info = loads_model(model_from_campaign(c0), "nominal")
    nom = info.dae
    truth = nom.with_parameters(**{k: f * nom.parameter_value(k) for k, f in TRUTH.items()})
    fa = np.array([1.0, 1.6, 2.5, 4.0])
    amp = rig.shaped_amplitudes(nom, 0.575, fa, 3e5, a_max=0.05)
    runs = [rig.stepped_sine_run("runs/act_small.csv", "actuator", fa, amp,
                                 ["x_m", "p_1", "p_2", "dp", "x_p", "a_p"], 0.575,
                                 t_min_settle=1.0, t_min_measure=1.0, t_rest=0.5)]
    camp = rig.virtual_campaign(truth, runs, {}, sample_rate=2000.0)
    pts = fit_points(camp, estimate_sidf(camp), outputs={"actuator": ORBIT_OUTPUTS},
                     distortion_max=ORBIT_DISTORTION_MAX)
    fit = GreyBoxFit(nom, pts, list(TRUTH), statics=static_points(camp))
    first = fit.solve()
    seen: list[str] = []
    res, log, settled = orbit_fit(fit, first, {r.file: r for r in camp.runs},
                                  progress=seen.append)
    return truth, camp, fit, first, res, log, settled, seen


def test_fit_on_the_orbits_recovers_the_leakages_the_quasi_linear_fit_misses(small_run_fits):
    """The chambers' common mode under a small spool motion is the small difference of two
    port flows through the null region, which the quasi-linear describing function misses
    (measured: C_lb 0.64 × the truth, G_m 0.90 ×); fitted on the model's periodic orbits both
    come out within 5 % (measured 1.004 and 1.029, 1.1σ and 1.5σ) after a few passes (4)."""
    truth, _, _, first, res, log, settled, seen = small_run_fits
    assert first.converged and res.converged and settled
    assert 1 < len(log) <= ORBIT_PASSES and len(seen) == len(log)
    assert log[-1].step_sigma < 0.1 and all(p.no_orbit == 0 for p in log)
    assert abs(first.params["actuator.C_lb"] / truth.parameter_value("actuator.C_lb") - 1) > 0.2
    for k in TRUTH:
        true = truth.parameter_value(k)
        assert res.params[k] == pytest.approx(true, rel=0.05), k
        assert abs(res.params[k] - true) < 3 * res.uncertainty[k], k


def test_at_the_fixed_point_the_fit_residuals_are_the_orbits(small_run_fits):
    """The reported fit is evaluated where its last correction was formed, so its model gain
    against its corrected target equals the model's orbit describing function against the
    measurement, point by point, to the orbits' Newton tolerance (the fit's orbits start
    from the previous pass's, these from the linear guess: measured 1.5e-7 Np; 3e-14 when both
    started from the linear guess; 1e-3 when the result sat at the last solve's step),
    although the quasi-linear DF is far off the orbit at some points (measured 0.45 Np)."""
    _, camp, fit, _, res, _, _, _ = small_run_fits
    orb, _ = orbit_jacobian(fit, res.params, {r.file: r for r in camp.runs})
    meas = np.array([p.gain for p in fit.points])
    fit_resid = np.log(res.model_gain / np.array([p.gain for p in res.points]))
    assert np.all(np.isfinite(orb))
    assert np.max(np.abs(fit_resid - np.log(orb / meas))) < 2e-5
    assert np.max(np.abs(np.log(res.model_gain / orb))) > 0.1


def test_the_orbit_a_parameter_step_away_is_predicted_to_first_order(small_run_fits):
    """The fit on the orbits starts each evaluation's Newton from the last orbits moved along
    the step by ∂x₀/∂θ = (I − M)⁻¹ S(T) (Taylor): the prediction's error is second order in
    the step (halving the step quarters it) and small against the start's own move (each
    state in units of its largest move over the segments under the larger step; measured
    with steps of 2 % and 1 %: 1.0 % and 0.26 % for C_lb, 4.6 % and 1.1 % for G_m, ratios
    3.9 and 4.0); the orbits it is compared with are found from the linear guess."""
    _, camp, fit, _, res, _, _, _ = small_run_fits
    runs = {r.file: r for r in camp.runs}
    theta = fit.scaled(res.params)
    at: dict = {}
    orbit_jacobian(fit, res.params, runs, found=at)
    for j, name in enumerate(fit.names):
        errors, scale = [], None
        for h in (0.02, 0.01):
            to = theta.copy()
            to[j] += h
            true: dict = {}
            orbit_jacobian(fit, fit.unscaled(to), runs, derivatives=False, found=true)
            guess = predicted(fit, at, theta, to)
            keys = [(r, f) for r, orbits in true.items() for f in orbits]
            assert len(keys) == sum(len(o) for o in at.values())
            err = np.array([guess[r][f].x0 - true[r][f][0] for r, f in keys])
            move = np.array([true[r][f][0] - at[r][f][0] for r, f in keys])
            if scale is None:
                scale = np.max(np.abs(move), axis=0)
            seen = scale > 0
            assert np.max(np.abs(err[:, seen]) / scale[seen]) < 0.1 * (h / 0.02), (name, h)
            errors.append(np.max(np.abs(err[:, seen]) / scale[seen]))
        assert 2.5 < errors[0] / errors[1] < 6.0, (name, errors)


def test_quasi_linear_and_orbit_derivatives_are_the_difference_quotients(small_run_fits):
    """∂log G/∂θ of the quasi-linear SIDF (trim and lifted FRF eliminated by the implicit
    function theorem) and of the orbit's describing function (variational equations, the
    orbit's start moving with θ) against central difference quotients of the gains (h = 1e-4
    of each parameter; measured: 1e-8 and 4e-4 of derivatives of order 1, the latter the
    quotient's own error from the orbits' tolerance)."""
    _, camp, fit, _, res, _, _, _ = small_run_fits
    runs = {r.file: r for r in camp.runs}
    p = dict(res.params)
    _, d_ql = fit.quasi_linear(p)
    _, d_orb = orbit_jacobian(fit, p, runs)
    for j, name in enumerate(fit.names):
        up, down = dict(p), dict(p)
        up[name] *= 1 + 1e-4
        down[name] *= 1 - 1e-4
        dth = fit.scaled(up)[j] - fit.scaled(down)[j]
        q = np.log(fit.quasi_linear(up)[0] / fit.quasi_linear(down)[0]) / dth
        g = np.log(orbit_jacobian(fit, up, runs)[0] / orbit_jacobian(fit, down, runs)[0]) / dth
        assert np.max(np.abs(q - d_ql[:, j])) < 1e-6, name
        assert np.max(np.abs(g - d_orb[:, j])) < 2e-3, name
        assert np.max(np.abs(d_orb[:, j])) > 0.1, name


def test_cli_refuses_a_negative_number_of_orbit_passes(capsys):
    assert main(["identify", f"{DATA}/example_c", "--orbit-passes", "-1"]) != 0
    assert "--orbit-passes" in capsys.readouterr().err
