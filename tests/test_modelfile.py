"""Model files and units: malformed files are refused naming file and field; shipped models load.

Facts from outside the code: unit conversions (1 L = 1e-3 m³, 1 bar = 1e5 Pa, 1 cSt = 1e-6 m²/s),
μ = ρν for the dynamic viscosity, and the refusal rules of the model-file format
(hydrodesign/modelfile.py docstring).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from hydrodesign.core import Component, positive
from hydrodesign.errors import InputError
from hydrodesign.modelfile import load_model, loads_model
from hydrodesign.units import check_unit, to_si

ROOT = Path(__file__).resolve().parents[1]
MODELS = sorted((ROOT / "models").glob("*.toml"))

# A small valid model built from library components that every other test here mutates.
BASE = """\
connections = [
    ["src.P", "o1.a"],
    ["o1.b", "act.A"],
    ["act.B", "o2.a"],
    ["o2.b", "tank.T"],
    ["act.D", "tank.T"],
]

[model]
name = "base"
description = "orifice-fed actuator"

[fluid]
bulk_modulus = { value = "1.2 GPa", source = "test" }

[components.src]
type = "pressure-source"
parameters = { p_s = "200 bar" }

[components.tank]
type = "tank"

[components.o1]
type = "orifice"

[components.o2]
type = "orifice"

[components.act]
type = "actuator"
effects = { internal_leakage = true }
[components.act.parameters]
stroke = { value = "1.15 m", source = "PHYSICS.md §3" }
V_10 = "0.4 L"

[signals]
x = "act.x"
F = "act.F_ext"

[trim]
free = ["F"]

[operating_point]
x = "575 mm"
"""


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_base_model_loads_in_si(tmp_path):
    system, info = load_model(write(tmp_path, BASE, "base.toml"))
    act = system.components["act"]
    assert act.values["stroke"] == pytest.approx(1.15)
    assert act.values["V_10"] == pytest.approx(0.4e-3)
    assert act.values["E"] == pytest.approx(1.2e9)            # from [fluid]
    assert act.sources["E"] == "[fluid] bulk_modulus: test"
    assert act.sources["stroke"] == "PHYSICS.md §3"
    assert act.effects["internal_leakage"] is True
    assert system.components["src"].values["p_s"] == pytest.approx(2e7)
    assert info.operating_point == {"act.x": pytest.approx(0.575)}
    assert info.trim_free == ["act.F_ext"]
    assert info.name == "base" and len(info.sha256) == 64


# (mutation of BASE, strings the one-line message must contain besides the file name)
MALFORMED = {
    "toml syntax": (BASE.replace('type = "tank"', 'type = "tank'), ["TOML", "line 21"]),
    "unknown top-level": (BASE + "\n[modle]\nname = 'x'\n", ["modle", "top-level"]),
    "unknown model key": (BASE.replace('name = "base"', 'nme = "base"'), ["model.nme"]),
    "unknown type": (BASE.replace('type = "actuator"', 'type = "actuatr"'),
                     ["components.act.type", "actuatr", "actuator", "orifice"]),
    "missing type": (BASE.replace('type = "tank"\n', ""), ["components.tank.type", "missing"]),
    "unknown parameter": (BASE.replace("V_10 =", "V_1O ="),
                          ["components.act.parameters.V_1O", "V_10"]),
    "unknown effect": (BASE.replace("internal_leakage = true", "leak = true"),
                       ["components.act.effects.leak", "internal_leakage"]),
    "effect not boolean": (BASE.replace("internal_leakage = true", "internal_leakage = 1"),
                           ["components.act.effects.internal_leakage", "true or false"]),
    "wrong dimension": (BASE.replace('"0.4 L"', '"0.4 bar"'),
                        ["components.act.parameters.V_10", "m^3"]),
    "bare number": (BASE.replace('"0.4 L"', "0.0004"),
                    ["components.act.parameters.V_10", "unit"]),
    "unknown unit": (BASE.replace('"0.4 L"', '"0.4 Ltr"'),
                     ["components.act.parameters.V_10", "Ltr"]),
    "not a number": (BASE.replace('"0.4 L"', '"some L"'), ["components.act.parameters.V_10"]),
    "nan": (BASE.replace('"0.4 L"', "nan"), ["components.act.parameters.V_10"]),
    "negative volume": (BASE.replace('"0.4 L"', '"-0.4 L"'),
                        ["components.act.parameters.V_10", "positive"]),
    "zero stroke": (BASE.replace('"1.15 m"', '"0 m"'),
                    ["components.act.parameters.stroke", "positive"]),
    "entry key": (BASE.replace('source = "PHYSICS.md §3"', 'sorce = "x"'),
                  ["components.act.parameters.stroke.sorce"]),
    "bad connection end": (BASE.replace('["act.D", "tank.T"]', '["act.Z", "tank.T"]'),
                           ["connections[4]", "act.Z"]),
    "connection to nowhere": (BASE.replace('["act.D", "tank.T"]', '["act.D", "pump.T"]'),
                              ["connections[4]", "pump"]),
    "repeated connection": (BASE.replace('["act.D", "tank.T"],', '["act.D", "tank.T"],\n'
                                         '    ["tank.T", "act.D"],'),
                            ["connections[5]", "repeats connections[4]"]),
    "unconnected port": (BASE.replace('    ["act.D", "tank.T"],\n', ""), ["act.D"]),
    "duplicate component": (BASE + '\n[components.tank]\ntype = "tank"\n',
                            ["components.tank", "twice", "line"]),
    "unknown fluid property": (BASE.replace("bulk_modulus =", "bulk_modul ="),
                               ["fluid.bulk_modul", "bulk_modulus"]),
    "fluid unit": (BASE.replace('"1.2 GPa"', '"1.2 kg"'), ["fluid.bulk_modulus"]),
    "alias target": (BASE.replace('x = "act.x"', 'x = "act.xx"'), ["signals.x", "act.xx"]),
    "trim free not input": (BASE.replace('free = ["F"]', 'free = ["act.v"]'),
                            ["trim.free[0]", "act.v"]),
    "operating point name": (BASE.replace('x = "575 mm"', 'y = "575 mm"'),
                             ["operating_point.y"]),
    "operating point unit": (BASE.replace('x = "575 mm"', 'x = "575 N"'),
                             ["operating_point.x", "m"]),
    "connections misplaced": (BASE.replace("connections = [", "[wiring]\nconnections = [", 1)
                              .replace("[wiring]\n", "", 1).replace(
                                  "[trim]\n", "[trim]\nconnections = []\n"),
                              ["trim.connections", "top-level"]),
    "component name": (BASE.replace("[components.o2]", '[components."o-2"]'),
                       ["components.o-2"]),
    "no components": ('[model]\nname = "empty"\n', ["components", "pressure-source"]),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_malformed_model_refused_naming_file_and_field(tmp_path, case):
    text, needles = MALFORMED[case]
    path = write(tmp_path, text, "broken_model.toml")
    with pytest.raises(InputError) as exc:
        load_model(path)
    message = str(exc.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"


def test_missing_file_is_input_error(tmp_path):
    with pytest.raises(InputError, match="nothere.toml: model file not found"):
        load_model(tmp_path / "nothere.toml")


class _Viscous(Component):
    """A test component declaring the fluid parameters a valve declares (rho, eta)."""

    KIND = "viscous-test"
    PARAMETERS = (positive("rho", "kg/m^3", 870.0, "density"),
                  positive("eta", "Pa*s", 0.03, "dynamic viscosity"),
                  positive("E", "Pa", 1.4e9, "bulk modulus"))

    def build(self) -> None:
        a = self.port("a", "port")
        self.residual("blocked", a.q)


def _viscous_model(fluid: str, parameters: str = "") -> str:
    return (f'connections = [["v.a", "p.a"]]\n[fluid]\n{fluid}\n'
            f'[components.v]\ntype = "viscous-test"\n[components.v.parameters]\n{parameters}\n'
            f'[components.p]\ntype = "plug"\n')


def test_fluid_defaults_map_to_rho_eta_and_E():
    from hydrodesign.components import COMPONENTS

    registry = {**COMPONENTS, "viscous-test": _Viscous}
    text = _viscous_model('density = "850 kg/m^3"\nkinematic_viscosity = "32 cSt"\n'
                          'bulk_modulus = "1.6 GPa"')
    system, _ = loads_model(text, "fluid.toml", registry=registry, flatten=False)
    v = system.components["v"].values
    assert v["rho"] == pytest.approx(850.0)
    assert v["eta"] == pytest.approx(850.0 * 32e-6)   # μ = ρν
    assert v["E"] == pytest.approx(1.6e9)
    # an explicit component value wins over [fluid], and μ uses the component's own ρ
    text = _viscous_model('kinematic_viscosity = "32 cSt"', 'rho = "900 kg/m^3"')
    system, _ = loads_model(text, "fluid.toml", registry=registry, flatten=False)
    v = system.components["v"].values
    assert v["rho"] == pytest.approx(900.0)
    assert v["eta"] == pytest.approx(900.0 * 32e-6)
    assert v["E"] == pytest.approx(1.4e9)            # untouched: no bulk_modulus in [fluid]


# ---- units ----------------------------------------------------------------------------------
@pytest.mark.parametrize(("text", "unit", "si"), [
    ("150 L/min", "m^3/s", 2.5e-3),
    ("200 bar", "Pa", 2e7),
    ("32 cSt", "m^2/s", 3.2e-5),
    ("12 mm", "m", 0.012),
    ("12mm", "m", 0.012),
    ("1 l", "m^3", 1e-3),
    ("1.4 GPa", "Pa", 1.4e9),
    ("5 %", "1", 0.05),
    ("0.5 1/m", "1/m", 0.5),
    ("1 L/min/bar", "m^3/(s*Pa)", 1e-3 / 60 / 1e5),
    ("69 deg", "rad", math.radians(69)),
    ("60 rpm", "rad/s", 2 * math.pi),
    (0.7, "1", 0.7),
    ("0.7", "1", 0.7),
])
def test_unit_conversions(text, unit, si):
    assert to_si(text, unit, "here") == pytest.approx(si, rel=1e-12)


@pytest.mark.parametrize(("value", "unit", "needle"), [
    (12, "m", '"12 m"'),            # bare number for a dimensional field: suggest the unit
    ("12", "m", '"12 m"'),
    ("12 bar", "m", "[length]"),
    ("12 foo", "m", "foo"),
    ("m", "m", "not a number"),
    (float("nan"), "1", "finite"),
    (float("inf"), "1", "finite"),
    ("inf bar", "Pa", "not a number"),
    (True, "1", "bool"),
    ("100 rad/s", "Hz", "2π rad/s"),  # pint's rad = 1 would give 100 Hz, not 15.9 Hz
])
def test_unit_refusals(value, unit, needle):
    with pytest.raises(InputError) as exc:
        to_si(value, unit, "f.toml: a.b")
    assert str(exc.value).startswith("f.toml: a.b: ")
    assert needle in str(exc.value)


def test_every_library_parameter_unit_is_a_pint_unit():
    from hydrodesign.components import COMPONENTS

    for kind, cls in COMPONENTS.items():
        for p in cls.PARAMETERS:
            check_unit(p.unit)  # raises ValueError naming the unit
            assert to_si(f"{p.default!r} {p.unit}" if p.unit not in ("", "1") else p.default,
                         p.unit, kind) == pytest.approx(p.default)


# ---- shipped models -------------------------------------------------------------------------
def test_embedded_default_is_a_copy_of_models_simona_actuator():
    packaged = ROOT / "hydrodesign" / "data" / "default.toml"
    source = ROOT / "models" / "simona_actuator.toml"
    assert packaged.read_bytes() == source.read_bytes(), (
        "hydrodesign/data/default.toml must be a copy of models/simona_actuator.toml: "
        "cp models/simona_actuator.toml hydrodesign/data/default.toml")


def test_models_directory_is_complete():
    names = {p.name for p in MODELS}
    assert {"simona_actuator.toml", "pilot_valve.toml", "simona_reduced.toml",
            "flow_source_actuator.toml"} <= names


@pytest.mark.parametrize("path", MODELS, ids=[p.stem for p in MODELS])
def test_shipped_models_load_and_flatten(path):
    system, info = load_model(path)
    assert info.dae is not None and info.dae.x.numel() > 0
    assert info.description
    for comp in system.components.values():  # every value says where it comes from
        assert all(comp.sources[p.name] for p in comp.PARAMETERS)
    for alias in info.aliases:
        info.dae.kind_of(alias)


def test_embedded_default_loads():
    system, info = load_model(None)
    assert info.embedded and info.name == "simona_actuator"
    assert info.sha256 == load_model(ROOT / "models" / "simona_actuator.toml")[1].sha256
    act = system.components["actuator"]
    assert act.values["stroke"] == pytest.approx(1.15)
    assert system.components["supply"].values["p_s"] == pytest.approx(2e7 + 1e5, rel=0.01)
