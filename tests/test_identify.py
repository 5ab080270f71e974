"""Grey-box identification, virtual rig, cross-validation, reconstruction (PHYSICS.md §5).

Facts from outside the code: the withheld truth of a virtual-rig campaign (parameters set away
from nominal), linear-system theory (a small sine through a linear valve has the SIDF of its
FRF), the closed-form ω_h of PHYSICS.md §3, the definition of the NRMSE, and the measured valve
SIDF of the example campaigns.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from hydrodesign.cli import main
from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.identification import rig
from hydrodesign.identification.campaign import read_campaign, write_campaign
from hydrodesign.identification.fit import FitPoint, GreyBoxFit, fit_points
from hydrodesign.identification.pipeline import fitted_model_text
from hydrodesign.identification.reconstruct import (
    bulk_modulus_from_omega_h,
    chamber_volumes,
    reconstruct,
)
from hydrodesign.identification.rig_model import CLEARANCE, model_from_campaign
from hydrodesign.identification.sidf import estimate_sidf
from hydrodesign.identification.validate import nrmse
from hydrodesign.modelfile import loads_model

DATA = "../shared/data"
TRUTH = {"actuator.E": 0.90, "actuator.M": 1.05, "valve.f_p1": 0.92, "valve.f_p2": 0.92}
PARAMS = ["valve.f_p1", "valve.f_p2", "valve.K_i", "valve.h_m", "actuator.E", "actuator.M"]


@pytest.fixture(scope="module")
def nominal():
    c0 = read_campaign(f"{DATA}/example_c")
    text = model_from_campaign(c0)
    _, info = loads_model(text, "nominal")
    return c0, text, info.dae


@pytest.fixture(scope="module")
def nominal_plain():
    """The nominal model without the valve's laminar null leakage and the cavitation floor,
    with the seed's 2 µm clearance (not the datasheet leakage's), the model the port-geometry
    tests below were measured with."""
    c0 = read_campaign(f"{DATA}/example_c")
    _, info = loads_model(model_from_campaign(c0, clearance=CLEARANCE, null_leakage=False,
                                              cavitation=False), "nominal")
    return c0, info.dae


@pytest.fixture(scope="module")
def virtual(nominal):
    _, _, nom = nominal
    truth = nom.with_parameters(**{k: f * nom.parameter_value(k) for k, f in TRUTH.items()})
    camp = rig.virtual_campaign(truth, rig.identification_runs(nom), {}, sample_rate=2000.0)
    return truth, camp


def test_virtual_rig_fit_recovers_withheld_parameters(nominal, virtual):
    """E −10 %, M +5 %, pilot frequencies −8 % from noisy virtual-rig data: recovered within
    3 %, and ±3σ of the reported uncertainty covers the truth."""
    _, _, nom = nominal
    truth, camp = virtual
    pts = fit_points(camp, estimate_sidf(camp), distortion_max=0.3)
    res = GreyBoxFit(nom, pts, PARAMS).solve()
    assert res.converged, res.status
    for name in TRUTH:
        tv = truth.parameter_value(name)
        assert abs(res.params[name] / tv - 1) < 0.03, (name, res.params[name], tv)
        assert abs(res.params[name] - tv) < 3 * res.uncertainty[name], name
    # the start was 8-10 % off: the fit moved the parameters, not just stayed near nominal
    assert abs(res.params["actuator.E"] / nom.parameter_value("actuator.E") - 1) > 0.07


def test_simulated_sidf_check_tells_the_true_model_from_the_nominal(nominal, virtual):
    """``validate.frf_check`` (``identify``'s ``frf_check``): the SIDF of a model's
    simulation of each measured actuator run against the measured SIDF. For the virtual rig's
    own truth the errors are the measurement noise (measured: at most 0.25 dB / 0.8°); for
    the nominal model (E 11 % high, M 5 % low, pilot 8.7 % fast) the shifted hydraulic
    resonance shows as several dB and tens of degrees (measured 6.7 dB / 68° at mid stroke)."""
    from hydrodesign.identification.validate import frf_check, model_sidf, validate_run

    _, _, nom = nominal
    truth, camp = virtual
    act = camp.runs_of("actuator", "stepped-sine")
    assert act
    for run in act:
        rows = frf_check(*model_sidf(validate_run(truth, run, camp.sample_rate),
                                     camp.sample_rate))
        off = frf_check(*model_sidf(validate_run(nom, run, camp.sample_rate),
                                    camp.sample_rate))
        assert {"dp", "a_p"} <= set(rows)
        for sig, r in rows.items():
            assert r["points"] >= 5, (run.file, sig)
            assert r["max_db"] < 0.5 and r["max_deg"] < 3.0, (run.file, sig, r)
        assert off["dp"]["max_db"] > 3.0 and off["dp"]["max_deg"] > 20.0


def test_fit_that_stops_early_is_reported(nominal, virtual):
    _, _, nom = nominal
    _, camp = virtual
    pts = fit_points(camp, estimate_sidf(camp), runs=["runs/valve.csv"])
    res = GreyBoxFit(nom, pts, ["valve.f_p1", "valve.K_i"]).solve(max_iter=1)
    assert not res.converged
    assert "Maximum" in res.status


def test_parameter_the_data_do_not_see_stays_at_its_start(nominal, virtual):
    """Valve-alone points do not depend on the actuator's bulk modulus (the valve is fitted
    with blocked ports): fitted with them, E's standard deviation is infinite and E stays
    near its start (the fit's weak pull to the start; measured 1.11 × start: Ipopt stops
    once the pull's gradient is below its tolerance) instead of the centre of its box,
    (¼ + 4)/2 = 2.125 × start, where an interior-point method ends on a flat cost; the
    valve's gain is identified as without it."""

    _, _, nom = nominal
    _, camp = virtual
    pts = fit_points(camp, estimate_sidf(camp), runs=["runs/valve.csv"])
    alone = GreyBoxFit(nom, pts, ["valve.K_i"]).solve()
    res = GreyBoxFit(nom, pts, ["valve.K_i", "actuator.E"]).solve()
    assert res.converged, res.status
    assert res.params["actuator.E"] == pytest.approx(nom.parameter_value("actuator.E"),
                                                     rel=0.2)
    assert res.uncertainty["actuator.E"] == math.inf
    assert res.params["valve.K_i"] == pytest.approx(alone.params["valve.K_i"], rel=1e-4)
    # the same local σ, but for the residual variance's one degree of freedom less
    # (s² = Σr²/(N − n)); the reported one is at least the local one
    n_res = 2 * len(pts)
    assert res.uncertainty_local["valve.K_i"] == pytest.approx(
        alone.uncertainty_local["valve.K_i"] * math.sqrt((n_res - 1) / (n_res - 2)), rel=1e-3)
    assert res.uncertainty["valve.K_i"] >= res.uncertainty_local["valve.K_i"]


def test_virtual_rig_small_sine_has_the_linear_frf(nominal):
    """A 1 % sine through the valve, linear below its pilot-flow limit when its pilot flow
    gain does not fade (share r_pg = 0): SIDF = FRF."""
    _, _, nom = nominal
    nom = nom.with_parameters(**{"valve.r_pg": 0.0})
    run = rig.stepped_sine_run("runs/v.csv", "valve", [10.0, 60.0, 150.0], 0.01, ["x_m"],
                               t_min_settle=0.05)
    camp = rig.virtual_campaign(nom, [run], {}, sensors=rig.Sensors(noise={}))
    tab = estimate_sidf(camp)
    sub = rig.valve_alone(nom, "valve", ["valve.spool"])
    from hydrodesign.core.trim import OperatingPoint
    op = OperatingPoint(sub, np.zeros(sub.x.numel()), np.zeros(0), np.zeros(1), sub.p_values)
    fr = bode(linearise(sub, op, ["valve.u"], ["valve.spool"]), "valve.u", "valve.spool",
              np.array([10.0, 60.0, 150.0]))
    for row, h in zip(tab.select(output="x_m"), fr.h, strict=True):
        assert abs(20 * math.log10(abs(row.gain / h))) < 0.05
        assert abs(math.degrees(np.angle(row.gain / h))) < 0.5


def test_recorded_reference_is_the_record_even_when_a_record_of_that_name_changes(nominal):
    """Cross-validation drives the model with the run's recorded r, as its interpolating
    spline, which ``simulate_run`` builds once per record: the simulated r equals the record
    at every sample (an interpolating spline passes through its samples), and a second run
    of the same file name with another record is driven by that record, not by the first."""
    _, _, nom = nominal
    run = rig.stepped_sine_run("runs/v.csv", "valve", [20.0, 80.0], 0.02, ["x_m"],
                               t_min_settle=0.05)
    camp = rig.virtual_campaign(nom, [run], {}, sensors=rig.Sensors(noise={}))
    rec = camp.runs[0]
    half = dataclasses.replace(rec, data={**rec.data, "r": 0.5 * rec.data["r"]})
    for r in (rec, half, rec):
        sim = rig.simulate_run(nom, r, camp.sample_rate, use_recorded_r=True)
        np.testing.assert_allclose(sim.data["r"], r.data["r"], rtol=0, atol=1e-12)


def test_step_run_follows_the_loop(nominal):
    """Proportional loop on an integrating actuator: the piston settles at the reference
    (up to the command u₀/k_p that holds the leakage) after a reference step."""
    _, _, nom = nominal
    run = rig.step_run("runs/s.csv", 0.5, [(0.1, 0.52)], ["x_p", "dp"], kp=5.0)
    sim = rig.simulate_run(nom, dataclass_with_duration(run, 2.0), sensors=None)
    x_end, u_end = sim.data["x_p"][-1], sim.data["u"][-1]
    assert x_end == pytest.approx(0.52 - u_end / 5.0, abs=2e-4)
    assert sim.data["x_p"][0] == pytest.approx(0.5, abs=2e-3)


def dataclass_with_duration(run, t_end: float):
    import dataclasses

    return dataclasses.replace(run, data={"t": np.arange(0.0, t_end, 5e-4)})


def test_reconstruction_matches_the_closed_form(nominal):
    """ω_h of the linearised nominal model gives back its E (PHYSICS.md §3, leakage-free
    formula; the valve's K_c and the leakage shift ω_h by < 1 %) and its mass."""
    _, _, nom = nominal
    rec = reconstruct(nom, 0.575)
    assert rec["E_eff"] == pytest.approx(nom.parameter_value("actuator.E"), rel=0.01)
    assert rec["M_eff"] == pytest.approx(nom.parameter_value("actuator.M"), rel=0.01)
    V1, V2 = chamber_volumes(2e-4, 3e-4, 1.5e-3, 1.0, 0.4)
    assert (V1, V2) == pytest.approx((8e-4, 1.2e-3))
    w = math.sqrt(1.4e9 * 1.5e-3 ** 2 / 1000 * (1 / V1 + 1 / V2))
    assert bulk_modulus_from_omega_h(w, 1.5e-3, 1000, V1, V2) == pytest.approx(1.4e9)


def test_nrmse_definition():
    y = np.sin(np.linspace(0, 10, 500)) + 3.0
    assert nrmse(y, y) == 0.0
    assert nrmse(np.full_like(y, y.mean()), y) == pytest.approx(1.0)


@pytest.mark.parametrize("name", ["example_a", "example_b", "example_c"])
def test_example_valve_runs_fit_within_1db_5deg(name, nominal):
    """The valve-alone runs (untouched by the examples' effects) fitted by the reduced valve:
    within 1 dB and 5° up to 100 Hz at the two smaller amplitudes."""
    camp = read_campaign(f"{DATA}/{name}")
    _, info = loads_model(model_from_campaign(camp), "nominal")
    runs = [r.file for r in camp.runs_of("valve")][:2]
    pts = fit_points(camp, estimate_sidf(camp, runs), runs=runs, f_max=160.0)
    res = GreyBoxFit(info.dae, pts, ["valve.f_p1", "valve.zeta_p1", "valve.f_p2",
                                     "valve.zeta_p2", "valve.K_i"]).solve()
    assert res.converged, res.status
    db, deg = res.errors()
    low = np.array([p.frequency_hz <= 100.0 for p in res.points])
    assert np.max(np.abs(db[low])) < 1.0
    assert np.max(np.abs(deg[low])) < 5.0


def test_identify_cli_json_and_fitted_model(nominal, virtual, tmp_path):
    c0, text, nom = nominal
    truth, camp = virtual
    small = dataclass_campaign(camp, c0.rig)
    write_campaign(small, tmp_path / "camp")
    js, out = tmp_path / "id.json", tmp_path / "fitted.toml"
    code = main(["identify", str(tmp_path / "camp"), "--json", str(js), "--out", str(out),
                 "--fit-runs", "runs/valve.csv", "runs/act_x0.575.csv", "--no-validation"])
    assert code == 0
    res = json.loads(js.read_text())
    assert set(res) >= {"params", "uncertainty", "fit", "converged"}
    assert res["params"]["actuator.M"] > 0 and "runs/valve.csv" in res["fit"]["runs"]
    _, info = loads_model(out.read_text(), str(out))
    for k, v in res["params"].items():
        assert info.dae.parameter_value(k) == pytest.approx(v, rel=1e-5)


def dataclass_campaign(camp, rig_facts):
    import dataclasses

    return dataclasses.replace(camp, rig=dict(rig_facts), runs=camp.runs[:2])


def test_fitted_model_text_adds_missing_entries(nominal):
    _, text, nom = nominal
    units = {s.name: s.unit for s in nom.parameters}
    new = fitted_model_text(text, {"actuator.E": 1.2e9, "valve.zeta_p1": 0.55}, units, "t")
    _, info = loads_model(new, "new")
    assert info.dae.parameter_value("actuator.E") == pytest.approx(1.2e9)
    assert info.dae.parameter_value("valve.zeta_p1") == pytest.approx(0.55)


# ---- static non-linearities from the amplitude dependence (issue 4, item 5) -----------------
@pytest.fixture(scope="module")
def limited_valve(nominal):
    """Stepped sines at 2 %, 10 % and 40 % command on the virtual rig of a valve whose
    pilot-flow limit is 0.15 m/s (default sensor noise): the truth and its SIDF points (up
    to 30 % distortion)."""
    _, _, nom = nominal
    truth = nom.with_parameters(**{"valve.v_m_max": 0.15})
    f = np.geomspace(5.0, 160.0, 8)
    runs = [rig.stepped_sine_run(f"runs/v{a}.csv", "valve", f, a, ["x_m"], t_min_settle=0.05,
                                 t_min_measure=0.1) for a in (0.02, 0.1, 0.4)]
    camp = rig.virtual_campaign(truth, runs, {}, sample_rate=2000.0)
    return truth, fit_points(camp, estimate_sidf(camp), distortion_max=0.3)


def test_pilot_flow_limit_identified_from_the_amplitude_dependence(nominal,
                                                                     limited_valve):
    """A valve whose pilot-flow limit (largest main-spool velocity) is set to 0.15 m/s, 5.5×
    below the datasheet sizing: stepped sines at 2 %, 10 % and 40 % command measured on the
    virtual rig (default sensor noise), fitted with the describing function of the limit at
    each point's measured spool amplitude. The limit comes back within 3 % (the σ from the
    noise is ~0.05 %; measured 0.1 %), the fit's cost is no higher than the true parameters'
    (it is an optimum of the stated problem; measured 1897 against 2639), and at every point
    whose harmonic distortion is below 5 % the fitted model's SIDF is within 1 dB and 5°
    of the measured one *beyond the true parameters' own describing-function error there*.
    Why relative to the truth: the fit uses the points up to 30 % distortion, where the
    single-sinusoid DF is approximate (truth 6.9° / 2.9 dB off at 40 % and 97.5 Hz: the pilot
    flow is no longer sinusoidal inside the spool loop), and the optimum spreads that error
    over its neighbours (measured: 40 % at 59.4 Hz, distortion 4.8 %: truth −3.1°, fitted
    −5.5°; the pilot frequencies trade, f_p2 at its bound). An absolute 5° held only at an
    earlier, non-optimal stop of the same fit (cost 3185, above the truth's)."""
    _, _, nom = nominal
    truth, pts = limited_valve
    v0 = nom.parameter_value("valve.v_m_max")
    fitted = ["valve.f_p1", "valve.f_p2", "valve.K_i", "valve.v_m_max"]
    res = GreyBoxFit(nom, pts, fitted,
                     additive={"valve.v_m_max": (v0, 0.02 * v0, 4 * v0)}).solve()
    at_truth = GreyBoxFit(truth, pts, fitted).solve(max_iter=0)
    assert res.converged, res.status
    assert res.params["valve.v_m_max"] == pytest.approx(0.15, rel=0.03)
    assert abs(res.params["valve.v_m_max"] - 0.15) < 3 * res.uncertainty["valve.v_m_max"] \
        or res.params["valve.v_m_max"] == pytest.approx(0.15, rel=0.005)
    assert res.cost <= at_truth.cost
    db, deg = res.errors()
    db_t, deg_t = at_truth.errors()
    quasi = np.array([p.distortion < 0.05 for p in res.points])
    assert np.all(np.abs(db[quasi]) < np.abs(db_t[quasi]) + 1.0)
    assert np.all(np.abs(deg[quasi]) < np.abs(deg_t[quasi]) + 5.0)
    # the largest run is saturated: without the limit the linear model misses it by > 1 dB
    big = [i for i, p in enumerate(res.points) if p.run == "runs/v0.4.csv"]
    assert max(abs(20 * math.log10(abs(res.points[i].gain))) for i in big) > 1.0


def test_a_restarted_fit_is_the_fit_built_at_that_start(nominal, limited_valve):
    """``GreyBoxFit.restart`` moves a restartable parameter to another start without
    rebuilding the NLP (the diagnosis's multistart uses one NLP for all its starts): the
    result must be that of the fit built at that start. On the pilot-limit campaign above,
    the limit fitted additively: a fit built at 2.5 × the sizing and restarted to 0.4 ×
    has the start's quasi-linear SIDF of the fit built at 0.4 × (its trim and lifted FRF
    variables), and both solve to the same optimum; ``solve_starts`` over the two starts
    returns the converged one of lower cost and leaves the fit at its start."""
    _, _, nom = nominal
    _, pts = limited_valve
    v0 = nom.parameter_value("valve.v_m_max")
    fitted = ["valve.f_p1", "valve.f_p2", "valve.K_i", "valve.v_m_max"]

    def at(f: float):
        return {"valve.v_m_max": f * v0}, {"valve.v_m_max": (f * v0, 0.02 * v0, 4 * v0)}

    built = GreyBoxFit(nom, pts, fitted, start=at(0.4)[0], additive=at(0.4)[1],
                       restart=["valve.v_m_max"])
    moved = GreyBoxFit(nom, pts, fitted, start=at(2.5)[0], additive=at(2.5)[1],
                       restart=["valve.v_m_max"])
    far = moved.solve(max_iter=60)
    moved.restart(*at(0.4))
    np.testing.assert_array_equal(moved.at_start().model_gain, built.at_start().model_gain)
    rb, rm = built.solve(max_iter=60), moved.solve(max_iter=60)
    assert rm.status == rb.status and rm.iterations == rb.iterations
    for k in fitted:
        assert rm.params[k] == pytest.approx(rb.params[k], rel=1e-10)
    best = moved.solve_starts([at(2.5), at(0.4)], max_iter=60)
    expect = max((far, rb), key=lambda r: (r.converged, -r.cost))
    assert best.cost == pytest.approx(expect.cost, rel=1e-10)
    assert moved.start["valve.v_m_max"] == pytest.approx(expect.start["valve.v_m_max"])
    with pytest.raises(ValueError, match="restartable"):
        moved.restart({"valve.K_i": 1.0})


def test_valve_stage_finds_a_limit_outside_the_default_bounds_and_holds_an_unseen_one(
        nominal, limited_valve):
    """``identification.valve_stage`` (the valve stage of ``identify`` and of the diagnosis's
    calibration) on the virtual rig of the test above (pilot-flow limit 0.15 m/s, 5.5× below
    the sizing, so outside the default 1/4 … 4 bounds; fitted: the pilot frequencies, the
    main-loop gain and the limit; the calibration's settings: bounds about the model's
    values, the linear pre-fit on the two smaller runs first). On the three runs the limit
    comes back within 3 %. On the 2 % run alone, which never reaches the limit, the limit
    is not determined and is held at the model's value (not reported as fitted) instead of
    drifting over its wide range."""
    from hydrodesign.identification.valve_stage import fit_valve_stage, small_runs

    _, _, nom = nominal
    _, pts = limited_valve
    assert small_runs(pts) == ["runs/v0.02.csv", "runs/v0.1.csv"]
    fitted = ["valve.f_p1", "valve.f_p2", "valve.K_i", "valve.v_m_max"]
    res, _, _ = fit_valve_stage(nom, pts, fitted)
    assert res.converged, res.status
    assert res.params["valve.v_m_max"] == pytest.approx(0.15, rel=0.03)
    small = [p for p in pts if p.run == "runs/v0.02.csv"]
    assert small_runs(small) == ["runs/v0.02.csv"]
    alone, _, _ = fit_valve_stage(nom, small, fitted)
    assert alone.converged, alone.status
    assert "valve.v_m_max" not in alone.params
    assert alone.fitted_dae.parameter_value("valve.v_m_max") == \
        pytest.approx(nom.parameter_value("valve.v_m_max"))


def test_pilot_flow_gain_identified_from_the_amplitude_dependence(nominal):
    """A valve whose pilot flow gain fades with the opening (share r_pg 0.6 over y_pg 0.15;
    the nominal model starts at the seed's 0.31 over 0.1) and whose pilot-flow limit is
    0.3 m/s: stepped sines at 2 %, 10 % and 40 % command on the virtual rig (default sensor
    noise), ``identify``'s valve stage. The share and the width come back within 3 % and
    within 3σ of their reported uncertainty (measured 0.596 ± 0.004, 0.1488 ± 0.0012), and
    the fit's cost is no higher than the truth's. (The limit itself trades with the fading
    gain near its corner: measured 0.264 m/s, not asserted.)"""
    from hydrodesign.identification.pipeline import VALVE_PARAMETERS
    from hydrodesign.identification.valve_stage import fit_valve_stage

    _, _, nom = nominal
    true = {"valve.r_pg": 0.6, "valve.y_pg": 0.15}
    truth = nom.with_parameters(**true, **{"valve.v_m_max": 0.3})
    f = np.geomspace(5.0, 250.0, 9)
    runs = [rig.stepped_sine_run(f"runs/v{a}.csv", "valve", f, a, ["x_m"], t_min_settle=0.05,
                                 t_min_measure=0.1) for a in (0.02, 0.1, 0.4)]
    camp = rig.virtual_campaign(truth, runs, {}, sample_rate=2000.0)
    pts = fit_points(camp, estimate_sidf(camp), distortion_max=0.3)
    res, _, _ = fit_valve_stage(nom, pts, VALVE_PARAMETERS, model_start=False,
                                bounds_about="start")
    assert res.converged, res.status
    for name, value in true.items():
        assert res.params[name] == pytest.approx(value, rel=0.03), name
        assert abs(res.params[name] - value) < 3 * res.uncertainty[name], name
    at_truth = GreyBoxFit(truth, pts, list(res.params)).solve(max_iter=0)
    assert res.cost <= at_truth.cost


def test_identify_valve_stage_fits_example_c_valve_runs(nominal):
    """``identify``'s valve stage (pre-fit's start, bounds about the start, the nominal's
    pilot flow gain that fades with the opening) on example_c's three valve-alone runs:
    converged, and every run within 1 dB and 5° up to 100 Hz (issue 4's criterion). The two
    runs below the pilot-flow limit meet it in the fit's own describing function (measured:
    a002 0.23 dB / 2.0°, a010 0.09 dB / 1.4°; with a constant pilot gain a002 was 5.0° off at
    94 Hz); the 40 % run, whose pilot flow saturates at 58 Hz (fit's DF −5.7° there, the
    single-sinusoid DF inside the spool loop is approximate), meets it in the SIDF of the
    fitted model's simulation of the measured run (measured −0.25 dB / −4.2°). The fading
    share comes out well inside its range (measured 0.77 over 0.16 of the pilot flow)."""
    from hydrodesign.identification.pipeline import VALVE_PARAMETERS
    from hydrodesign.identification.validate import model_sidf, sidf_errors, validate_run
    from hydrodesign.identification.valve_stage import fit_valve_stage

    c0, _, nom = nominal
    runs = [r.file for r in c0.runs_of("valve", "stepped-sine")]
    pts = fit_points(c0, estimate_sidf(c0, runs), runs=runs)
    res, _, _ = fit_valve_stage(nom, pts, VALVE_PARAMETERS, model_start=False,
                                bounds_about="start")
    assert res.converged, res.status
    assert 0.1 < res.params["valve.r_pg"] < 0.9
    db, deg = res.errors()
    low = [i for i, p in enumerate(res.points) if p.frequency_hz <= 100]
    assert np.max(np.abs(db[low])) < 1.0
    below = [i for i in low if res.points[i].run != "runs/valve_sine_a040.csv.gz"]
    assert np.max(np.abs(deg[below])) < 5.0
    big = next(r for r in c0.runs if r.file == "runs/valve_sine_a040.csv.gz")
    meas, sim = model_sidf(validate_run(res.fitted_dae, big, c0.sample_rate), c0.sample_rate)
    errs = sidf_errors(meas, sim, f_max=100.0)
    assert len(errs) == 9
    assert max(abs(e[2]) for e in errs) < 1.0
    assert max(abs(e[3]) for e in errs) < 5.0


LANDS = [f"valve.d_m{i}" for i in range(1, 5)]


def _land_fit(nom, d: float, amplitudes):
    """Virtual rig with the width ``d`` on every land (negative = overlap): actuator stepped
    sines at 2–6 Hz, default sensor noise; the common land width fitted (four lands tied)
    with the two-input describing function centred on the measured means. Points admitted by
    their own distortion, as the diagnosis (whose overlap and underlap candidates these fits
    are) admits them: judged by the piston velocity's distortion instead (identify's rule, in
    its first form from x_p alone), the same fits come out −51 % (overlap) and −19 %
    (underlap), measured: at a limit of 1.0
    it lets in ΔP points whose motion is as distorted as the dead band makes it, where the
    two-input DF is approximate, and they outweigh the x_p points. Rig and model without the
    valve's laminar null leakage (``nominal_plain``): with G_m = 6.4·10⁻¹³ (the nominal's
    start) in both, the overlap comes out +13 % and the underlap −0.4 % (measured): the
    laminar leak bridges the dead band; with the cavitation floor in both, +23 % and −0.4 %."""
    truth = nom.with_parameters(**{k: d for k in LANDS})
    runs = [rig.stepped_sine_run(f"runs/a{a}.csv", "actuator", [2.0, 3.5, 6.0], a,
                                 ["x_m", "dp", "x_p", "p_1", "p_2"], 0.575, t_min_settle=0.5,
                                 t_min_measure=0.3) for a in amplitudes]
    camp = rig.virtual_campaign(truth, runs, {}, sample_rate=2000.0)
    pts = fit_points(camp, estimate_sidf(camp), distortion_max=1.0, motion_distortion=False)
    return GreyBoxFit(nom, pts, ["valve.d_m1"], additive={"valve.d_m1": (1e-5, -1e-4, 1e-4)},
                      tied={k: "valve.d_m1" for k in LANDS[1:]}, df_centre="measured").solve()


def test_overlap_identified_from_the_amplitude_dependence(nominal_plain):
    """An overlap of 25 µm (2.5 % of the stroke, example_a's) on every land, commands of
    2 %, 4 % and 8 %: the spool rests at the edge of land P→A to hold the load, and under
    excitation its mean and the chamber pressures move (measured: x_m from 0.020 at rest to
    0.002–0.008), so the describing function is centred on the measured means and the
    measured pressure swing is averaged with the spool's (two-input DF). Within 10 %
    (measured −0.9 %, σ from the noise 0.3 %); centred on the trim instead, +63 %."""
    _, nom = nominal_plain
    d = -0.025 * nom.parameter_value("valve.x_m_max")
    res = _land_fit(nom, d, (0.02, 0.04, 0.08))
    assert res.converged, res.status
    assert res.params["valve.d_m1"] == pytest.approx(d, rel=0.10)
    db, deg = res.errors()
    assert np.max(np.abs(db)) < 1.0 and np.max(np.abs(deg)) < 5.0
    # a standard deviation is a magnitude, for a negative parameter too
    assert 0.0 < res.uncertainty["valve.d_m1"] < 0.1 * abs(d)


def test_underlap_identified_from_the_amplitude_dependence(nominal_plain):
    """An underlap of 20 µm (2 % of the stroke) on every land, commands of 1 %, 3 % and 8 %
    (spool amplitudes below and above the underlap, where the flow gain halves): within 10 %
    (measured −0.4 %, σ from the noise 2 %). Measured limits of the method: without an
    amplitude below the underlap (2/4/8 %) it comes out −20 %; with a 1 % run added to the
    overlap case (amplitude inside the dead band, only clearance leakage) the fit fails."""
    _, nom = nominal_plain
    d = 0.02 * nom.parameter_value("valve.x_m_max")
    res = _land_fit(nom, d, (0.01, 0.03, 0.08))
    assert res.converged, res.status
    assert res.params["valve.d_m1"] == pytest.approx(d, rel=0.10)
    db, deg = res.errors()
    assert np.max(np.abs(db)) < 1.0 and np.max(np.abs(deg)) < 5.0


def test_example_a_overlap_from_the_amplitude_dependence():
    """example_a's README: the main spool overlaps by 2.5 % of its stroke on every land. The
    common overlap, the clearance, the bearing leakage and the port width fitted to the
    mid-stroke actuator runs up to 30 Hz and the rest values, on the nominal model with the
    datasheet's null leakage (``valve.internal_leakage``) and the cavitation floor, points
    admitted as ``identify`` admits them (by the piston velocity's distortion): the overlap
    within 20 % of 25 µm. The shaped commands keep the spool inside the overlap at the
    lowest frequencies; above a few hertz its amplitude crosses the land edges, and the
    amplitude dependence of the three levels carries the overlap."""
    from hydrodesign.identification.fit import static_points

    camp = read_campaign(f"{DATA}/example_a")
    _, info = loads_model(model_from_campaign(camp), "example_a")
    start = info.dae.with_parameters(**{k: -0.02e-3 for k in LANDS}, **{"valve.c_rm": 3e-6})
    runs = [r.file for r in camp.runs_of("actuator", "stepped-sine") if "x057_a" in r.file]
    pts = fit_points(camp, estimate_sidf(camp, runs), runs=runs, f_max=30.0,
                     distortion_max=1.0)
    res = GreyBoxFit(start, pts, ["valve.d_m1", "valve.c_rm", "actuator.C_lb", "valve.h_m"],
                     additive={"valve.d_m1": (1e-5, -1e-4, 1e-4)},
                     tied={k: "valve.d_m1" for k in LANDS[1:]}, df_centre="measured",
                     statics=static_points(camp)).solve()
    assert res.converged, res.status
    stroke = camp.rig["valve.spool_stroke"]
    assert -res.params["valve.d_m1"] == pytest.approx(0.025 * stroke, rel=0.20)


def test_rest_prelude_of_a_stepped_sine_run_gives_the_rest_values(nominal_plain):
    """A stepped-sine actuator run of the virtual rig that begins at rest (``t_rest``): its
    rest values are the model's equilibrium at the measured rest position (the trim that
    holds the load, within 3σ), ΔP standing in for the chamber pressures it does not record:
    A·ΔP carries the 9.81 kN gravity load. Step runs only (identify's default): none."""
    from hydrodesign.core.trim import trim
    from hydrodesign.identification.fit import static_points

    c0, nom = nominal_plain
    run = rig.stepped_sine_run("runs/rest.csv", "actuator", [5.0], 0.01, ["x_m", "dp", "x_p"],
                               0.575, kp=0.5, t_min_settle=0.1, t_min_measure=0.2,
                               t_rest=0.3)
    assert run.segments[0].t_start == pytest.approx(0.3)
    camp = rig.virtual_campaign(nom, [run], {}, name="rest", sensors=rig.Sensors(seed=3))
    assert static_points(camp) == []
    (st,) = static_points(camp, excitations=("stepped-sine",))
    assert set(st.values) == {"u", "dp"}
    op = trim(nom, at={"x": st.position, "F": 0.0})
    for col, model in (("u", "valve.u"), ("dp", "actuator.dp")):
        assert abs(op.value(model) - st.values[col]) < 3 * st.sigma[col], col
    assert st.values["dp"] * c0.rig["actuator.area_1"] == pytest.approx(9810.0, rel=0.01)
    with pytest.raises(ValueError, match="t_rest"):
        rig.stepped_sine_run("runs/x.csv", "actuator", [5.0], 0.01, ["x_p"], 0.5,
                             t_rest=-1.0)


def test_parameters_only_the_rest_values_see_are_held(nominal_plain):
    """A spool overlapped by 30 µm on every land holds the load opened just past the edge of
    land P→A: the holding command is the overlap plus the opening that passes the bearing
    leakage, one combination of the overlap, the bearing leakage and the port width. The
    spool-position response x_m/u of the three-stage valve does not depend on the actuator
    (its main-stage position loop, no flow forces), so x_m points say nothing of any of them.
    Fitted to x_m points and the rest values alone, two starts end at different parameters
    with the same cost (the valley); with ``hold_unseen`` (the default) they stay at their
    start with an infinite uncertainty; with the x_p and ΔP points nothing is held."""
    from hydrodesign.identification.fit import static_points

    _, nom = nominal_plain
    d = -3e-5
    lands = {k: d for k in LANDS}
    truth = nom.with_parameters(**lands)
    run = rig.stepped_sine_run("runs/rest.csv", "actuator", [2.0, 6.0], 0.08,
                               ["x_m", "dp", "x_p"], 0.575, kp=0.5, t_min_settle=0.3,
                               t_min_measure=0.3, t_rest=0.3)
    camp = rig.virtual_campaign(truth, [run], {}, sample_rate=2000.0,
                                sensors=rig.Sensors(seed=5))
    statics = static_points(camp, excitations=("stepped-sine",))
    pts = fit_points(camp, estimate_sidf(camp), distortion_max=1.0, motion_distortion=False)
    spool = [p for p in pts if p.output == "x_m"]
    assert spool and len(spool) < len(pts)
    names = ["valve.d_m1", "actuator.C_lb", "valve.h_m"]
    tied = {k: "valve.d_m1" for k in LANDS[1:]}

    def fit(points, c_lb: float, hold: bool):
        start = nom.with_parameters(**lands, **{"actuator.C_lb": c_lb})
        return GreyBoxFit(start, points, names, additive={"valve.d_m1": (d, 4 * d, d / 4)},
                          tied=tied, statics=statics, hold_unseen=hold).solve()

    c_lb = nom.parameter_value("actuator.C_lb")
    free = [fit(spool, f * c_lb, hold=False) for f in (0.5, 2.0)]
    assert all(r.converged for r in free)
    assert free[0].cost == pytest.approx(free[1].cost, rel=1e-3, abs=1e-3)
    assert abs(free[0].params["valve.d_m1"] - free[1].params["valve.d_m1"]) > 1e-6
    held = fit(spool, 2.0 * c_lb, hold=True)
    assert held.converged and set(held.unseen) == set(names)
    assert held.params["valve.d_m1"] == pytest.approx(d)
    assert held.params["actuator.C_lb"] == pytest.approx(2.0 * c_lb)
    assert all(math.isinf(held.uncertainty[k]) for k in names)
    seen = fit(pts, c_lb, hold=True)
    assert seen.unseen == [] and seen.converged


# ---- example_c: every stepped-sine run and the step runs (issue 4, must show) ----------------
def test_example_c_rest_values_need_the_radial_clearance(nominal_plain):
    """The chamber pressures at rest of example_c's step runs (121.4 / 56.0 bar holding the
    9.81 kN load) are what a critical-centre valve with a radial clearance of ~4 µm leaks at
    null (seed (2.24): open area h√(s² + c_r²)); ideal ports (c_r = 0) trim at 68 / 2.7 bar:
    chamber 2 drains to the return line. (The nominal model without the laminar null
    leakage, which the fit identifies beside the clearance. The holding command the
    clearance alone gives, 0.0027 at 4 µm, is 1.7 times the measured 0.0016: the rig's null
    leakage is not the sharp-edge clearance flow alone.)"""
    from hydrodesign.core.trim import trim
    from hydrodesign.identification.fit import static_points

    c0, nom = nominal_plain
    st = static_points(c0)
    assert len(st) == 2
    meas = st[0].values
    assert meas["p_1"] - meas["p_2"] == pytest.approx(9810 / 1.5e-3, rel=0.01)

    def rest(c_rm: float) -> tuple[float, float, float]:
        op = trim(nom.with_parameters(**{"valve.c_rm": c_rm}), at={"x": st[0].position,
                                                                   "F": 0.0})
        return op.value("actuator.p_1"), op.value("actuator.p_2"), op.value("valve.u")

    p1, p2, _ = rest(0.0)
    assert p2 < 5e5 and abs(p1 - meas["p_1"]) > 40e5
    # the same with the ideal-port nominal model (clearance=0: no port leakage at all)
    _, info0 = loads_model(model_from_campaign(c0, clearance=0.0, null_leakage=False,
                                               cavitation=False), "ideal ports")
    op0 = trim(info0.dae, at={"x": st[0].position, "F": 0.0})
    assert op0.value("actuator.p_1") == pytest.approx(68.1e5, rel=0.01)
    assert op0.value("actuator.p_2") == pytest.approx(2.7e5, rel=0.05)
    p1, p2, _ = rest(4e-6)
    assert p1 == pytest.approx(meas["p_1"], abs=2e5)
    assert p2 == pytest.approx(meas["p_2"], abs=2e5)


@pytest.fixture(scope="module")
def example_c_identified():
    """``identify`` on example_c with its default fit runs, cross-validated on the others."""
    from hydrodesign.identification import identify

    camp = read_campaign(f"{DATA}/example_c")
    return camp, identify(camp, model_from_campaign(camp), where="nominal",
                          validation=True).as_dict()


@pytest.fixture(scope="module")
def example_c_force_balance(example_c_identified) -> tuple[float, float]:
    """:func:`force_balance` of example_c, estimated once for the tests that compare with it."""
    return force_balance(example_c_identified[0])


def force_balance(camp) -> tuple[float, float]:
    """M and b of the rig's mechanics from its measured first harmonics alone:
    A·ΔP₁ = (−Mω² + jωb)·X₁ (M ẍ = A ΔP − b ẋ − F, linear), linear least squares over every
    actuator stepped-sine run at 1–4 Hz, from the SIDF ``identify`` fits (free response
    removed)."""
    area = camp.rig["actuator.area_1"]
    table = estimate_sidf(camp)
    rows, rhs = [], []
    for run in camp.runs_of("actuator", "stepped-sine"):
        g = {(r.output, r.frequency_hz): r.gain for r in table.select(run.file)}
        for f in sorted({f for _, f in g}):
            if 1.0 <= f <= 4.0:
                om = 2 * math.pi * f
                x1, h = g[("x_p", f)], area * g[("dp", f)]
                rows += [[(-om ** 2 * x1).real, (1j * om * x1).real],
                         [(-om ** 2 * x1).imag, (1j * om * x1).imag]]
                rhs += [h.real, h.imag]
    m_fb, b_fb = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    return float(m_fb), float(b_fb)


def test_example_c_fit_keeps_the_rigs_moving_mass(example_c_identified,
                                                  example_c_force_balance):
    """The moving mass of ``identify``'s fit is the force balance's (:func:`force_balance`)
    within 1 %, and the force balance itself is the listed 1000 kg within the few percent a
    real rig deviates from its facts. The points that carry the force balance have ΔP and a_p
    distortions of 0.1–0.5 (their k² weighting of the motion's harmonics), so the fit admits
    them by the piston velocity's distortion."""
    camp, out = example_c_identified
    m_fb, _ = example_c_force_balance
    assert m_fb == pytest.approx(camp.rig["load.mass"], rel=0.06)
    assert out["converged"]
    assert out["params"]["actuator.M"] == pytest.approx(m_fb, rel=0.01)


def test_example_c_uncertainties_hold_on_the_cost_profile(example_c_identified,
                                                         example_c_force_balance):
    """Issue 30 item 4: no reported 2σ interval of the actuator stage is narrower than the
    data allow: refitting with a parameter held at either end of its interval raises the
    cost at least as much as the quadratic ½(2)²s² (ρ ≥ 1, within the solver's tolerance),
    and the mass's interval holds the force balance's (:func:`force_balance`)."""
    camp, out = example_c_identified
    stage = out["fit"]["stages"]["actuator"]
    checked = {k for k, v in out["uncertainty"].items() if k in stage["profile"]}
    assert {"actuator.E", "actuator.M", "actuator.b"} <= checked
    for name in checked:
        assert min(stage["profile"][name]) > 0.95, (name, stage["profile"][name])
        assert out["uncertainty"][name] >= stage["uncertainty_local"][name]
    m_fb, _ = example_c_force_balance
    assert abs(out["params"]["actuator.M"] - m_fb) < 2 * out["uncertainty"]["actuator.M"]


@pytest.mark.xfail(strict=True, reason="measured on the re-measured example_c: the fit's b "
                   "2342 N s/m is 4.3 % above the force balance's 2245 (per run 2173-2278); "
                   "with the valve's null leakage held at the datasheet's 2 L/min, b 2063 "
                   "and the fit's cost doubles (2242 -> 4796): the rig's null leakage has "
                   "another form than the nominal valve's clearance and laminar leakage")
def test_example_c_fit_keeps_the_rigs_viscous_friction(example_c_identified,
                                                       example_c_force_balance):
    """The viscous friction of ``identify``'s fit is the force balance's within 4 %."""
    camp, out = example_c_identified
    _, b_fb = example_c_force_balance
    assert out["params"]["actuator.b"] == pytest.approx(b_fb, rel=0.04)


def test_example_c_model_sidf_within_1db_5deg_up_to_100hz(example_c_identified):
    """Issue 30 on example_c: the fitted model's describing function from its periodic
    steady state (``frf_check``) is within 1 dB and 5° of the measured SIDF up to 100 Hz for
    every output of every stepped-sine run, fitted or held out (the runs at 0.3 and 0.85 m and
    the largest levels are held out), with an orbit at every point."""
    camp, out = example_c_identified
    sines = {r.file for r in camp.runs if r.excitation == "stepped-sine"}
    assert set(out["frf_check"]) == sines
    for run, rows in out["frf_check"].items():
        for sig, r in rows.items():
            assert r["failed"] == 0 and r["points"] >= 7, (run, sig, r)
            assert r["max_db"] < 1.0 and r["max_deg"] < 5.0, (run, sig, r)


def test_example_c_step_runs_cross_validate_within_10_percent(example_c_identified):
    """Issue 30 on example_c: the step runs (5 mm and 40 mm reference steps in the rig's
    stable position loop, kp = 0.8 1/m) are held out of the fit; the identified model,
    simulated with their measured commands, reproduces the piston position and ΔP with an
    NRMSE below 10 %, and neither the rig nor the model oscillates in the loop."""
    camp, out = example_c_identified
    steps = [r.file for r in camp.runs_of(excitation="step")]
    assert len(steps) == 2
    for run in steps:
        assert out["validation"][run]["x_p"] < 0.10, (run, out["validation"][run])
        assert out["validation"][run]["dp"] < 0.10, (run, out["validation"][run])
        assert run not in out["cycles"]


def test_example_c_chamber_pressures_stay_above_zero_as_the_rigs():
    """A fluid's absolute pressure cannot fall below zero: it cavitates. example_c's large
    run drives the chambers down to 0 bar at 2.8 and 4 Hz (measured minimum −0.04 bar, the
    sensor noise); the nominal model with the cavitation floor stays above zero there,
    without it the chamber is pulled far below zero (measured −127 bar for the fitted
    model)."""
    from hydrodesign.identification.validate import validate_run

    camp = read_campaign(f"{DATA}/example_c")
    run = next(r for r in camp.runs if r.file == "runs/act_sine_x057_large.csv.gz")
    low = [s for s in run.segments if s.frequency >= 2.8]
    k = np.zeros(run.t.size, bool)
    for seg in low:
        k |= (run.t >= seg.t_measure) & (run.t < seg.t_end)
    p_meas = np.minimum(run.data["p_1"][k], run.data["p_2"][k])
    assert -0.1e5 < p_meas.min() < 0.5e5

    def lowest(cavitation: bool) -> float:
        _, info = loads_model(model_from_campaign(camp, cavitation=cavitation), "nominal")
        sim = validate_run(info.dae, run, camp.sample_rate).simulated
        ks = np.zeros(sim.t.size, bool)
        for seg in low:
            ks |= (sim.t >= seg.t_measure) & (sim.t < seg.t_end)
        return float(min(sim.data["p_1"][ks].min(), sim.data["p_2"][ks].min()))

    assert 0.0 < lowest(True) < 0.5e5
    assert lowest(False) < -10e5


@pytest.fixture(scope="module")
def example_c_every_run():
    """identify on every stepped-sine run of example_c, with validation."""
    from hydrodesign.identification import identify

    camp = read_campaign(f"{DATA}/example_c")
    runs = [r.file for r in camp.runs if r.excitation == "stepped-sine"]
    return camp, runs, identify(camp, model_from_campaign(camp), where="nominal",
                                fit_runs=runs, validation=True).as_dict()


@pytest.mark.slow
def test_example_c_model_sidf_fits_every_stepped_sine_run(example_c_every_run):
    """identify fitted on every stepped-sine run of example_c: the fitted model's describing
    function from its periodic steady state is within 1 dB and 5° of the measured SIDF up to
    100 Hz for every output of every stepped-sine run, with an orbit at every point (the
    actuator stage fitted on the orbits with the chamber pressures among its outputs,
    ``identification.orbit_fit``)."""
    camp, runs, out = example_c_every_run
    assert out["converged"] and out["fit"]["stages"]["actuator"]["orbit"]["converged"]
    assert set(out["frf_check"]) == set(runs)
    for run, rows in out["frf_check"].items():
        for sig, r in rows.items():
            assert r["failed"] == 0 and r["points"] >= 7, (run, sig, r)
            assert r["max_db"] < 1.0 and r["max_deg"] < 5.0, (run, sig, r)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason="measured on the re-measured example_c: fitted on every "
                   "stepped-sine run, the 5 mm step run's ΔP NRMSE is 10.1 % (with the "
                   "default fit runs 9.8 %, test_example_c_step_runs_cross_validate_within_"
                   "10_percent)")
def test_example_c_fitted_on_every_run_validates_the_steps(example_c_every_run):
    """identify fitted on every stepped-sine run of example_c: the held-out step runs' NRMSE
    of x_p and ΔP below 10 %."""
    camp, runs, out = example_c_every_run
    for r in camp.runs_of(excitation="step"):
        assert out["validation"][r.file]["x_p"] < 0.10
        assert out["validation"][r.file]["dp"] < 0.10



@pytest.mark.parametrize("v_amp", [0.01, 0.05])
def test_coulomb_friction_enters_as_its_describing_function(v_amp):
    """Viscous b plus Coulomb F_c·sgn(v) under a velocity sinusoid of amplitude V has the
    describing function b + 4F_c/(πV) (Gelb & Vander Velde 1968, relay; for the model's
    smoothed sign, its DF by adaptive quadrature): the fit's model FRF of the actuator with
    Coulomb friction at a point with measured velocity amplitude V equals the linear model's
    with that equivalent damping, within 1 % (the Jacobian at v = 0 would give the smoothing
    slope F_c/v_smooth instead)."""
    from hydrodesign.core.trim import trim
    from hydrodesign.diagnosis import build_extended, nominal_model_text

    text = nominal_model_text(read_campaign("../shared/data/example_c"))
    dae, start = build_extended(text, "coulomb", ["coulomb-friction"])
    f_c = start["actuator.F_coulomb"]
    f = np.array([2.0, 6.0, 15.0])
    pts = [FitPoint("r", out, float(fk), 1.0 + 0j, 0.01, "actuator", 0.575,
                    velocity_amplitude=v_amp) for out in ("x_p", "dp") for fk in f]
    g = GreyBoxFit(dae, pts, ["actuator.E"]).at_start().model_gain
    # the describing function of the model's smoothed sign v/√(v² + v_s²) by adaptive
    # quadrature (the relay's 4F_c/(πV) for V ≫ v_s)
    from scipy.integrate import quad

    v_s = dae.parameter_value("actuator.v_smooth")
    n_c = quad(lambda th: f_c * math.sin(th) ** 2 / math.sqrt(
        (v_amp * math.sin(th)) ** 2 + v_s ** 2), 0.0, 2 * math.pi, limit=200)[0] / math.pi
    relay = 4.0 * f_c / (math.pi * v_amp)
    # the smoothing lowers the DF by O((v_s/V)² ln(V/v_s)) below the relay's
    assert relay * (1.0 - (v_s / v_amp) ** 2 * math.log(v_amp / v_s)) < n_c < relay
    visc, _ = build_extended(text, "viscous", [])
    lin = visc.with_parameters(**{"actuator.b": visc.parameter_value("actuator.b") + n_c})
    at = {"actuator.x": 0.575, "actuator.F_ext": 0.0}
    ss = linearise(lin, trim(lin, at=at, free=["valve.u"]), inputs=["valve.u"],
                   outputs=["actuator.x", "actuator.dp"])
    ref = np.concatenate([bode(ss, "valve.u", o, f).h for o in ("actuator.x", "actuator.dp")])
    np.testing.assert_allclose(g, ref, rtol=0.01)
    # and the describing function matters here: the plain viscous model is far off
    ss0 = linearise(visc, trim(visc, at=at, free=["valve.u"]), inputs=["valve.u"],
                    outputs=["actuator.x"])
    assert np.max(np.abs(bode(ss0, "valve.u", "actuator.x", f).h / ref[:3] - 1)) > 0.05


def test_one_nlp_refits_other_targets_and_holds_parameters():
    """The solver of a fit is reused for other measured gains at the same points
    (``solve(points=...)``) and with fitted parameters held (``solve(fixed=...)``): on the
    exact FRFs of two "rigs" (linearise + bode, E −10 %, M +5 %; then E +10 %, M −5 %) the
    reused NLP recovers each rig's E and M (exact data: within 0.1 %), and with M held at
    the second rig's value it fits E alone, reports E only and a model with M at the held
    value. Warm-started (``solve(warm=...)``) from the first rig's optimum it recovers the
    second rig; from the second rig's values it needs fewer Ipopt iterations than from the
    start. Fitting a point set other than the fit's own is refused."""
    from hydrodesign.core.trim import trim
    from hydrodesign.diagnosis import build_extended, nominal_model_text

    text = nominal_model_text(read_campaign("../shared/data/example_c"))
    nom, _ = build_extended(text, "nominal", [])
    E0, M0 = nom.parameter_value("actuator.E"), nom.parameter_value("actuator.M")
    f = np.geomspace(2.0, 40.0, 6)
    at = {"actuator.x": 0.575, "actuator.F_ext": 0.0}

    def points(E: float, M: float) -> list[FitPoint]:
        rig_ = nom.with_parameters(**{"actuator.E": E, "actuator.M": M})
        ss = linearise(rig_, trim(rig_, at=at, free=["valve.u"]), inputs=["valve.u"],
                       outputs=["actuator.x", "actuator.dp"])
        return [FitPoint("r", out, float(fk), complex(h), 0.01, "actuator", 0.575)
                for out, name in (("x_p", "actuator.x"), ("dp", "actuator.dp"))
                for fk, h in zip(f, bode(ss, "valve.u", name, f).h, strict=True)]

    first, second = points(0.9 * E0, 1.05 * M0), points(1.1 * E0, 0.95 * M0)
    fit = GreyBoxFit(nom, first, ["actuator.E", "actuator.M"])
    res = fit.solve()
    assert res.converged, res.status
    assert res.params["actuator.E"] == pytest.approx(0.9 * E0, rel=1e-3)
    assert res.params["actuator.M"] == pytest.approx(1.05 * M0, rel=1e-3)
    res2 = fit.solve(points=second)
    assert res2.converged, res2.status
    assert res2.params["actuator.E"] == pytest.approx(1.1 * E0, rel=1e-3)
    assert res2.params["actuator.M"] == pytest.approx(0.95 * M0, rel=1e-3)
    held = fit.solve(points=second, fixed={"actuator.M": 0.95 * M0})
    assert held.converged, held.status
    assert set(held.params) == {"actuator.E"} and set(held.uncertainty) == {"actuator.E"}
    assert held.params["actuator.E"] == pytest.approx(1.1 * E0, rel=1e-3)
    assert held.fitted_dae.parameter_value("actuator.M") == pytest.approx(0.95 * M0)
    # started from the first rig's optimum (``solve(warm=...)``) it still finds the second
    # rig; started at the second rig's own values it is already there
    warm = fit.solve(points=second, warm=res.params)
    assert warm.converged, warm.status
    assert warm.params["actuator.E"] == pytest.approx(1.1 * E0, rel=1e-3)
    assert warm.params["actuator.M"] == pytest.approx(0.95 * M0, rel=1e-3)
    there = fit.solve(points=second, warm={"actuator.E": 1.1 * E0, "actuator.M": 0.95 * M0})
    assert there.converged and there.iterations < res2.iterations, \
        (there.iterations, res2.iterations)
    with pytest.raises(ValueError, match="fit's own"):
        fit.solve(points=second[1:])


# ---- limit cycles of the step runs (issue 4, item 6) ----------------------------------------
def test_sustained_oscillation_is_told_from_a_ring_out():
    """A limit cycle (constant amplitude) is found with its frequency and amplitude through
    noise, a slow drift and a decaying ring-out at another frequency; a ring-out alone (ζ =
    0.05, a stable loop after a step) and noise alone are not sustained oscillations."""
    from hydrodesign.identification.validate import sustained_oscillation

    t = np.arange(0.0, 1.5, 1 / 2000)
    rng = np.random.default_rng(5)
    noise = 0.05 * rng.standard_normal(t.size)
    w_ring = 2 * np.pi * 7.0
    ring = 2.0 * np.exp(-0.05 * w_ring * t) * np.sin(w_ring * t)
    cycle = 1.3 * np.sin(2 * np.pi * 10.93 * t + 0.4)
    found = sustained_oscillation(t, cycle + ring + noise + 0.2 * t, 0.0)
    assert found is not None
    assert found.frequency_hz == pytest.approx(10.93, rel=3e-3)  # the ring-out biases it
    assert found.amplitude == pytest.approx(1.3, rel=0.02)
    assert sustained_oscillation(t, ring + noise, 0.0) is None
    assert sustained_oscillation(t, noise, 0.0) is None
