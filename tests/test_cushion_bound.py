"""Cushions against the physical bound (issue 35, item 6): the tuned equal-hole baseline, the
limits with their source, the optimised CDH against the best equal holes, the energy balance
of every validation simulation."""

from __future__ import annotations

import pytest

from hydrodesign.cushion import (
    CushionSpec,
    best_equal_holes,
    design_scenarios,
    energy_balance,
    limits_met,
    optimise,
    unseen_scenarios,
    validate,
    valve_equivalent,
)
from hydrodesign.cushion.design import HOLE_MAX, HOLE_MIN, WEB
from hydrodesign.modelfile import load_model


@pytest.fixture(scope="module")
def model():
    system, info = load_model(None)
    return system, info.dae


def _energy_closes(system, geometry, spec, val) -> None:
    e = energy_balance(system, geometry, spec, val)
    assert e["out"] == pytest.approx(e["in"], rel=0.01), (val.scenario.name, e)


def test_pressure_limit_is_the_rated_pressure_times_the_stated_factor():
    """The peak-pressure limit is the cylinder's rated pressure × a stated factor, and the
    limits as written to JSON name both and the final-speed limit."""
    spec = CushionSpec(rated_pressure=2.1e7, pressure_factor=1.5)
    assert spec.p_max == pytest.approx(3.15e7)
    lim = spec.limits()
    assert lim["peak_pressure"] == spec.p_max and lim["final_speed"] == spec.v_final
    assert "210 bar" in lim["pressure_source"] and "x 1.5" in lim["pressure_source"]
    assert spec.p_design < spec.p_max


def test_best_equal_holes_is_a_local_optimum_above_the_bound(model):
    """The best equal-hole CDH (8 equally spaced holes, one diameter searched on the lightest
    and the heaviest design mass): the diameter within its bounds; in full-model validation
    no scenario is below its a* = (v₀² − v_f²)/(2 s_c) (no stop within the cushion can be
    gentler), the energy balance of every run closes within 1 %, and neither a 10 % smaller
    nor a 10 % larger diameter is both within the limits and lower in the worst ratio."""
    from dataclasses import replace

    system, dae = model
    spec = CushionSpec()
    valve = valve_equivalent(system, dae, spec)
    scs = [design_scenarios(1000.0)[i] for i in (0, 2)]
    res = best_equal_holes(system, spec, scs, valve, grid=8)
    g = res.geometry
    d = g.diameters[0]
    assert len(set(g.diameters)) == 1 and HOLE_MIN <= d <= min(HOLE_MAX,
                                                              spec.length / 8 - WEB)

    def worst(geometry) -> tuple[float, bool]:
        vals = [validate(system, geometry, spec, sc, points=1500) for sc in scs]
        for v in vals:
            assert v.peak_deceleration >= v.ideal_deceleration
            _energy_closes(system, geometry, spec, v)
        return (max(v.peak_deceleration / v.ideal_deceleration for v in vals),
                all(limits_met(v, spec) for v in vals))

    ratio, ok = worst(g)
    for f in (0.9, 1.1):
        r, ok_f = worst(replace(g, diameters=(f * d,) * 8))
        assert not (ok_f and r < ratio * 0.99), (f, r, ratio)


@pytest.mark.slow
def test_optimised_cdh_is_10_percent_below_the_best_equal_holes(model):
    """Issue 35 item 6 (default 8 holes, all design scenarios): the optimised CDH's
    worst-case peak deceleration in full-model validation is at least 10 % below the best
    equal-hole design's; the design is within the peak-pressure and final-speed limits on
    the design and the unseen scenarios; every validation simulation (design, unseen, naive,
    equal holes) closes its energy balance within 1 %. (Covered faster, for the baseline, by
    ``test_best_equal_holes_is_a_local_optimum_above_the_bound``.)"""
    system, dae = model
    run = optimise(system, dae, "cdh", CushionSpec())
    worst = max(v.peak_deceleration for v in run.validations)
    worst_equal = max(v.peak_deceleration for v in run.equal_holes_validations)
    assert worst <= 0.9 * worst_equal, (worst, worst_equal)
    assert run.limits_met()
    assert len(run.unseen) == len(unseen_scenarios(1000.0))
    for geometry, vals in ((run.design.geometry, run.validations + run.unseen),
                           (run.baseline, run.baseline_validations),
                           (run.equal_holes, run.equal_holes_validations)):
        for v in vals:
            _energy_closes(system, geometry, run.spec, v)
