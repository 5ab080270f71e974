"""The command line on the embedded default model: every command runs and writes its files.

Facts from outside the code: a valve-driven actuator is an integrator from valve command to
piston position at low frequency (−20 dB/decade, phase near −90°, PHYSICS.md §3); a linear model
has n×n A, n×m B, p×n C, p×m D; CLI errors are one line with exit status 2 (the CLI contract).
"""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrodesign.cli import main
from hydrodesign.io import atomic_write


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_info_json_lists_the_model(capsys):
    code, out, _ = run(capsys, "info", "--json")
    assert code == 0
    d = json.loads(out)
    for key in ("components", "states", "inputs", "outputs", "parameters", "model"):
        assert key in d
    assert d["model"]["name"] == "simona_actuator"
    names = {p["name"]: p for p in d["parameters"]}
    assert names["actuator.stroke"]["value"] == pytest.approx(1.15)   # SI
    assert any(s["name"] == "actuator.x" for s in d["states"])


def test_info_text(capsys):
    code, out, _ = run(capsys, "info")
    assert code == 0 and "actuator.stroke" in out and "states:" in out


def test_trim_with_units(capsys, tmp_path):
    out_json = tmp_path / "op.json"
    code, out, _ = run(capsys, "trim", "--at", "x=0.3m", "actuator.F_ext=1 kN",
                       "--json", str(out_json))
    assert code == 0
    op = json.loads(out_json.read_text())["operating_point"]
    assert op["actuator.x"] == pytest.approx(0.3)
    assert op["actuator.F_ext"] == pytest.approx(1000.0)
    # static force balance (PHYSICS.md §3, v = 0): A1 p1 − A2 p2 + F_ext = 0
    assert op["actuator.F_hyd"] == pytest.approx(-1000.0, abs=1.0)


def test_linearize_json_and_mat(capsys, tmp_path):
    js, mat = tmp_path / "lin.json", tmp_path / "lin.mat"
    code, _, _ = run(capsys, "linearize", "--at", 'actuator.x="575 mm"', "--json", str(js),
                     "--mat", str(mat))
    assert code == 0
    d = json.loads(js.read_text())
    for key in ("A", "B", "C", "D", "states", "inputs", "outputs", "operating_point"):
        assert key in d
    n, m, p = len(d["states"]), len(d["inputs"]), len(d["outputs"])
    assert np.shape(d["A"]) == (n, n) and np.shape(d["B"]) == (n, m)
    assert np.shape(d["C"]) == (p, n) and np.shape(d["D"]) == (p, m)
    assert d["operating_point"]["actuator.x"] == pytest.approx(0.575)
    # names as `hydrodesign info` gives them, so A's rows can be looked up by state name
    assert "actuator.x" in d["states"] and "valve.u" in d["inputs"]
    import scipy.io

    m_data = scipy.io.loadmat(mat)
    assert np.allclose(m_data["A"], np.array(d["A"]))
    assert m_data["operating_point_names"].size == len(d["operating_point"])


def test_bode_csv_png_integrator(capsys, tmp_path):
    out_csv, png = tmp_path / "bode.csv", tmp_path / "bode.png"
    code, _, _ = run(capsys, "bode", "--input", "u", "--output", "x", "--fmin", "0.01",
                     "--fmax", "1 kHz", "--points", "61", "--csv", str(out_csv),
                     "--png", str(png))
    assert code == 0
    rows = list(csv.reader(out_csv.open()))
    assert rows[0] == ["f_hz", "mag_db", "phase_deg"]
    f, mag, phase = np.array(rows[1:], dtype=float).T
    assert f.size == 61 and f[0] == pytest.approx(0.01) and f[-1] == pytest.approx(1000.0)
    # integrator from valve command to position at low frequency: −20 dB/decade, phase ≈ −90°
    decade = int(np.argmin(np.abs(f - 0.1)))                     # one decade, 0.01 -> 0.1 Hz
    assert f[decade] == pytest.approx(0.1)
    assert mag[0] - mag[decade] == pytest.approx(20.0, abs=0.5)
    assert phase[0] % 360.0 == pytest.approx(270.0, abs=5.0)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_simulate_csv_png(capsys, tmp_path):
    out_csv, png = tmp_path / "sim.csv", tmp_path / "sim.png"
    code, out, _ = run(capsys, "simulate", "--input", "u=sine(10 Hz, 0.05)", "--duration",
                       "20 ms", "--points", "41", "--output", "u", "x", "dp",
                       "--csv", str(out_csv), "--png", str(png))
    assert code == 0
    rows = list(csv.reader(out_csv.open()))
    assert rows[0] == ["t [s]", "u [1]", "x [m]", "dp [Pa]"]
    data = np.array(rows[1:], dtype=float)
    assert data.shape == (41, 4) and data[-1, 0] == pytest.approx(0.02)
    t, u = data[:, 0], data[:, 1]
    assert np.allclose(u, u[0] + 0.05 * np.sin(2 * np.pi * 10 * t), atol=1e-9)
    assert png.exists()
    # the headers carry units, and the file reads back as an input by its column's name
    again = tmp_path / "again.csv"
    code, _, _ = run(capsys, "simulate", "--input", f"u=csv({out_csv}, u)", "--duration",
                     "20 ms", "--points", "41", "--output", "u", "--csv", str(again))
    assert code == 0
    back = np.array(list(csv.reader(again.open()))[1:], dtype=float)
    assert np.allclose(back[:, 1], u, atol=1e-9)


@pytest.mark.parametrize(("argv", "needle"), [
    (["trim", "--at", "nosuch=1"], "nosuch"),
    (["trim", "--at", "x=3 bar"], "--at x"),
    (["trim", "--at", "x=3"], '"3 m"'),
    (["bode", "--input", "x", "--output", "x"], "--input x"),
    (["bode", "--input", "u", "--output", "nothing"], "--output nothing"),
    (["simulate", "--input", "u=square(1, 2)", "--duration", "1 s"], "square"),
    (["simulate", "--input", "u=0.1", "--duration", "1 kg"], "--duration"),
    (["linearize", "--frob"], "--frob"),
    (["info", "no_such_model.toml"], "no_such_model.toml"),
])
def test_bad_argument_is_one_line_exit_2(capsys, argv, needle):
    code, out, err = run(capsys, *argv)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hydrodesign: error: ")
    assert needle in lines[0]


def test_help_exits_0(capsys):
    code, out, _ = run(capsys, "bode", "--help")
    assert code == 0 and "--input" in out


def test_module_entry_point_exit_status(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[components.a]\ntype = "nonsense"\n')
    r = subprocess.run([sys.executable, "-m", "hydrodesign", "info", str(bad)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines() == [r.stderr.strip()]
    assert "components.a.type" in r.stderr and str(bad) in r.stderr


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("half a file")
        raise RuntimeError("failure while writing")
    assert list(tmp_path.iterdir()) == []
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_write(target) as fh:
        fh.write("new")
        raise RuntimeError("again")
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]
    fresh = tmp_path / "fresh.json"
    with atomic_write(fresh) as fh:
        fh.write("{}")
    umask = os.umask(0)
    os.umask(umask)
    assert fresh.stat().st_mode & 0o777 == 0o666 & ~umask   # as open(..., "w"), not 0600


@pytest.mark.xdist_group("default_report")  # conftest.py: the one default-report build
def test_report_writes_a_pdf():
    from test_report import DEFAULT_ARGV, cli_report  # the session's one default-report build

    built = cli_report(DEFAULT_ARGV)   # `hydrodesign report --out report.pdf` through main()
    assert built.code == 0
    assert Path(built.pdf).read_bytes()[:5] == b"%PDF-"
