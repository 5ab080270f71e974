"""Sim-to-real gap diagnosis (issue 5) on virtual-rig campaigns with a withheld effect.

Facts from outside the code: the effect that was switched on in the virtual rig that measured
the campaign (withheld from the diagnosis, which sees the campaign and the nominal model only),
and, for the clean campaign, that nothing but ordinary parameter error was put in.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrodesign.cli import main
from hydrodesign.diagnosis import LIBRARY, build_extended, diagnose
from hydrodesign.identification import rig
from hydrodesign.identification.campaign import read_campaign, write_campaign
from hydrodesign.identification.rig_model import model_from_campaign
from hydrodesign.modelfile import loads_model

DATA = "../shared/data"
#: ordinary parameter error of the "real" rig (the calibration must absorb it)
DEVIATION = {"actuator.E": 0.93, "actuator.M": 1.04}
NOMINAL = ["valve.K_i", "actuator.E", "actuator.M", "actuator.b"]
SCHEMA = {"campaign": str, "nominal_gap": float, "regions": list, "candidates": list,
          "selected": list, "remaining_gap": float, "explained": bool}


@pytest.fixture(scope="module")
def nominal_text():
    return model_from_campaign(read_campaign(f"{DATA}/example_c"))


def _runs(nom) -> list:
    runs = [rig.stepped_sine_run(f"runs/valve_{a}.csv", "valve", np.geomspace(5, 200, 6), a,
                                 ["x_m"], t_min_settle=0.05, t_min_measure=0.1)
            for a in (0.03, 0.06)]
    fa = np.geomspace(1.0, 60, 6)
    for x, dp in ((0.3, 10e5), (0.575, 10e5), (0.575, 20e5), (0.85, 10e5)):
        a = rig.shaped_amplitudes(nom, x, fa, dp, a_max=0.05)
        runs.append(rig.stepped_sine_run(f"runs/act_x{x}_{dp:.0f}.csv", "actuator", fa, a,
                                         ["x_m", "dp", "x_p", "a_p"], x, t_min_settle=0.5,
                                         t_min_measure=0.2))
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


def test_library_names_and_meanings():
    for name, c in LIBRARY.items():
        assert name == c.name and c.meaning and 1 <= len(c.params) <= 2
    assert {"spool-overlap", "spool-underlap", "leakage", "entrained-air",
            "supply-sag"} <= set(LIBRARY)


def test_withheld_internal_leakage_is_found_and_clean_selects_nothing(nominal_text, tmp_path):
    """Internal leakage C_li = 4e-12 m³/(s Pa) withheld: selected, shrink ≥ 0.6, its
    parameter within a factor 3 (it trades off against the viscous friction b, which is
    calibrated with it: seen 1.7e-12); the clean campaign (same rig, no effect) selects nothing."""
    leaky = _campaign(nominal_text, {"leakage": {"actuator.C_li": 4e-12}})
    d = diagnose(leaky, nominal_text, candidates=["leakage", "spool-overlap"],
                 nominal_params=NOMINAL, scheduler="serial", max_effects=2)
    assert d.selected == ["leakage"], d.as_json()
    print(json.dumps({k: v for k, v in d.as_json().items() if k != "regions"}))
    top = next(c for c in d.candidates if c.name == "leakage")
    assert top.significant and top.shrink >= 0.6
    assert 4e-12 / 3 < top.params["actuator.C_li"] < 3 * 4e-12
    assert d.explained
    out = d.as_json()
    for k, t in SCHEMA.items():
        assert isinstance(out[k], t), k
    json.dumps(out)
    # where: the leakage acts at low frequency (it damps the integrator): the worst region
    # lies below the hydraulic resonance
    assert d.regions[0].f_hi_hz <= 64.0

    clean = _campaign(nominal_text, {})
    d0 = diagnose(clean, nominal_text, candidates=["leakage", "spool-overlap"],
                  nominal_params=NOMINAL, scheduler="serial", max_effects=2)
    assert d0.selected == [], d0.as_json()
    assert d0.explained


def test_cli_writes_the_json(nominal_text, tmp_path):
    camp = _campaign(nominal_text, {})
    folder = tmp_path / "camp"
    write_campaign(camp, str(folder))
    model = tmp_path / "nominal.toml"
    model.write_text(nominal_text)
    out = tmp_path / "d.json"
    rc = main(["diagnose", str(folder), "--model", str(model), "--json", str(out),
               "--candidates", "leakage", "--nominal-params", *NOMINAL,
               "--scheduler", "serial"])
    assert rc == 0
    data = json.loads(out.read_text())
    assert set(data) == set(SCHEMA)
    assert data["selected"] == []
