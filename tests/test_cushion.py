"""Cushioning (PHYSICS.md §7): restriction laws against their analytic forms, the energy
balance of a full-model validation run, the PIH design NLP against its naive baseline, the
design file with units."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrodesign.components.cushion import PegGeometry, cdh_open_area, pih_flow, segment_fraction
from hydrodesign.cushion import (
    CushionProblem,
    CushionSpec,
    design_scenarios,
    energy_balance,
    naive_of,
    read_design,
    unseen_scenarios,
    validate,
    valve_equivalent,
    write_design,
)
from hydrodesign.cushion.design import initial_geometry
from hydrodesign.errors import InputError
from hydrodesign.modelfile import load_model


@pytest.fixture(scope="module")
def model():
    system, info = load_model(None)
    spec = CushionSpec()
    return system, info.dae, spec, valve_equivalent(system, info.dae, spec)


def test_segment_area_is_the_circular_segment():
    """A(e) = r² acos(e/r) − e√(r² − e²) (PHYSICS.md §7), open before and closed after."""
    r = 3e-3
    for e in np.linspace(-0.95 * r, 0.95 * r, 15):
        exact = r * r * math.acos(e / r) - e * math.sqrt(r * r - e * e)
        got = float(segment_fraction(e / r)) * math.pi * r * r
        assert got == pytest.approx(exact, abs=3e-3 * math.pi * r * r)
    assert float(cdh_open_area(-1.0, [0.0], [2 * r], 0.0)) == pytest.approx(math.pi * r * r,
                                                                         rel=1e-6)
    assert float(cdh_open_area(1.0, [0.0], [2 * r], 1e-7)) == pytest.approx(1e-7, rel=1e-3)


def test_pih_gap_is_orifice_when_wide_and_laminar_when_narrow():
    """Wide gap: Q = C_d A √(2Δp/ρ); narrow: Q = π d h³ Δp / (12 μ l) (PHYSICS.md §7)."""
    D, rho, mu, cd, land = 0.03, 870.0, 870 * 3e-5, 0.7, 5e-3
    dp = 1e7
    for h, law in ((1e-3, "turbulent"), (1e-5, "laminar")):
        d = D - 2 * h
        q = float(pih_flow(0.1, dp, [d, d], D, 0.2, 5e-3, land, 0.0, cd, rho, mu, 1e4))
        if law == "turbulent":
            area = math.pi / 4 * (D**2 - d**2)
            ref = cd * area * math.sqrt(2 * dp / rho)
            assert q == pytest.approx(ref, rel=0.05) and q < ref
        else:
            ref = math.pi * (D - h) * h**3 * dp / (12 * mu * land)
            assert q == pytest.approx(ref, rel=0.01)


def test_energy_balance_of_a_validation_run(model):
    """Kinetic energy + supply and gravity work = dissipation + outflow work + stored
    compression energy over the cushion stroke, within 1 %."""
    system, dae, spec, valve = model
    g = initial_geometry("pih", system, spec, valve, 1250.0)
    sc = design_scenarios(1000.0)[-1]          # with gravity
    val = validate(system, g, spec, sc)
    e = energy_balance(system, g, spec, val)
    assert val.reached_end
    assert e["gravity_work"] != 0.0 and e["kinetic"] > 0.3 * e["in"]
    assert e["out"] == pytest.approx(e["in"], rel=0.01)


def test_pih_design_beats_the_straight_taper(model, tmp_path):
    """The PIH NLP converges; in full-model validation its peak deceleration is below the
    straight taper's on every design scenario, within the pressure limit and final speed;
    on unseen scenarios it still reaches the end slowly; lighter/slower ones keep p_max."""
    system, dae, spec, valve = model
    scs = design_scenarios(1000.0)
    res = CushionProblem(system, "pih", spec, scs, valve, intervals=30).solve()
    assert res.status == "solved"
    d = np.array(res.geometry.diameters)
    assert np.all(np.diff(d) >= -1e-9) and d.max() < spec.bore
    naive = naive_of(res.geometry, spec)
    for sc in scs:
        v = validate(system, res.geometry, spec, sc, points=1500)
        b = validate(system, naive, spec, sc, points=1500)
        assert v.peak_pressure <= spec.p_max * 1.01
        assert v.final_speed <= spec.v_final * 1.05
        assert v.peak_deceleration < b.peak_deceleration
    for sc in unseen_scenarios(1000.0):
        v = validate(system, res.geometry, spec, sc, points=1500)
        assert v.reached_end and v.final_speed <= spec.v_final * 1.5
        # the 1.5 t case (20 % above the heaviest design mass) exceeds p_max (≈ 590 bar);
        # the lighter and slower unseen cases keep it
        if sc.mass <= 1250.0:
            assert v.peak_pressure <= spec.p_max
    path = tmp_path / "d.toml"
    write_design(path, res.geometry, 2)
    g2, end = read_design(path)
    assert end == 2 and np.allclose(g2.diameters, d, rtol=1e-5)


def test_design_file_errors_name_the_field(tmp_path):
    p = tmp_path / "bad.toml"
    p.write_text('[cushion]\ntype = "pih"\nend = 2\nlength = "200 kg"\nbore = "30 mm"\n'
                 'peg_diameters = ["20 mm", "25 mm"]\n')
    with pytest.raises(InputError, match="length"):
        read_design(p)
    g = PegGeometry(0.2, 0.03, (0.02, 0.025))
    write_design(p, g, 1)
    assert read_design(p)[0].diameters == pytest.approx(g.diameters)
