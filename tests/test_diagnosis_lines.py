"""The ``line-dynamics`` candidate built from the campaign's listed lines (issue 31 item 1).

Where the ``[rig]`` lists the lines, the candidate is each listed line with its own length and
diameter and the listed oil, as modal lines (seed Appendix D), and frees only the effective bulk
modulus of the oil in the lines (the wave speed). Checked against the exact dissipative
four-pole composition of the same lines (``hydrodesign.lines.exact_frequency_response``) and,
end to end, on a virtual rig whose lines are many lumped segments of another oil stiffness.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.core.trim import trim
from hydrodesign.diagnosis import nominal_model_text
from hydrodesign.diagnosis.candidates import (
    LIBRARY,
    library,
    listed_line_resonance,
    listed_line_specs,
    without_listed_lines,
)
from hydrodesign.diagnosis.refits import system_factory
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.lines import exact_frequency_response

DATA = "../shared/data"
#: long listed lines, as a lab lists them (lengths and bore of the drawing)
LONG_LINES = {"line_1.length": 2.2, "line_2.length": 0.5,
              "line_1.inner_diameter": 0.012, "line_2.inner_diameter": 0.012}
AT = {"actuator.x": 0.575}


@pytest.fixture(scope="module")
def long_line_rig():
    """example_c's [rig] with the long lines listed, and the diagnosis's nominal model of it."""
    camp = read_campaign(f"{DATA}/example_c")
    camp.rig.update(LONG_LINES)
    return camp, nominal_model_text(camp)


def peaks(f: np.ndarray, mag: np.ndarray) -> list[float]:
    return [float(f[i]) for i in range(1, len(f) - 1) if mag[i - 1] < mag[i] > mag[i + 1]]


def exact_response(text: str, facts: dict, f: np.ndarray, E: float | None = None):
    """u → ΔP of the nominal with the listed lines as exact dissipative four-poles (the oil in
    the lines at ``E``, default the listed)."""
    base = system_factory(text, "exact")()
    without_listed_lines(base, facts)
    specs = listed_line_specs(facts, "exact")
    if E is not None:
        specs = [s.__class__(**{**s.__dict__, "E": E}) for s in specs]
    return exact_frequency_response(base, specs, "valve.u", "actuator.dp", f, at=AT,
                                    free=["valve.u"]).response


def test_listed_lines_candidate_has_the_exact_lines_resonances(long_line_rig):
    """The candidate at its start (the listed oil) puts u → ΔP's line resonances where the
    exact four-pole composition of the listed geometry has them: the first two peaks within
    1 %, the response within 0.3 dB up to 400 Hz."""
    camp, text = long_line_rig
    cand = library(camp.rig)["line-dynamics"]
    assert set(cand.params) == {"line_1.E"}
    assert cand.params["line_1.E"](None) == camp.rig["fluid.bulk_modulus"]
    dae, _ = cand.build(system_factory(text, "candidate"))
    assert dae.parameter_value("line_1.length") == 2.2
    assert dae.parameter_value("line_2.inner_diameter") == 0.012
    ss = linearise(dae, trim(dae, at=AT, free=["valve.u"]), inputs=["valve.u"],
                   outputs=["actuator.dp"])
    f = np.geomspace(20.0, 400.0, 500)
    modal = bode(ss, "valve.u", "actuator.dp", f)
    exact = exact_response(text, camp.rig, f)
    assert np.max(np.abs(modal.mag_db - exact.mag_db)) < 0.3
    pm, pe = peaks(f, modal.mag_db), peaks(f, exact.mag_db)
    assert len(pe) >= 2 and len(pm) == len(pe)
    assert np.allclose(pm[:2], pe[:2], rtol=0.01)
    # the first resonance lies between the listed long line's quarter and half wave
    assert listed_line_resonance(camp.rig) < pe[0] < 2 * listed_line_resonance(camp.rig)


def test_short_listed_lines_are_no_candidate():
    """The example campaigns' manifold passages (0.1 m): the first resonance, c/(4L) ≈ 3.2
    kHz, lies far above the measured band, so the data see the lines as volume only and
    ``line-dynamics`` is no candidate there; without listed lines the generic one stays."""
    camp = read_campaign(f"{DATA}/example_c")
    assert listed_line_resonance(camp.rig) == pytest.approx(
        math.sqrt(camp.rig["fluid.bulk_modulus"] / camp.rig["fluid.density"]) / 0.4)
    assert "line-dynamics" not in library(camp.rig, f_measured=500.0)
    assert "line-dynamics" in library(camp.rig)
    assert library({})["line-dynamics"] is LIBRARY["line-dynamics"]


#: the rig's lines: the listed geometry, the oil in them softer than the listed (a hose and a
#: little air: 1.0 GPa for the listed 1.4), each line 24 lumped segments (another form than
#: the candidate's modal lines)
RIG_LINE_E, RIG_SEGMENTS = 1.0e9, 24


def long_line_campaign(camp, text: str):
    """A virtual-rig campaign of the nominal with the listed lines as the rig has them
    (:data:`RIG_LINE_E`, :data:`RIG_SEGMENTS`) and ordinary parameter error; valve-alone
    runs and actuator stepped sines to 250 Hz (past the first line resonance) in a stable
    position loop; the campaign states the listed facts only."""
    from hydrodesign.identification import rig
    from hydrodesign.lines import insert_lines

    system = system_factory(text, "rig")()
    without_listed_lines(system, camp.rig)
    specs = [s.__class__(**{**s.__dict__, "E": RIG_LINE_E})
             for s in listed_line_specs(camp.rig, f"lumped:{RIG_SEGMENTS}")]
    truth = insert_lines(system, specs).flatten()
    truth = truth.with_parameters(**{"actuator.E": 0.93 * truth.parameter_value("actuator.E"),
                                     "actuator.M": 1.04 * truth.parameter_value("actuator.M")})
    fa = np.geomspace(5.0, 250.0, 9)
    runs = [rig.stepped_sine_run("runs/valve.csv", "valve", np.geomspace(5, 400, 8), 0.05,
                                 ["x_m"], t_min_settle=0.05, t_min_measure=0.1)]
    for x, dp in ((0.575, 5e5), (0.575, 10e5), (0.575, 20e5), (0.3, 10e5)):
        a = rig.shaped_amplitudes(truth, x, fa, dp, a_max=0.05)
        runs.append(rig.stepped_sine_run(f"runs/act_x{x}_{dp:.0f}.csv", "actuator", fa, a,
                                         ["x_m", "dp", "x_p", "a_p"], x, kp=0.5,
                                         t_min_settle=0.3, t_min_measure=0.2, t_rest=0.3))
    return rig.virtual_campaign(truth, runs, camp.rig, name="long lines",
                                sensors=rig.Sensors(seed=3))


@pytest.mark.slow
def test_line_dynamics_refit_places_the_first_line_resonance(long_line_rig):
    """Issue 31, must show: on a campaign with listed long lines, the refitted model's first
    line resonance is within 3 % of the exact four-pole model's for the listed geometry with
    the rig's own oil stiffness in the lines."""
    from hydrodesign.diagnosis import diagnose

    camp, text = long_line_rig
    measured = long_line_campaign(camp, text)
    d = diagnose(measured, text, candidates=["line-dynamics"], scheduler="serial")
    cand = next(c for c in d.candidates if c.name == "line-dynamics")
    assert cand.shrink > 0.3, cand
    f = np.geomspace(60.0, 300.0, 600)
    fitted = peaks(f, exact_response(text, camp.rig, f, cand.params["line_1.E"]).mag_db)[0]
    true = peaks(f, exact_response(text, camp.rig, f, RIG_LINE_E).mag_db)[0]
    assert fitted == pytest.approx(true, rel=0.03), (cand.params, fitted, true)
