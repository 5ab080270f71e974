"""Issue 6, item 7: the designed controller and velocity estimator as C code (CasADi code
generation), compiled with gcc and checked sample by sample against scipy's ``dlsim`` of the
same difference equations; the Tustin discretisation checked against its analytic property."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrodesign.cli import main
from hydrodesign.control.codegen import (
    build,
    design_export,
    gcc,
    recorded_inputs,
    run_compiled,
    simulate_python,
)
from hydrodesign.modelfile import load_model

MODEL = "models/simona_reduced.toml"
needs_gcc = pytest.mark.skipif(gcc() is None, reason="gcc is not installed")


@pytest.fixture(scope="module")
def exported():
    system, _ = load_model(MODEL)
    return design_export(system, rate_hz=10_000.0, n_positions=1)


def test_tustin_is_the_warped_continuous_response(exported):
    """Bilinear transform (Franklin, Powell & Workman §6.3.2): H_d(e^{jωT}) equals
    H_c(jω') at ω' = (2/T)·tan(ωT/2), for every input/output pair, up to 0.4·Nyquist."""
    dc = exported
    cont = dc.meta["continuous"]
    A, B, C, D = (np.asarray(cont[k]) for k in "ABCD")
    T = dc.dt
    w = 2 * np.pi * np.logspace(-1, np.log10(0.4 / (2 * T)), 60)
    Hd = dc.frf(w)
    for k, wk in enumerate(w):
        wp = 2 / T * np.tan(wk * T / 2)
        Hc = D + C @ np.linalg.solve(1j * wp * np.eye(A.shape[0]) - A, B)
        assert np.allclose(Hd[k], Hc, rtol=1e-8, atol=1e-12 * np.abs(Hc).max()), wk
    # the discrete controller is stable (|z| < 1) as the continuous one is (Re s < 0)
    assert np.all(np.abs(np.linalg.eigvals(dc.A)) < 1.0)
    assert dc.inputs == ["x_ref", "v_ref", "a_ref", "x", "dp"]
    assert dc.outputs == ["u", "v_hat"]


@needs_gcc
def test_compiled_c_matches_python_sample_by_sample(exported, tmp_path):
    """The gcc-compiled CasADi C code and scipy.signal.dlsim give the same u and v̂ at every
    sample of a 2000-sample record (relative to each signal's range, 1e-12)."""
    dc = exported
    cc = build(dc, tmp_path)
    assert cc.source.read_text().count("casadi_real") > 0 and cc.header.exists()
    U = recorded_inputs(dc, n=2000)
    y_c = run_compiled(cc, U)
    y_py = simulate_python(dc, U)
    assert y_c.shape == y_py.shape == (2000, 2)
    scale = np.abs(y_py).max(axis=0)
    assert np.all(np.abs(y_c - y_py).max(axis=0) <= 1e-12 * scale)


@needs_gcc
def test_observer_output_tracks_velocity(exported, tmp_path):
    """v̂ of the compiled estimator follows the true velocity of a 2 Hz motion that obeys
    M ẍ = A ΔP − b ẋ (the observer's model, estimation.py): error < 2 % of the amplitude after
    the start transient."""
    dc = exported
    system, info = load_model(MODEL)
    dae = info.dae
    M, A, b = (dae.parameter_value(f"actuator.{p}") for p in ("M", "area_1", "b"))
    n = 6000
    t = np.arange(n) * dc.dt
    w, a = 2 * np.pi * 2.0, 0.02
    x = 0.5 + a * np.sin(w * t)
    v = a * w * np.cos(w * t)
    acc = -a * w * w * np.sin(w * t)
    dp = (M * acc + b * v) / A
    sig = {"x_ref": x, "v_ref": v, "a_ref": acc, "x": x, "dp": dp}
    U = np.column_stack([sig[k] for k in dc.inputs])
    y = run_compiled(build(dc, tmp_path), U)
    keep = t > 0.25
    assert np.max(np.abs(y[keep, 1] - v[keep])) < 0.02 * a * w


@needs_gcc
def test_codegen_command(tmp_path):
    out = tmp_path / "c"
    assert main(["control", "codegen", MODEL, "--out", str(out), "--positions", "1",
                 "--rate", "5000"]) == 0
    data = json.loads((out / "controller.json").read_text())
    assert data["dt"] == pytest.approx(2e-4) and data["outputs"] == ["u", "v_hat"]
    assert (out / "ctrl_step.c").exists() and (out / "ctrl_step").exists()
    check = np.loadtxt(out / "check.csv", delimiter=",", skiprows=1)
    assert check.shape[1] == 1 + len(data["inputs"]) + 4
