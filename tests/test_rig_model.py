"""The nominal model of a campaign's rig (``identification.rig_model``) against its facts."""

from __future__ import annotations

from pathlib import Path

import pytest

from hydrodesign.diagnosis import nominal_model_text
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.identification.reconstruct import valve_internal_leakage
from hydrodesign.identification.rig_model import model_from_campaign
from hydrodesign.modelfile import loads_model

EXAMPLE = Path(__file__).resolve().parents[2] / "shared" / "data" / "example_c"


def blocked_leakage(model_text: str, p_s: float, p_t: float) -> float:
    """The model's valve on the datasheet's bench (``reconstruct.valve_internal_leakage``)."""
    system, _ = loads_model(model_text, "nominal")
    return valve_internal_leakage(system.components["valve"], p_s, p_t)


@pytest.mark.parametrize("variant", ["identify", "diagnosis"])
def test_nominal_valve_reproduces_the_datasheet_leakage(variant: str):
    """DATA_FORMAT.md's ``valve.internal_leakage`` (main stage, spool centred, ports blocked,
    at the supply pressure): the nominal valve built from it leaks that flow within 2 %, both
    identify's (one radial clearance: clearance area and Merritt's laminar leakage) and the
    diagnosis's (ideal ports with the laminar conductance alone). Half and twice the fact give
    half and twice the flow: the fact, not a default, sets it."""
    camp = read_campaign(EXAMPLE)
    q = camp.rig["valve.internal_leakage"]
    p_s, p_t = camp.rig["supply.pressure"], camp.rig["supply.return_pressure"]
    for scale in (0.5, 1.0, 2.0):
        camp.rig["valve.internal_leakage"] = scale * q
        text = model_from_campaign(camp) if variant == "identify" else nominal_model_text(camp)
        assert "valve.internal_leakage" in text  # named as the parameters' source
        assert blocked_leakage(text, p_s, p_t) == pytest.approx(scale * q, rel=0.02)


def test_without_the_fact_the_seed_clearance_stays():
    """Without ``valve.internal_leakage`` the nominal valve keeps the seed's radial clearance
    of order 2 µm (p. 45) and Merritt's laminar leakage for it."""
    camp = read_campaign(EXAMPLE)
    del camp.rig["valve.internal_leakage"]
    _, info = loads_model(model_from_campaign(camp), "nominal")
    assert info.dae.parameter_value("valve.c_rm") == pytest.approx(2e-6)
