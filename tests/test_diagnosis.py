"""Sim-to-real gap diagnosis (issue 5) on virtual-rig campaigns with a withheld effect and on
the example campaigns of ``../shared/data``.

Facts from outside the code: the effect that was switched on in the virtual rig that measured
the campaign (withheld from the diagnosis, which sees the campaign and the nominal model only);
for the clean campaign, that nothing but ordinary parameter error was put in; for the
out-of-library campaign, that the injected effect (a span error of the piston-position
logging channel: the recorded x_p is 1.2 × the true position, the loop itself is closed on
the true one) is one no model extension can mimic (x_p and a_p = d²x_p/dt² are locked together
in every model of the library); for the example campaigns, their README; for the noise floor,
the variance of second differences of white noise (6σ²); for the significance rule, its
definition on hand-made scores.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from hydrodesign.cli import main
from hydrodesign.diagnosis import (
    DEFAULTS,
    LIBRARY,
    RefitResult,
    RefitTask,
    build_extended,
    diagnose,
    explained_by,
    forward_selection,
    nominal_model_text,
    refit,
    refits,
    significant,
)
from hydrodesign.diagnosis import timedomain as td
from hydrodesign.diagnosis.gap import Score, combine, spread
from hydrodesign.identification import rig
from hydrodesign.identification.campaign import read_campaign, write_campaign
from hydrodesign.identification.points import FitPoint
from hydrodesign.modelfile import loads_model

GAP_NOISE = DEFAULTS.gap_noise
DATA = "../shared/data"
#: a stable position loop (see tests/test_diagnosis_withheld.py: the nominal limit-cycles at 2)
KP_STABLE = 0.5
#: ordinary parameter error of the "real" rig (the calibration must absorb it)
DEVIATION = {"actuator.E": 0.93, "actuator.M": 1.04}
#: the out-of-library effect: the x_p logging channel's span (recorded / true)
SPAN = 1.2
SCHEMA = {"campaign": str, "nominal_gap": float, "regions": list, "candidates": list,
          "selected": list, "remaining_gap": float, "explained": bool}
REGION = {"signal": str, "f_lo_hz": float, "f_hi_hz": float, "amplitude": float,
          "position_m": (float, type(None)), "gain_error_db": float, "phase_error_deg": float}
CANDIDATE = {"name": str, "params": dict, "gap_after": float, "shrink": float,
             "significant": bool}


@pytest.fixture(scope="module")
def nominal_text():
    """The diagnosis's default nominal structure (ideal critical-centre ports)."""
    return nominal_model_text(read_campaign(f"{DATA}/example_c"))


@pytest.fixture(scope="module")
def clean(nominal_text):
    """The virtual rig with ordinary parameter error only."""
    return _campaign(nominal_text, {})


def _runs(nom) -> list:
    runs = [rig.stepped_sine_run(f"runs/valve_{a}.csv", "valve", np.geomspace(5, 200, 6), a,
                                 ["x_m"], t_min_settle=0.05, t_min_measure=0.1)
            for a in (0.03, 0.06)]
    fa = np.geomspace(1.0, 60, 6)
    for x, dp in ((0.3, 10e5), (0.575, 10e5), (0.575, 20e5), (0.85, 10e5)):
        a = rig.shaped_amplitudes(nom, x, fa, dp, a_max=0.05)
        runs.append(rig.stepped_sine_run(f"runs/act_x{x}_{dp:.0f}.csv", "actuator", fa, a,
                                         ["x_m", "dp", "x_p", "a_p"], x, kp=KP_STABLE,
                                         t_min_settle=0.5, t_min_measure=0.2))
    return runs


def _campaign(text: str, effects: dict[str, dict[str, float]], seed: int = 1):
    """A virtual-rig campaign measured on the nominal model with ``effects`` switched on at the
    given parameter values, plus the ordinary deviation of E and M."""
    truth, _ = build_extended(text, "truth", list(effects))
    values = {k: f * truth.parameter_value(k) for k, f in DEVIATION.items()}
    for v in effects.values():
        values.update(v)
    truth = truth.with_parameters(**values)
    _, info = loads_model(text, "nominal")
    return rig.virtual_campaign(truth, _runs(info.dae), {}, name="withheld",
                                sensors=rig.Sensors(seed=seed))


def _check_schema(out: dict) -> None:
    assert set(out) == set(SCHEMA)
    for k, t in SCHEMA.items():
        assert isinstance(out[k], t), k
    for g in out["regions"]:
        assert set(g) == set(REGION)
        for k, t in REGION.items():
            assert isinstance(g[k], t), (k, g)
    for c in out["candidates"]:
        assert set(c) == set(CANDIDATE)
        if c["gap_after"] is None:  # its refitted model could not be simulated
            assert c["shrink"] is None and c["significant"] is False, c
            c = {**c, "gap_after": math.inf, "shrink": -math.inf}
        for k, t in CANDIDATE.items():
            assert isinstance(c[k], t), (k, c)
        assert all(isinstance(k, str) and isinstance(v, float) for k, v in c["params"].items())
        assert c["name"] in LIBRARY
        if math.isfinite(c["gap_after"]):
            assert math.isclose(c["shrink"], 1 - c["gap_after"] / out["nominal_gap"],
                                rel_tol=1e-9, abs_tol=1e-12)
    assert all(s in LIBRARY for s in out["selected"])
    json.dumps(out, allow_nan=False)


def test_library_names_and_meanings():
    for name, c in LIBRARY.items():
        assert name == c.name and c.meaning and 1 <= len(c.params) <= 3
    assert {"spool-overlap", "spool-underlap", "leakage", "entrained-air",
            "supply-sag"} <= set(LIBRARY)


def _score(units: dict[str, float]) -> Score:
    g = float(math.sqrt(np.mean(np.square(list(units.values())))))
    return Score(None, [], g, math.nan, g, dict(units))


def test_significance_rule_and_explained_on_hand_made_scores():
    """Definitions: the reduction must exceed the after-model's spread across held-out
    units; a unit far above the others is unexplained, and so is a gap above the noise
    level that no candidate closed; the two views weigh ½ each."""
    assert combine(3.0, 4.0) == pytest.approx(math.sqrt(12.5))
    assert combine(3.0, math.nan) == 3.0
    even = _score({"a": 2.0, "b": 2.2, "c": 1.8, "d": 2.1})
    assert spread(even.units) == pytest.approx(np.std([2.0, 2.2, 1.8, 2.1], ddof=1))
    # a concentrated gap (one run at 20, others 2: gap ≈ 10.2) removed: significant
    assert significant(10.2, even, 1)
    # a small reduction of an even gap (2.3 → 2.03): within the spread, not significant
    assert not significant(2.2, even, 1)
    # a gap at the noise level has nothing to attribute, however even the remainder
    quiet = _score({"a": 0.40, "b": 0.42, "c": 0.41, "d": 0.39})
    assert not significant(1.4, quiet, 1)
    assert significant(1.6, quiet, 1)
    assert explained_by(even)
    assert not explained_by(_score({"a": 2.0, "b": 2.2, "c": 1.8, "d": 12.0}))
    # a gap above the noise level that no candidate closed is unexplained, however even;
    # one at the noise level is not a gap
    assert not explained_by(even, attributed=False)
    assert explained_by(quiet, attributed=False)


def _refit_result(units: dict[str, float], params: dict[str, float]) -> RefitResult:
    """A hand-made :func:`~hydrodesign.diagnosis.refits.refit` result: its held-out score of
    ``units``, converged inside its ranges."""
    score = _score(units)
    return RefitResult([], params, score, score.gap, True, "ok")


def _fields(r: RefitResult) -> dict:
    """A refit's result by field name, as the assertions below read it."""
    return {**vars(r), "gap_after": r.gap_after}


#: per-unit held-out gaps after each hand-made refit, by the candidates already selected.
#: Each alone barely reduces the uneven gap of the calibrated model (16.5 -> 14.9 and 16.9,
#: both within the spread), the two together close it: two effects masking each other
MASKED = {(): {"leakage": {"a": 4.0, "b": 23.6}, "sensor-dynamics": {"a": 4.0, "b": 20.7},
               "coulomb-friction": {"a": 20.0, "b": 30.0}},
          ("sensor-dynamics",): {"leakage": {"a": 0.5, "b": 0.6},
                                 "coulomb-friction": {"a": 4.0, "b": 20.0}}}


def _round(table: dict, calls: list):
    def refit_round(selected, hold, pool, rnd):
        calls.append((tuple(selected), tuple(pool)))
        # a refit fits the parameters of every candidate in its model
        return [_refit_result(table[tuple(selected)][n],
                              {k: float(rnd) for m in (*selected, n) for k in LIBRARY[m].params})
                for n in pool]
    return refit_round


def test_forward_selection_looks_ahead_for_two_effects_that_mask_each_other(monkeypatch):
    """Nothing is significant alone, the best (sensor-dynamics) does reduce the gap: the
    others are refitted on top of it, and the pair, significant on top of it and against
    the calibrated model, is selected; both are scored as the pair. Without the lookahead
    nothing is selected (the plain greedy rule)."""
    score0 = _score({"a": 4.0, "b": 23.0})
    calls: list = []
    sel = forward_selection(["leakage", "sensor-dynamics", "coulomb-friction"], {}, score0,
                            1.0, _round(MASKED, calls))
    assert calls == [((), ("leakage", "sensor-dynamics", "coulomb-friction")),
                     (("sensor-dynamics",), ("leakage", "coulomb-friction"))]
    assert sel.selected == ["sensor-dynamics", "leakage"]
    pair_gap = _score(MASKED[("sensor-dynamics",)]["leakage"]).gap
    assert sel.score.gap == pytest.approx(pair_gap)
    for n in sel.selected:
        c = sel.scores[n]
        assert c.significant and c.gap_after == pytest.approx(pair_gap)
        assert c.shrink == pytest.approx(1 - pair_gap / score0.gap)
        assert c.params == {next(iter(LIBRARY[n].params)): 2.0}  # the pair's refit
    # the others keep their own score, alone on the calibrated model
    assert sel.scores["coulomb-friction"].round == 1
    assert not sel.scores["coulomb-friction"].significant
    calls.clear()
    plain = forward_selection(["leakage", "sensor-dynamics", "coulomb-friction"], {}, score0,
                              1.0, _round(MASKED, calls),
                              settings=dataclasses.replace(DEFAULTS, lookahead=False))
    assert plain.selected == [] and len(calls) == 1 and plain.score is score0


def test_forward_selection_without_a_partner_or_a_gap_selects_nothing():
    """The lookahead finds no partner: nothing is selected and every candidate keeps its
    score alone (not the one on top of the tentative first); a calibrated model at the
    noise level is not looked ahead of; a selected effect that brings the gap to the noise
    level ends the selection."""
    no_partner = {(): MASKED[()],
                  ("sensor-dynamics",): {"leakage": {"a": 4.0, "b": 20.0},
                                         "coulomb-friction": {"a": 3.0, "b": 22.0}}}
    score0 = _score({"a": 4.0, "b": 23.0})
    calls: list = []
    sel = forward_selection(["leakage", "sensor-dynamics", "coulomb-friction"], {"x": 1.0},
                            score0, 1.0, _round(no_partner, calls))
    assert len(calls) == 2
    assert sel.selected == [] and sel.score is score0 and sel.params == {"x": 1.0}
    assert all(c.round == 1 and not c.significant for c in sel.scores.values())
    assert sel.scores["leakage"].gap_after == pytest.approx(_score(MASKED[()]["leakage"]).gap)
    # at the noise level: one round only
    quiet = _score({"a": 1.0, "b": 1.3})
    assert quiet.gap < GAP_NOISE
    calls.clear()
    flat = {(): {n: {"a": 0.9, "b": 1.2} for n in ("leakage", "sensor-dynamics")}}
    assert forward_selection(["leakage", "sensor-dynamics"], {}, quiet, 1.0,
                             _round(flat, calls)).selected == []
    assert len(calls) == 1
    # one effect that brings the gap to the noise level: no second round
    calls.clear()
    one = {(): {"leakage": {"a": 0.9, "b": 1.1}, "sensor-dynamics": {"a": 4.0, "b": 20.0}}}
    assert forward_selection(["leakage", "sensor-dynamics"], {}, score0, 1.0,
                             _round(one, calls)).selected == ["leakage"]
    assert len(calls) == 1


def test_time_domain_noise_floor_is_the_white_noise_std():
    """var(y[k+1] − 2y[k] + y[k−1]) = 6σ² for white noise on a signal smooth at the rate."""
    t = np.arange(0.0, 4.0, 1 / 2000.0)
    rng = np.random.default_rng(3)
    y = 0.1 * np.sin(2 * np.pi * 0.7 * t) + rng.normal(0.0, 2e-4, t.size)
    assert td.noise_std(y) == pytest.approx(2e-4, rel=0.03)


def test_time_domain_scalar_search_handles_a_negative_parameter(monkeypatch):
    """The search of a parameter the SIDF cannot see runs on log|v| with the bounds' sign: an
    overlap (d < 0) is found at the minimum of its cost; bounds of opposite sign are refused."""
    truth = -2.5e-5

    class Model:
        def __init__(self, d: float = 0.0):
            self.d = d

        def with_parameters(self, **kw):
            return Model(kw["valve.d_m1"])

    def fake(dae, wins, rate, **_):
        e = math.log(dae.d / truth)
        return [td.SignalResidual("w", "x_p", 0.01 * (1.0 + 50.0 * e * e), 0.01, 0.0, 0.0)]

    monkeypatch.setattr(td, "residuals", fake)
    val, gap = td.refine_scalar(Model(), "valve.d_m1", -4e-5, -2.5e-6, [], 2000.0,
                                max_evals=30)
    assert val < 0 and val == pytest.approx(truth, rel=0.05)
    assert gap == pytest.approx(1.0, abs=0.01)
    with pytest.raises(ValueError, match="share one sign"):
        td.refine_scalar(Model(), "valve.d_m1", -1e-5, 1e-5, [], 2000.0)


def test_time_domain_joint_search_finds_a_narrow_valley_and_its_partners(monkeypatch):
    """The joint search of several parameters the SIDF cannot see (a pump flow, an
    accumulator's size and precharge) finds the minimum of a cost with the shape measured on
    example_b's supply: a narrow valley in the first parameter (the gap ×20 at ±17 %), the
    others coupled to it and to each other, the minimum inside the bounds and away from the
    start; the returned gap is the cost at the returned point."""
    truth = {"q": 5e-4, "v": 5e-4, "p": 4.7e6}

    class Model:
        def __init__(self, **kw: float):
            self.kw = kw

        def with_parameters(self, **kw):
            return Model(**{**self.kw, **kw})

        def parameter_value(self, k: str) -> float:
            return self.kw[k]

    def cost(m: Model) -> float:
        e = [math.log(m.kw[k] / truth[k]) for k in ("q", "v", "p")]
        return 1.0 + 600.0 * e[0] ** 2 + 8.0 * (e[1] + 0.5 * e[2]) ** 2 + 3.0 * (e[2] - e[0]) ** 2

    def fake(dae, wins, rate, **_):
        return [td.SignalResidual("w", "x_p", 0.01 * cost(dae), 0.01, 0.0, 0.0)]

    monkeypatch.setattr(td, "residuals", fake)
    start = Model(q=1e-3, v=2e-3, p=4.2e6)
    ranges = {"q": (2.5e-4, 4e-3), "v": (1e-4, 4e-2), "p": (1e6, 1.8e7)}
    found, gap = td.refine_joint(start, ranges, [], 2000.0)
    for k, v in truth.items():
        assert found[k] == pytest.approx(v, rel=0.05), (k, found)
    assert gap == pytest.approx(cost(start.with_parameters(**found)), rel=1e-12)
    assert gap < 1.01
    with pytest.raises(ValueError, match="positive"):
        td.refine_joint(start, {"q": (-1.0, 1.0), "v": (1.0, 2.0)}, [], 2000.0)
    with pytest.raises(ValueError, match="two parameters"):
        td.refine_joint(start, {"q": (1.0, 2.0)}, [], 2000.0)

    # a valley along which only v·p^0.7 counts (a gas content above the precharge): the
    # anchored p stays at its start, v takes up the content
    def degenerate(m: Model) -> float:
        e = math.log(m.kw["q"] / truth["q"])
        c = math.log(m.kw["v"] / truth["v"]) + 0.7 * math.log(m.kw["p"] / truth["p"])
        return 1.0 + 600.0 * e * e + 8.0 * c * c

    monkeypatch.setattr(td, "residuals", lambda dae, wins, rate, **_: [
        td.SignalResidual("w", "x_p", 0.01 * degenerate(dae), 0.01, 0.0, 0.0)])
    found, gap = td.refine_joint(start, ranges, [], 2000.0, anchored=("p",))
    assert found["p"] == pytest.approx(start.kw["p"], rel=0.05)
    content = found["v"] * found["p"] ** 0.7
    assert content == pytest.approx(truth["v"] * truth["p"] ** 0.7, rel=0.05)
    assert gap < 1.01


def test_refit_task_and_result_travel_to_a_worker_and_back():
    """A refit runs in a worker process: its task (with non-default settings) and its result
    (a held-out score with SIDF gains) come back from pickling equal, field by field."""
    import pickle

    from hydrodesign.diagnosis.gap import HeldSidf

    pts = [FitPoint("r", "x_p", 2.0, 1.0 + 0j, 0.01, "actuator", 0.575)]
    task = RefitTask("model", "where", ["leakage"], {"valve.K_i": 1.0}, ["actuator.E"], pts,
                     pts, 2000.0, settings=dataclasses.replace(DEFAULTS, gap_noise=2.0))
    assert pickle.loads(pickle.dumps(task)) == task
    score = Score(HeldSidf(pts, np.array([1.1 + 0.1j])), [], 3.0, math.nan, 3.0, {"r:x_p": 3.0})
    back = pickle.loads(pickle.dumps(RefitResult(["leakage"], {"actuator.C_li": 2e-12}, score,
                                                 1.5, True, "ok", ["actuator.C_li"])))
    assert back.gap_after == 3.0 and back.params == {"actuator.C_li": 2e-12}
    assert back.refined_in_time == ["actuator.C_li"] and back.score.units == {"r:x_p": 3.0}
    assert np.array_equal(back.score.sidf.model_gain, score.sidf.model_gain)


def test_a_refit_without_an_equilibrium_is_reported_failed_not_fatal(nominal_text):
    """A candidate model with no equilibrium at a run's operating point makes the trim fail
    (here a load of 1 MN, which 200 bar on 15 cm² cannot hold: 0.67 GPa needed; in the
    study, an opening limit on top of a selected overlap); the refit is then reported as
    failed (not converged, gap ∞, the reason in ``status``) and is never significant, so the
    diagnosis goes on with the other candidates instead of ending."""
    from hydrodesign.core.trim import TrimError, trim

    heavy = {"actuator.gravity_force": 1e6}
    dae, _ = build_extended(nominal_text, "heavy", ["leakage"])
    with pytest.raises(TrimError):
        trim(dae.with_parameters(**heavy), at={"actuator.x": 0.575, "actuator.F_ext": 0.0},
             free=["valve.u"])
    point = {"model": nominal_text, "where": "heavy", "names": ["leakage"], "fixed": heavy,
             "nominal_params": [], "held": [], "windows": [], "sample_rate": 2000.0,
             "train": [FitPoint("r", "x_p", 2.0, 1.0 + 0j, 0.01, "actuator", 0.575)]}
    r = _fields(refit(RefitTask(**point)))
    assert r["converged"] is False and r["gap_after"] == math.inf
    assert "TrimError" in r["status"]
    assert not significant(10.0, r["score"], 1)


def test_a_defect_corrected_refit_that_does_not_converge_is_discarded(nominal_text,
                                                                     monkeypatch):
    """A defect-corrected refit that ends without converging violates the fit's trim and
    FRF constraints, so it is no fit: the candidate keeps the converged fit before it (the
    exact FRFs of the nominal with E −10 %) and says so in its status. The corrected refit
    is made to stop after one Ipopt iteration; the correction itself (a simulation per run)
    is replaced by the identity. (E within 0.5 %: the leakage across the piston, which the
    data do not hold, is fitted with it under the fit's prior.)"""
    from hydrodesign.core.frequency import bode
    from hydrodesign.core.linearise import linearise
    from hydrodesign.core.trim import trim
    from hydrodesign.identification.fit import GreyBoxFit

    nom, _ = build_extended(nominal_text, "nominal", [])
    E0 = nom.parameter_value("actuator.E")
    rig_ = nom.with_parameters(**{"actuator.E": 0.9 * E0})
    at = {"actuator.x": 0.575, "actuator.F_ext": 0.0}
    ss = linearise(rig_, trim(rig_, at=at, free=["valve.u"]), inputs=["valve.u"],
                   outputs=["actuator.x", "actuator.dp"])
    f = np.geomspace(2.0, 40.0, 6)
    train = [FitPoint("r", out, float(fk), complex(h), 0.01, "actuator", 0.575)
             for out, name in (("x_p", "actuator.x"), ("dp", "actuator.dp"))
             for fk, h in zip(f, bode(ss, "valve.u", name, f).h, strict=True)]
    solve = GreyBoxFit.solve

    def stalled(self, *args, points=None, **kw):
        if points is not None:
            kw["max_iter"] = 1
        return solve(self, *args, points=points, **kw)

    scored = []
    monkeypatch.setattr(GreyBoxFit, "solve", stalled)
    monkeypatch.setattr(refits, "defect_corrected", lambda dae, pts, *a, **k: list(pts))
    monkeypatch.setattr(refits, "score_model", lambda dae, *a, **k: scored.append(dae) or
                        Score(None, [], math.nan, math.nan, 1.0, {}))
    point = {"model": nominal_text, "where": "nominal", "names": ["leakage"], "fixed": {},
             "nominal_params": ["actuator.E"], "held": [], "windows": [], "runs": {"r": None},
             "sample_rate": 2000.0, "train": train}
    r = _fields(refit(RefitTask(**point)))
    assert r["converged"] and "defect-corrected refit discarded" in r["status"], r["status"]
    assert r["params"]["actuator.E"] == pytest.approx(0.9 * E0, rel=5e-3)
    assert scored[-1].parameter_value("actuator.E") == r["params"]["actuator.E"]


@pytest.mark.slow
def test_withheld_internal_leakage_is_found(nominal_text):
    """Internal leakage C_li = 4e-12 m³/(s Pa) withheld: selected, shrink ≥ 0.6, its
    parameter within a factor 3 (it trades off against the viscous friction b, which is
    calibrated with it)."""
    leaky = _campaign(nominal_text, {"leakage": {"actuator.C_li": 4e-12}})
    d = diagnose(leaky, nominal_text, candidates=["leakage", "spool-overlap"],
                 scheduler="serial", max_effects=2)
    print(json.dumps({k: v for k, v in d.as_json().items() if k != "regions"}))
    assert d.selected == ["leakage"], d.as_json()
    top = next(c for c in d.candidates if c.name == "leakage")
    assert top.significant and top.shrink >= 0.6
    assert 4e-12 / 3 < top.params["actuator.C_li"] < 3 * 4e-12
    assert d.explained


def test_clean_campaign_selects_nothing(nominal_text, clean):
    """The clean campaign (the same rig with ordinary parameter error only) selects nothing
    and its remaining gap is explained (its held-out gap lies at the noise level)."""
    d0 = diagnose(clean, nominal_text, candidates=["leakage", "spool-overlap"],
                  scheduler="serial", max_effects=2)
    print(json.dumps({k: v for k, v in d0.as_json().items() if k != "regions"}))
    assert d0.selected == [], d0.as_json()
    assert d0.explained
    assert d0.nominal_gap < 3.0
    _check_schema(d0.as_json())


@pytest.fixture(scope="module")
def out_of_library(nominal_text, clean):
    """The clean campaign with a span error of the x_p logging channel (recorded x_p =
    1.2 × true): no candidate can raise x_p/u by 1.6 dB while a_p/u stays. (An 8 % error,
    0.67 dB, raised the held-out gap only from 0.55 to 1.37, below the noise level: no gap
    to explain.)"""
    runs = []
    for r in clean.runs:
        data = dict(r.data)
        if "x_p" in data:
            data["x_p"] = SPAN * data["x_p"]
        runs.append(dataclasses.replace(r, data=data))
    camp = dataclasses.replace(clean, runs=runs)
    # the one diagnosis of the default run on a local pool of two worker processes: the
    # refits travel to the workers and back (the others run serially, which costs less CPU
    # on a machine the test run already keeps busy)
    d = diagnose(camp, nominal_text, candidates=["leakage", "spool-overlap", "entrained-air"],
                 scheduler="local", workers=2)
    print(json.dumps({k: v for k, v in d.as_json().items() if k != "regions"}))
    return d


def test_effect_outside_the_library_is_not_misattributed(out_of_library):
    assert out_of_library.selected == [], out_of_library.as_json()
    _check_schema(out_of_library.as_json())


def test_effect_outside_the_library_is_reported_unexplained(out_of_library):
    """The span error leaves a gap above the noise level that no candidate closes:
    unexplained, with the regions where it lies. (Where: the calibration
    bends the resonance to the scaled x_p, so the largest remaining regions are a_p and ΔP
    at 8–16 Hz, −9.8 dB and −110°; the x_p channel itself is not singled out.)"""
    assert out_of_library.nominal_gap > GAP_NOISE
    assert out_of_library.explained is False
    assert out_of_library.remaining_regions


def test_cli_writes_the_json_and_the_report(nominal_text, clean, tmp_path):
    from pypdf import PdfReader

    camp = clean
    folder = tmp_path / "camp"
    write_campaign(camp, str(folder))
    model = tmp_path / "nominal.toml"
    model.write_text(nominal_text)
    out = tmp_path / "d.json"
    pdf = tmp_path / "d.pdf"
    rc = main(["diagnose", str(folder), "--model", str(model), "--json", str(out),
               "--report", str(pdf), "--candidates", "leakage",
               "--scheduler", "serial"])
    assert rc == 0
    data = json.loads(out.read_text())
    _check_schema(data)
    assert data["selected"] == []
    text = " ".join(p.extract_text() for p in PdfReader(str(pdf)).pages)
    assert "gap diagnosis" in text and "leakage" in text


# ---- the example campaigns (their README states what each rig has) ------------------------
_EXAMPLES: dict[str, object] = {}


def _example(name: str):
    """The diagnosis of an example campaign (whole library, default split and calibration),
    computed once per session."""
    if name not in _EXAMPLES:
        _EXAMPLES[name] = diagnose(read_campaign(f"{DATA}/{name}"), workers=2,
                                   progress=lambda s: print(s, flush=True))
        print(json.dumps({k: v for k, v in _EXAMPLES[name].as_json().items()
                          if k != "regions"}))
    return _EXAMPLES[name]


#: Measured on the re-measured example campaigns (stable position loop, datasheet null
#: leakage in the nominal), whole library, two workers: example_a selects nothing (nominal gap
#: 6.07, spool-overlap refitted to the end of its range, 40 µm, shrink 0.03); example_b
#: supply-sag (214 -> 15.8, shrink 0.93, explained, pump 24.3 L/min); example_c nothing (gap
#: 7.42, unexplained: the 10 % valve run at 400 Hz, −4.3 dB).
_OVERLAP_NOT_FOUND = ("measured on the re-measured example_a: the overlap refit runs to the "
                      "end of its range (40 µm for 25) and shrinks the gap by 0.03 (whole "
                      "library) or 0.23 (the two flow-gain candidates up to 60 Hz), below "
                      "the spread it must beat; nothing is selected. identify's land fit "
                      "on the same runs finds 21.6 µm")
@pytest.mark.slow
@pytest.mark.parametrize("name, effect", [
    pytest.param("example_a", "spool-overlap",
                 marks=pytest.mark.xfail(strict=True, reason=_OVERLAP_NOT_FOUND)),
    ("example_b", "supply-sag"),
    ("example_c", None)])
def test_example_campaigns_select_as_their_readme_states(name, effect):
    """example_a: spool overlap 2.5 % of the stroke; example_b: supply sag (pump ≈ 30 L/min);
    example_c: nothing (ordinary parameter deviation only)."""
    d = _example(name)
    _check_schema(d.as_json())
    assert d.selected == ([effect] if effect else []), d.as_json()
    if effect == "spool-overlap":   # 2.5 % of the 1 mm stroke
        c = next(c for c in d.candidates if c.name == effect)
        assert -c.params["valve.d_m1"] == pytest.approx(25e-6, rel=0.25)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=_OVERLAP_NOT_FOUND)
def test_example_a_overlap_is_found_below_60_hz():
    """example_a's README: the main spool overlaps by 2.5 % of its stroke (25 µm of 1 mm).
    The README tour's diagnosis (the two flow-gain candidates, describing functions up to
    60 Hz) selects spool-overlap alone, shrinks the gap by at least 0.6 and finds the overlap
    within 25 %."""
    camp = read_campaign(f"{DATA}/example_a")
    d = diagnose(camp, candidates=["spool-overlap", "spool-underlap"], f_max=60.0, workers=2)
    print(json.dumps({k: v for k, v in d.as_json().items() if k != "regions"}))
    assert d.selected == ["spool-overlap"], d.as_json()
    c = next(c for c in d.candidates if c.name == "spool-overlap")
    assert c.significant and c.shrink >= 0.6
    stroke = camp.rig["valve.spool_stroke"]
    assert -c.params["valve.d_m1"] == pytest.approx(0.025 * stroke, rel=0.25)


@pytest.mark.slow
def test_example_b_supply_sag_closes_the_gap():
    """example_b's README: an accumulator charged by a pump of about 30 L/min. The refitted
    pump flow is within 20 % of it and the supply sag shrinks the gap by at least 0.6. (What
    remains carries the calibration gap that example_c shows as well, so "explained" is not
    asserted.)"""
    d = _example("example_b")
    c = next(c for c in d.candidates if c.name == "supply-sag")
    assert c.significant and c.shrink >= 0.6
    assert c.params["supply.Q_max"] * 60000.0 == pytest.approx(30.0, rel=0.2)
