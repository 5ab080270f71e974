"""Candidate effects of the diagnosis (issue 5): each builds, trims, linearises and simulates on
the default nominal structure, and the diagnosis finds an effect withheld from it on
virtual-rig campaigns.

Facts from outside the code: the steady state is an equilibrium (a simulation started there
stays there); the first-order sensor lag 1/(1 + jω/ω_c) (Doebelin §3.3); the static deflection
of a spring base −F/k_b (Hooke); no flow force with blocked ports (no flow through the lands);
the oil volume of the lines-as-volume model kept by the lumped lines (same static
compliance); and, for the withheld checks, the effects that were switched on in the virtual
rig that measured the campaign, which the diagnosis does not see.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np
import pytest

from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.core.simulate import simulate
from hydrodesign.core.trim import trim
from hydrodesign.diagnosis import LIBRARY, Diagnosis, build_extended, diagnose
from hydrodesign.diagnosis import nominal_model_text as diagnosis_nominal
from hydrodesign.diagnosis.candidates import _flow_force_gain
from hydrodesign.identification import rig
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.modelfile import loads_model

DATA = "../shared/data"
#: the issue's list of candidate names (the JSON vocabulary)
ISSUE_NAMES = {"line-dynamics", "spool-overlap", "spool-underlap", "coulomb-friction",
               "leakage", "entrained-air", "supply-sag", "valve-saturation",
               "sensor-dynamics", "base-compliance", "flow-forces"}
X_OP = 0.575
AT = {"actuator.x": X_OP, "actuator.F_ext": 0.0}
OUTS = ["actuator.dp", "actuator.x", "valve.spool"]


# ---- withheld-effect campaigns ------------------------------------------------------------------
#: ordinary parameter error of the "real" rig (the calibration must absorb it)
DEVIATION = {"actuator.E": 0.93, "actuator.M": 1.04}
#: the withheld effects' values in the virtual rig (SI), functions of the nominal Dae where the
#: scale is the valve's: each well inside its candidate's fitted range
TRUTH: dict[str, dict[str, float | Callable]] = {
    "spool-overlap": {"valve.d_m1": -3e-5},                   # 3 % of the stroke
    "spool-underlap": {"valve.d_m1": 2e-5},                   # 2 % of the stroke
    "leakage": {"actuator.C_li": 6e-12},                      # m^3/(s Pa)
    "entrained-air": {"actuator.alpha_air": 0.012},           # 1.2 % free air at 1 bar
    "supply-sag": {"supply.Q_max": 20.0 / 60000.0,            # 20 L/min pump,
                   "supply.V_0": 1e-2, "supply.p_0": 1.2e7},  # 10 L precharged to 120 bar
    "line-dynamics": {"line_A.length": 6.0},                  # m
    "coulomb-friction": {"actuator.F_coulomb": 400.0},        # N
    "valve-saturation": {"valve.x_m_open": 2e-5},             # 2 % of the stroke
    "flow-forces": {"valve.K_ff": _flow_force_gain(0.6)},     # 60 % of the main-loop rate
    "sensor-dynamics": {"actuator.f_dp_sensor": 40.0},        # Hz
    "base-compliance": {"actuator.k_base": 4e6},              # N/m
}


#: gain of the runs' proportional position loop [1/m]. The nominal actuator's hydraulic mode
#: is lightly damped (ζ ≈ 0.03: ideal critical-centre ports with the valve's laminar null
#: leakage, bearing leakage 3e-13), and a P position loop is stable only below a critical
#: gain of 1.9 1/m (mid-stroke) to 2.1–2.4 1/m (x = 0.3, 0.85 m)
#: (``test_position_loop_of_the_campaigns_is_stable``); at the example campaigns' 2 1/m the
#: loop is at its stability limit (the hydraulic pair's damping below 1 %: the virtual rig
#: rings at the resonance for seconds, or limit-cycles), which would put the ringing, not
#: the withheld effect, into the data
KP_STABLE = 0.5


@dataclasses.dataclass(frozen=True)
class CampaignSize:
    """The runs of a withheld-effect campaign: valve-alone stepped sines (amplitudes,
    frequencies), actuator stepped sines at (piston position, ΔP amplitude target) and,
    optionally, a large-amplitude actuator run at mid-stroke (command amplitude, frequencies;
    one period settling, two measured, as the example campaigns' large run) and a rest
    before the stepped sines of each other actuator run (``rest_s``: the rig holding the
    load, whose means the diagnosis fits, ``core.STATIC_REST``)."""

    valve_amplitudes: Sequence[float]
    valve_hz: Sequence[float]
    actuator_points: Sequence[tuple[float, float]]
    actuator_hz: Sequence[float]
    settle_s: float = 0.5
    measure_s: float = 0.2
    kp: float = KP_STABLE
    large_amplitude: float = 0.0
    large_hz: Sequence[float] = ()
    #: rest before the first segment of each small actuator run [s] (its rest values)
    rest_s: float = 0.0


#: the default run's campaign: one valve run, the actuator at three positions, each beginning
#: at rest (its rest values: the holding command carries the leakage), no large run
TEST_CAMPAIGN = CampaignSize((0.05,), (5.0, 20.0, 80.0, 200.0),
                             ((0.3, 10e5), (0.575, 10e5), (0.85, 10e5)),
                             (2.0, 6.0, 18.0, 50.0), rest_s=0.3)
#: the study's campaign: the structure of the example campaigns of ``../shared/data`` (their
#: README), shortened: valve alone at three amplitudes, the actuator at three ΔP levels at
#: mid-stroke and one level at two other positions, and a large-amplitude run at low
#: frequencies (what shows the large-signal effects: a sagging supply, an opening limit);
#: each small actuator run begins with 0.3 s at rest (the rig holding the load: rest values)
STUDY_CAMPAIGN = CampaignSize((0.02, 0.05, 0.15), tuple(np.geomspace(5.0, 200.0, 6)),
                              ((0.575, 5e5), (0.575, 10e5), (0.575, 20e5), (0.3, 10e5),
                               (0.85, 10e5)),
                              tuple(np.geomspace(1.0, 60.0, 6)), large_amplitude=0.5,
                              large_hz=(0.5, 1.0, 2.0), rest_s=0.3)

#: the entrained-air case's campaign: the study's plus two runs at a ΔP target of 80 bar (at
#: mid-stroke and at x = 0.3). Free air lowers the bulk modulus only where the pressure is
#: low (``components/fluid.effective_bulk_modulus``): at the study's ΔP levels (5–20 bar) the
#: gravity load holds the chambers near 68 and 133 bar, where 1.2 % of air at 1 bar lowers it
#: by about 3.6 and 1 %, one bulk modulus for the data, which the calibration absorbs; the
#: 80-bar runs swing a chamber far below its mean, where the air shows
AIR_CAMPAIGN = dataclasses.replace(STUDY_CAMPAIGN, actuator_points=(
    *STUDY_CAMPAIGN.actuator_points, (0.575, 80e5), (0.3, 80e5)))
#: the campaign of a study case: the study's, but for a case whose effect needs runs it lacks
CASE_CAMPAIGNS: dict[tuple[str, ...], CampaignSize] = {("entrained-air",): AIR_CAMPAIGN}


def study_campaign(case: Sequence[str]) -> CampaignSize:
    """The campaign the study diagnoses ``case`` on (:data:`CASE_CAMPAIGNS`)."""
    return CASE_CAMPAIGNS.get(tuple(case), STUDY_CAMPAIGN)


ALL_CASES: list[tuple[str, ...]] = [(), *[(n,) for n in sorted(TRUTH)],
                                    ("leakage", "sensor-dynamics")]
QUICK_CASES: list[tuple[str, ...]] = [(), ("leakage",), ("leakage", "sensor-dynamics")]


def nominal_model_text() -> str:
    """The nominal model of the rig facts of ``example_c`` (the diagnosis's default nominal
    structure: ideal critical-centre ports) without its datasheet null leakage
    (``valve.internal_leakage``): the study's virtual rig and the sizes of its withheld
    effects were chosen with Merritt's leakage of a 2 µm clearance, 0.4 of the datasheet's."""
    camp = read_campaign(f"{DATA}/example_c")
    del camp.rig["valve.internal_leakage"]
    return diagnosis_nominal(camp)


def campaign_runs(nominal, size: CampaignSize) -> list:
    runs = [rig.stepped_sine_run(f"runs/valve_{a}.csv", "valve", size.valve_hz, a, ["x_m"],
                                 t_min_settle=0.05, t_min_measure=0.1)
            for a in size.valve_amplitudes]
    for x, dp in size.actuator_points:
        a = rig.shaped_amplitudes(nominal, x, size.actuator_hz, dp, a_max=0.05)
        runs.append(rig.stepped_sine_run(f"runs/act_x{x}_{dp:.0f}.csv", "actuator",
                                         size.actuator_hz, a, ["x_m", "dp", "x_p", "a_p"], x,
                                         kp=size.kp, t_min_settle=size.settle_s,
                                         t_min_measure=size.measure_s, t_rest=size.rest_s))
    if size.large_amplitude > 0:
        runs.append(rig.stepped_sine_run("runs/act_large.csv", "actuator", size.large_hz,
                                         size.large_amplitude, ["x_m", "dp", "x_p", "a_p"],
                                         X_OP, kp=size.kp, periods_settle=1, periods_measure=2,
                                         t_min_settle=0.0, t_min_measure=0.0))
    return runs


def withheld_campaign(text: str, effects: Sequence[str], size: CampaignSize, seed: int = 1):
    """A virtual-rig campaign of the nominal model with ``effects`` switched on at their
    :data:`TRUTH` values plus the ordinary :data:`DEVIATION`; the campaign carries nothing of
    the effects (the rig facts are not even in it: the diagnosis gets the nominal model)."""
    _, info = loads_model(text, "nominal")
    truth, _ = build_extended(text, "truth", list(effects))
    values = {k: f * truth.parameter_value(k) for k, f in DEVIATION.items()}
    for n in effects:
        values.update({k: (v(info.dae) if callable(v) else v) for k, v in TRUTH[n].items()})
    truth = truth.with_parameters(**values)
    return rig.virtual_campaign(truth, campaign_runs(info.dae, size), {}, name="withheld",
                                sensors=rig.Sensors(seed=seed))


def diagnose_case(text: str, effects: Sequence[str], size: CampaignSize,
                  scheduler: str | None = None, workers: int | None = None) -> Diagnosis:
    """Generate the case's campaign and diagnose it with the whole library."""
    camp = withheld_campaign(text, effects, size)
    return diagnose(camp, text, scheduler=scheduler, workers=workers)


def problems(d: Diagnosis, injected: Sequence[str]) -> list[str]:
    """What breaks the check of issue 5 (empty: passed): selected = injected, each selected
    effect's shrink ≥ 0.6; with nothing injected, nothing selected."""
    out = []
    if sorted(d.selected) != sorted(injected):
        out.append(f"selected {d.selected}, injected {list(injected)}")
    for c in d.candidates:
        if c.significant and c.shrink < 0.6:
            out.append(f"{c.name} shrink {c.shrink:.3f} < 0.6")
    return out


@pytest.fixture(scope="module")
def nominal_text() -> str:
    return nominal_model_text()


@pytest.fixture(scope="module")
def nominal_ss(nominal_text):
    dae, _ = build_extended(nominal_text, "nominal", [])
    return linearise(dae, trim(dae, at=AT, free=["valve.u"]), inputs=["valve.u"],
                     outputs=OUTS)


@pytest.mark.parametrize("x", [0.3, X_OP, 0.85])
def test_position_loop_of_the_campaigns_is_stable(x, nominal_text):
    """The closed loop u = kp (x_ref − x) of the linearised nominal at the campaigns' piston
    positions: stable at KP_STABLE and, as ``../shared/data/README.md`` states of the rig,
    at the example campaigns' kp = 0.8 1/m with a gain margin of at least 6 dB (stable at
    twice that gain); unstable at mid-stroke at 5 1/m, the gain at which the rig's earlier
    step runs limit-cycled."""
    dae, _ = build_extended(nominal_text, "nominal", [])
    op = trim(dae, at={"actuator.x": x, "actuator.F_ext": 0.0}, free=["valve.u"])
    ss = linearise(dae, op, inputs=["valve.u"], outputs=["actuator.x"])
    for kp in (KP_STABLE, 0.8, 1.6):
        assert max(np.linalg.eigvals(ss.A - kp * ss.B @ ss.C).real) < 0, kp
    if x == X_OP:
        assert max(np.linalg.eigvals(ss.A - 5.0 * ss.B @ ss.C).real) > 0


def test_library_is_the_issues_vocabulary():
    assert set(LIBRARY) == ISSUE_NAMES
    for name, c in LIBRARY.items():
        assert name == c.name and c.meaning and 1 <= len(c.params) <= 3


@pytest.mark.parametrize("name", sorted(ISSUE_NAMES))
def test_candidate_trims_linearises_and_simulates(name, nominal_text, nominal_ss):
    """On the default nominal structure (reduced three-stage valve, actuator with viscous
    friction and bearing leakage, lines as volume, constant supply) with the effect on: the
    trim holds the piston at the operating position, the linear model is finite, and a
    simulation started at the trim stays there (an equilibrium)."""
    dae, start = build_extended(nominal_text, name, [name])
    assert set(start) == set(LIBRARY[name].params)
    op = trim(dae, at=AT, free=["valve.u"])
    ss = linearise(dae, op, inputs=["valve.u"], outputs=OUTS)
    assert np.all(np.isfinite(ss.A)) and np.all(np.isfinite(ss.B))
    assert ss.nstates >= nominal_ss.nstates
    t = np.linspace(0.0, 0.05, 51)
    res = simulate(dae, t, x0=op)
    assert abs(res["actuator.x"][-1] - X_OP) < 1e-6
    assert np.all(np.isfinite(res["actuator.dp"]))
    assert np.ptp(res["actuator.dp"]) < 1e3  # Pa: at rest


def test_sensor_lag_is_first_order(nominal_text, nominal_ss):
    """dp with the transducer lag / dp without = 1/(1 + jf/f_c) at every frequency."""
    dae, st = build_extended(nominal_text, "s", ["sensor-dynamics"])
    ss = linearise(dae, trim(dae, at=AT, free=["valve.u"]), inputs=["valve.u"], outputs=OUTS)
    f = np.array([1.0, 20.0, 100.0, 400.0])
    ratio = bode(ss, "valve.u", "actuator.dp", f).h / bode(nominal_ss, "valve.u",
                                                           "actuator.dp", f).h
    fc = st["actuator.f_dp_sensor"]
    np.testing.assert_allclose(ratio, 1.0 / (1.0 + 1j * f / fc), rtol=1e-6)


def test_base_deflects_by_force_over_stiffness(nominal_text):
    """At rest the cylinder carries the load force F_g (= gravity_force): x_b = −F_g/k_b."""
    dae, st = build_extended(nominal_text, "b", ["base-compliance"])
    op = trim(dae, at=AT, free=["valve.u"])
    res = simulate(dae, np.array([0.0, 1e-3]), x0=op)
    f_g = dae.parameter_value("actuator.gravity_force")
    assert f_g != 0.0
    assert res["actuator.x_base"][0] == pytest.approx(-f_g / st["actuator.k_base"], rel=1e-6)


def test_no_flow_force_with_blocked_ports(nominal_text):
    """Valve alone (ports blocked): the flow-force effect leaves the spool response as it is;
    in the actuator setup (flow through the lands) the restoring force lowers the spool's
    response below the main-loop bandwidth."""
    nom, _ = build_extended(nominal_text, "n", [])
    ff, _ = build_extended(nominal_text, "f", ["flow-forces"])
    f = np.array([5.0, 50.0, 200.0])
    g = []
    for dae in (nom, ff):
        v = rig.valve_alone(dae, "valve", ["valve.spool"])
        ss = linearise(v, trim(v, at={"valve.u": 0.0}, free=[]), inputs=["valve.u"],
                       outputs=["valve.spool"])
        g.append(bode(ss, "valve.u", "valve.spool", f).h)
    np.testing.assert_allclose(g[1], g[0], rtol=1e-12)
    ss_n = linearise(nom, trim(nom, at=AT, free=["valve.u"]), inputs=["valve.u"],
                     outputs=OUTS)
    ss_f = linearise(ff, trim(ff, at=AT, free=["valve.u"]), inputs=["valve.u"], outputs=OUTS)
    gn = bode(ss_n, "valve.u", "valve.spool", f[:2]).h
    gf = bode(ss_f, "valve.u", "valve.spool", f[:2]).h
    assert np.all(np.abs(gf) < np.abs(gn))


def test_lines_keep_the_oil_volume(nominal_text, nominal_ss):
    """Lumped lines with the chamber volume reduced by their own: below the first line mode
    the response is the lines-as-volume one (same compliance), above it differs."""
    dae, _ = build_extended(nominal_text, "l", ["line-dynamics"])
    ss = linearise(dae, trim(dae, at=AT, free=["valve.u"]), inputs=["valve.u"], outputs=OUTS)
    f = np.array([1.0, 3.0, 80.0])
    ratio = bode(ss, "valve.u", "actuator.dp", f).h / bode(nominal_ss, "valve.u",
                                                           "actuator.dp", f).h
    np.testing.assert_allclose(ratio[:2], 1.0, atol=0.01)
    assert abs(ratio[2] - 1.0) > 0.05


# ---- the withheld-effect checks (issue 5, Must show) ---------------------------------------------
#: the default run (≈ 80 s CPU): the pair of effects at once on the small TEST_CAMPAIGN (the
#: clean campaign is in the default run of ``tests/test_diagnosis.py`` on a larger
#: virtual-rig campaign); the slow run: every candidate alone, the clean campaign and the
#: pair on STUDY_CAMPAIGN (the failing cases strict xfails, see KNOWN: kept out of the
#: default run because an expected failure costs minutes of CI each and asserts nothing
#: that passes)
DEFAULT_CASES: list[tuple[str, ...]] = [("leakage", "sensor-dynamics")]
#: cases known to fail with the whole library on STUDY_CAMPAIGN, each a strict xfail with its
#: reason (none: every candidate alone, the clean campaign and the pair pass the slow run,
#: entrained-air on AIR_CAMPAIGN)
KNOWN: dict[tuple[str, ...], str] = {}


def _case(case: tuple[str, ...], known: dict[tuple[str, ...], str] = KNOWN):
    marks = [pytest.mark.xfail(strict=True, reason=known[case])] if case in known else []
    return pytest.param(case, marks=marks, id="+".join(case) or "clean")


@pytest.mark.parametrize("case", [_case(c, {}) for c in DEFAULT_CASES])
def test_withheld_effect_is_diagnosed(case, nominal_text, size=TEST_CAMPAIGN):
    """A campaign with ``case`` switched on in the virtual rig, diagnosed with the whole library
    without being told: selected = injected, each selected shrink ≥ 0.6; clean: nothing."""
    # serial: the test run keeps both cores busy already (the local pool's path is tested in
    # tests/test_diagnosis.py)
    d = diagnose_case(nominal_text, case, size, scheduler="serial")
    summary = {"selected": d.selected, "nominal_gap": d.nominal_gap,
               "candidates": [(c.name, round(c.shrink, 3), c.significant)
                              for c in d.candidates]}
    assert not problems(d, case), summary


@pytest.mark.slow
@pytest.mark.parametrize("case", [_case(c) for c in ALL_CASES])
def test_withheld_effect_is_diagnosed_every_candidate(case, nominal_text):
    """As :func:`test_withheld_effect_is_diagnosed`, for every candidate of the library alone,
    the clean campaign and the pair, on the study's campaign (the structure of the example
    campaigns, with a large-amplitude run; the entrained-air case with two 80-bar runs more,
    :func:`study_campaign`; the full set is also the study ``studies/diagnosis_withheld.py``)."""
    test_withheld_effect_is_diagnosed(case, nominal_text, study_campaign(case))


@pytest.mark.slow
def test_clean_campaign_with_large_pressure_swings_selects_nothing(nominal_text):
    """The clean campaign of the entrained-air case's size (:data:`AIR_CAMPAIGN`: the 80-bar
    runs swing the chamber pressures far from the load's): nothing selected."""
    test_withheld_effect_is_diagnosed((), nominal_text, AIR_CAMPAIGN)
