"""The front door (``import hydrodesign as hd``, issue 33): the API guide's example runs, its
linearisation is the command line's ``linearize --json`` for the same model and operating
point, and quantities come with their units.

Facts from outside the code: the piston integrates the valve's flow, so the response of the
position to the valve command falls at 20 dB per decade at low frequency; the command line is
the documented second way to the same linear model (README, ``hydrodesign linearize``).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import hydrodesign as hd
from hydrodesign.cli import main
from hydrodesign.errors import InputError

GUIDE = Path(__file__).resolve().parents[1] / "docs" / "KERNEL_API.md"


@pytest.fixture(scope="module")
def model():
    return hd.load_model()


def test_front_door_names():
    assert {"load_model", "trim", "linearise", "bode", "simulate", "identify",
            "diagnose"} <= set(dir(hd))
    with pytest.raises(AttributeError):
        hd.no_such_name  # noqa: B018


def test_guide_example_runs_and_the_piston_integrates():
    code = re.search(r"```python\n(.*?)```", GUIDE.read_text(encoding="utf-8"), re.S).group(1)
    scope: dict = {}
    exec(compile(code, str(GUIDE), "exec"), scope)  # noqa: S102 - the guide's own example
    op, lin, fr, res = (scope[k] for k in ("op", "lin", "fr", "res"))
    assert op.value("actuator.x") == pytest.approx(0.575, abs=1e-9)
    assert lin.inputs == ["valve.u"] and lin.outputs == ["actuator.x", "actuator.dp"]
    assert all("." in n and ":" not in n for n in lin.states)
    low = fr.f_hz <= 1.0
    slope = np.polyfit(np.log10(fr.f_hz[low]), fr.mag_db[low], 1)[0]
    assert slope == pytest.approx(-20.0, abs=0.5)
    assert np.isfinite(res["actuator.x"]).all()


def test_front_door_linearisation_is_the_cli_json(model, tmp_path):
    out = tmp_path / "lin.json"
    assert main(["linearize", "--at", "x=575 mm", "--output", "dp", "--json", str(out)]) == 0
    cli = json.loads(out.read_text())
    lin = hd.linearise(model, hd.trim(model, x="575 mm"), outputs="dp").as_dict()
    for key in ("states", "inputs", "outputs"):
        assert lin[key] == cli[key], key
    for key in ("A", "B", "C", "D"):
        np.testing.assert_allclose(lin[key], cli[key], rtol=1e-9, atol=1e-12 * np.max(
            np.abs(cli[key])), err_msg=key)
    assert lin["operating_point"] == pytest.approx(cli["operating_point"], rel=1e-9)


def test_quantities_with_units(model):
    a = hd.trim(model, x="575 mm")
    b = hd.trim(model, at={"actuator.x": 0.575})
    assert np.allclose(a.x, b.x, rtol=1e-9)
    with pytest.raises(InputError, match="trim: x"):
        hd.trim(model, x="575 kg")
    with pytest.raises(InputError, match="trim: x"):
        hd.trim(model, x=[0.5])
