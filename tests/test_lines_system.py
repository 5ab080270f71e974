"""Lines wired into systems (hydrodesign.lines), model files and the CLI; the exact composition.

Facts from outside the code:
- the exact four-pole closed by a chamber (PHYSICS.md §4, ``line_exact.chamber_terminated``:
  P_o/Q_i = sech Γ / (tanh Γ / Z_c + sV_c/E)) is what the composition must give for a flow source
  feeding a line into a blocked actuator chamber;
- at low frequency a line is its capacitance V_line/E (coth z = 1/z + …), so the exact
  composition tends to the ``volume`` representation;
- a converged lumped line (64 segments, steady laminar friction) is the linear-friction four-pole;
- seed Summary / PHYSICS.md §4: lines add a series of badly damped resonances to the ΔP
  transfer function; without waves (``volume``) there are none; the first lies between the
  closed-end c/(4L) and the open-end c/(2L) of the long line (valve nearly a flow source,
  chamber between closed and open, PHYSICS.md §4);
- Hopsan's results for the peer circuit (../shared/peer, a withheld independent simulation).
"""

from __future__ import annotations

import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import find_peaks

from hydrodesign.cli import main
from hydrodesign.components import Actuator, FlowSource, Plug, Tank
from hydrodesign.components.line_exact import chamber_terminated
from hydrodesign.control.plant import valve_f90_hz
from hydrodesign.core import System
from hydrodesign.core.frequency import bode, modal_table
from hydrodesign.core.linearise import linearise
from hydrodesign.core.trim import trim
from hydrodesign.errors import InputError
from hydrodesign.lines import (
    LineSpec,
    Representation,
    exact_frequency_response,
    parse_representation,
)
from hydrodesign.modelfile import load_model, loads_model

ROOT = Path(__file__).resolve().parents[1]


def _bench():
    spec = importlib.util.spec_from_file_location("bench_peer",
                                                  ROOT / "benchmarks" / "bench_peer.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_peer"] = mod
    spec.loader.exec_module(mod)
    return mod


# ---- representations and model files -------------------------------------------------------
def test_representation_specs():
    assert parse_representation("modal:4") == Representation("modal", 4)
    assert parse_representation("lumped:64") == Representation("lumped", 64)
    assert parse_representation("exact") == Representation("exact", friction="dissipative")
    assert str(parse_representation("exact:lossless")) == "exact:lossless"
    for bad in ("modal", "modal:0", "lumped:x", "wave:3", "exact:turbulent"):
        with pytest.raises(InputError, match="--lines"):
            parse_representation(bad)


def test_default_states_its_lines_as_volume_without_double_counting():
    _, info = load_model(None)
    assert [line.name for line in info.lines] == ["line_1", "line_2"]
    dae = info.dae
    for line, par in zip(info.lines, ("actuator.V_10", "actuator.V_20"), strict=True):
        assert line.representation.kind == "volume"
        manifold = info.base.components["actuator"].values[par.split(".")[1]]
        vol = math.pi * line.inner_diameter ** 2 / 4 * line.length
        assert dae.parameter_value(par) == pytest.approx(manifold + vol, rel=1e-12)


LINE_TOML = """
connections = [["supply.P", "valve.P"], ["tank.T", "valve.T"], ["valve.B", "actuator.B"],
               ["actuator.D", "tank.T"]]
[components.supply]
type = "pressure-source"
[components.tank]
type = "tank"
[components.valve]
type = "flow-source-valve"
[components.actuator]
type = "actuator"
[lines.l1]
{body}
"""


@pytest.mark.parametrize("body, message", [
    ('from = "valve.A"\nto = "actuator.A"\nlength = "1 m"', "lines.l1.inner_diameter: missing"),
    ('from = "valve.Z"\nto = "actuator.A"\nlength = "1 m"\ninner_diameter = "1 cm"',
     "lines.l1.from: 'valve.Z' is not a hydraulic port"),
    ('from = "valve.A"\nto = "supply.P"\nlength = "1 m"\ninner_diameter = "1 cm"',
     "lines.l1.to: 'supply.P' must be a chamber port"),
    ('from = "valve.A"\nto = "actuator.A"\nlength = "1"\ninner_diameter = "1 cm"',
     "lines.l1.length"),
    ('from = "valve.A"\nto = "actuator.A"\nlength = "-1 m"\ninner_diameter = "1 cm"',
     "lines.l1.length: must be positive"),
    ('from = "valve.A"\nto = "actuator.A"\nlength = "1 m"\ninner_diameter = "1 cm"\n'
     'representation = "exact"', "lines.l1.representation: 'exact' is frequency-domain only"),
    ('from = "valve.A"\nto = "actuator.A"\nlength = "1 m"\ninner_diameter = "1 cm"\n'
     'representation = "modal:two"', "lines.l1.representation"),
    ('from = "valve.A"\nto = "actuator.A"\nlength = "1 m"\ninner_diameter = "1 cm"\n'
     'colour = "red"', "lines.l1.colour: unknown key of a line"),
    ('from = "valve.B"\nto = "actuator.B"\nlength = "1 m"\ninner_diameter = "1 cm"',
     "connections joins valve.B and actuator.B directly too"),
])
def test_bad_line_tables_name_the_field(body, message):
    with pytest.raises(InputError) as err:
        loads_model(LINE_TOML.format(body=body), "m.toml")
    assert message in str(err.value)
    assert str(err.value).startswith("m.toml: ")


# ---- the exact composition ------------------------------------------------------------------
def _blocked_chamber_system(E: float, V_10: float) -> System:
    act = Actuator("actuator", effects={"bearing_leakage": False, "end_stops": False},
                   M=1e12, b=0.0, E=E, V_10=V_10)
    system = System("blocked", [FlowSource("src"), act, Plug("plug"), Tank("drain")])
    system.connect("actuator.B", "plug.a")
    system.connect("actuator.D", "drain.T")
    return system


def test_exact_composition_is_the_chamber_terminated_four_pole():
    """Flow source -> 1.6 m line -> blocked chamber (PHYSICS.md §4 example geometry)."""
    E, V_10 = 1.4e9, 2.5e-4
    system = _blocked_chamber_system(E, V_10)
    line = LineSpec("l1", "src.P", "actuator.A", length=1.6, inner_diameter=0.012,
                    rho=870.0, E=E, nu=3.2e-5)
    f = np.logspace(0.5, 3.2, 300)
    at = {"actuator.x": 0.575, "actuator.v": 0.0, "actuator.p_1": 1e7, "actuator.p_2": 1e7,
          "src.Q": 0.0}
    for friction in ("lossless", "dissipative"):
        res = exact_frequency_response(system, [line], "src.Q", "actuator.p_1", f, at=at,
                                       free=[], friction=friction)
        V_c = V_10 + 1.5e-3 * 0.575
        ref, _ = chamber_terminated(line.geometry, 2j * np.pi * f, friction, V_c)
        np.testing.assert_allclose(res.response.h, ref, rtol=1e-6)


def _default_bode(spec: str | None, f: np.ndarray, output: str = "dp"):
    _, info = load_model(None, lines=spec)
    op = trim(info.dae, at=info.operating_point)
    ss = linearise(info.dae, op, inputs=["u"], outputs=[output])
    return bode(ss, "u", output, f), ss


def test_exact_tends_to_the_volume_representation_at_low_frequency():
    f = np.logspace(-0.5, 1.0, 40)
    _, info = load_model(None)
    exact = exact_frequency_response(info.base, info.lines, "u", "dp", f,
                                     at=info.operating_point, friction="lossless").response
    vol, _ = _default_bode(None, f)
    np.testing.assert_allclose(exact.h, vol.h, rtol=3e-3)


def _peaks(fr, fmin: float):
    pk, _ = find_peaks(fr.mag_db, prominence=3.0)
    return fr.f_hz[pk][fr.f_hz[pk] > fmin]


def test_exact_lines_add_badly_damped_resonances_absent_with_volume():
    f = np.logspace(1, np.log10(1500), 3000)
    _, info = load_model(None)
    exact = exact_frequency_response(info.base, info.lines, "u", "dp", f,
                                     at=info.operating_point).response
    vol, _ = _default_bode(None, f)
    line_1 = info.lines[0].geometry
    peaks = _peaks(exact, 50.0)
    assert peaks.size >= 3                       # a series
    assert _peaks(vol, 50.0).size == 0           # no waves, no line resonances
    assert line_1.c / (4 * line_1.length) < peaks[0] < line_1.c / (2 * line_1.length)
    # half-power width of the first line peak: zeta = df / (2 f0) < 0.1
    k = int(np.argmin(abs(f - peaks[0])))
    half = exact.mag_db[k] - 3.0
    lo = k
    while exact.mag_db[lo] > half:
        lo -= 1
    hi = k
    while exact.mag_db[hi] > half:
        hi += 1
    assert (f[hi] - f[lo]) / (2 * f[k]) < 0.1


@pytest.mark.xfail(strict=True, reason="issue 3 claim on the embedded default's data: measured "
                   "first line resonance of ΔP/u 204-206 Hz (line_1 1.6 m: c/4L = 198 Hz) "
                   "against the valve's −90° frequency 118 Hz; the lines of PHYSICS.md §4 put "
                   "the first mode above, not below, the valve's −90° frequency")
def test_first_line_resonance_of_the_default_is_below_the_valve_f90():
    f = np.logspace(1, np.log10(1500), 3000)
    _, info = load_model(None)
    exact = exact_frequency_response(info.base, info.lines, "u", "dp", f,
                                     at=info.operating_point).response
    first = _peaks(exact, 50.0)[0]
    f90 = valve_f90_hz(info.dae)
    assert first < f90, (first, f90)


@pytest.mark.parametrize("spec", ["modal:4", "lumped:16"])
def test_time_domain_lines_show_badly_damped_modes_in_dp(spec):
    f = np.logspace(1, 3, 1500)
    fr, ss = _default_bode(spec, f)
    vol, ss_vol = _default_bode("volume", f)
    def badly_damped(s):  # the valve has its own modes: count what the lines add
        return [r["freq_hz"] for r in modal_table(s).rows
                if r["freq_hz"] > 150 and r["damping"] < 0.1]
    assert len(badly_damped(ss)) >= len(badly_damped(ss_vol)) + 3
    assert _peaks(fr, 150.0).size >= 2 and _peaks(vol, 150.0).size == 0


def test_exact_agrees_with_converged_lumped_and_with_modal_at_low_frequency():
    _, info = load_model(None)
    # 40 frequencies below 150 Hz and a fine band around the first line mode (fast: the
    # lumped:64 model has 260 states)
    f = np.concatenate([np.logspace(0, np.log10(149), 40), np.linspace(170, 250, 120)])
    exact = exact_frequency_response(info.base, info.lines, "u", "dp", f,
                                     at=info.operating_point, friction="linear").response
    lumped, _ = _default_bode("lumped:64", f)
    # the C-first segment order converges as 1/N: 64 segments put the first mode ~0.8 % low
    assert _peaks(lumped, 150)[0] == pytest.approx(_peaks(exact, 150)[0], rel=0.015)
    low = f < 150
    np.testing.assert_allclose(lumped.h[low], exact.h[low], rtol=0.02)
    dissipative = exact_frequency_response(info.base, info.lines, "u", "dp", f,
                                           at=info.operating_point).response
    modal, _ = _default_bode("modal:4", f)
    np.testing.assert_allclose(modal.h[low], dissipative.h[low], rtol=0.02)


# ---- the peer circuit against Hopsan --------------------------------------------------------
@pytest.mark.parametrize("run", ["step", "sine"])
def test_peer_circuit_reproduces_hopsan(run):
    bench = _bench()
    ref, sim, *_ = bench.run_peer(run, "CVODES")
    for col in ("x_p", "v_p"):
        assert bench.nrmse(sim[col], ref[col]) < 0.01, col
    for col in ("p_chamber_1", "p_chamber_2", "p_valve_a", "p_valve_b"):
        assert bench.nrmse(sim[col], ref[col]) < 0.03, col


def test_peer_circuit_with_lossless_modal_lines_reproduces_hopsan():
    """The peer's lines are lossless (ν = 0): modal:4 with undamped modes, first 0.3 s of the
    step run (through the valve step at 0.1 s and the transient of the lines)."""
    bench = _bench()
    ref, sim, *_ = bench.run_peer("step", "CVODES", "modal:4", 0.3)
    for col in ("x_p", "v_p"):
        assert bench.nrmse(sim[col], ref[col]) < 0.01, col
    for col in ("p_chamber_1", "p_chamber_2", "p_valve_a", "p_valve_b"):
        assert bench.nrmse(sim[col], ref[col]) < 0.03, col


def test_peer_model_matches_the_readme_steady_velocity():
    """README check: v = C_q w x_v √(2(p_s − p_A)/ρ) with p_A + p_B = p_s + p_t, plus the
    viscous load b v = A (p_A − p_B), solved for v; ≈ 0.1585 m/s."""
    bench = _bench()
    ref, sim, *_ = bench.run_peer("step", "CVODES", "volume")
    assert sim["v_p"][-1] == pytest.approx(ref["v_p"][-1], rel=2e-3)
    assert sim["x_p"][-1] == pytest.approx(ref["x_p"][-1], rel=2e-3)


# ---- the command line -----------------------------------------------------------------------
def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_simulates_the_peer_run_from_rest(capsys, tmp_path):
    """``simulate --from-rest --pressures 1bar``: the peer's start (every pressure at 1 bar,
    at rest, piston at the model's 0.5 m; ``--x0`` sets it again) and its valve step
    reproduce Hopsan's end values (the README's steady velocity ≈ 0.1585 m/s)."""
    csv_path = tmp_path / "peer.csv"
    code, _, _ = run(capsys, "simulate", str(ROOT / "models" / "peer_hopsan.toml"),
                     "--from-rest", "--pressures", "1bar", "--x0", "x=500mm",
                     "--input", "u=step(0.1, 0.5)", "--duration", "2 s", "--points", "201",
                     "--output", "v", "x", "actuator.p_1", "--csv", str(csv_path))
    assert code == 0
    header = csv_path.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert header[:3] == ["t [s]", "v [m/s]", "x [m]"]
    data = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    sim = {h.split(" [")[0]: data[:, i] for i, h in enumerate(header)}
    ref = _bench().read_hopsan("step")
    assert sim["v"][0] == 0.0 and sim["x"][0] == 0.5
    assert sim["actuator.p_1"][0] == pytest.approx(1e5)
    assert sim["v"][-1] == pytest.approx(ref["v_p"][-1], rel=2e-3)
    assert sim["x"][-1] == pytest.approx(ref["x_p"][-1], rel=2e-3)
    for argv, message in ((["--pressures", "1bar"], "only with --from-rest"),
                          (["--x0", "u=1"], "only a state")):
        code, _, err = run(capsys, "simulate", "--duration", "0.01 s", *argv)
        assert code == 2 and message in err, err


def test_cli_bode_exact_and_refusals(capsys, tmp_path):
    csv_path = tmp_path / "b.csv"
    code, out, _ = run(capsys, "bode", "--input", "u", "--output", "dp", "--lines", "exact",
                       "--fmin", "10", "--fmax", "600", "--points", "400", "--csv",
                       str(csv_path))
    assert code == 0
    data = np.loadtxt(csv_path, delimiter=",", skiprows=1)
    _, info = load_model(None)
    ref = exact_frequency_response(info.base, info.lines, "u", "dp", data[:, 0],
                                   at=info.operating_point).response
    np.testing.assert_allclose(data[:, 1], ref.mag_db, atol=1e-6)
    for cmd in (["simulate", "--duration", "0.01"], ["linearize"]):
        code, _, err = run(capsys, *cmd, "--lines", "exact")
        assert code == 2 and "frequency-domain only" in err and len(err.splitlines()) == 1
    code, _, err = run(capsys, "linearize", "models/pilot_valve.toml", "--lines", "volume")
    assert code == 2 and "states no [lines]" in err


@pytest.mark.parametrize("spec", ["volume", "modal:2", "lumped:4"])
def test_cli_lines_on_linearize_bode_simulate(capsys, tmp_path, spec):
    import json

    js = tmp_path / "lin.json"
    code, _, _ = run(capsys, "linearize", "--lines", spec, "--json", str(js))
    assert code == 0
    n_states = len(json.loads(js.read_text())["states"])
    base = 0 if spec == "volume" else 4
    assert n_states > base  # the lines add states unless they are volume
    code, out, _ = run(capsys, "bode", "--input", "u", "--output", "dp", "--lines", spec,
                       "--points", "50")
    assert code == 0 and "dp" in out
    code, out, _ = run(capsys, "simulate", "--lines", spec, "--input", "u=step(0.001, 0.01)",
                       "--duration", "0.005", "--points", "11", "--output", "x")
    assert code == 0 and "final" in out
