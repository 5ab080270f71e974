"""Sweeps on dask.distributed and studies from the command line (issue 8, part 1).

Must show: a sweep gives the same numbers on a dask local cluster as serially. Checked here with
a 2-worker local cluster of *processes* (the study's point function is shipped by value, its
model loaded in each worker), for the study ``line_valve_sweep`` and for a Monte-Carlo function
with per-point seeds. The study's numbers are checked against facts from outside the code: the
closed loop at the critical gain has poles on the imaginary axis at the phase crossover
(Nyquist), the hydraulic natural frequency of the linearisation against PHYSICS.md §3, and the
capacitive ΔP response above the resonance (critical gain ∝ chamber volume).
"""

from __future__ import annotations

import csv
import io
import os
import time
from contextlib import redirect_stderr, redirect_stdout
from pathlib import Path

import distributed
import numpy as np
import pytest

from hydrodesign import study as study_mod
from hydrodesign.cli import main
from hydrodesign.errors import InputError
from hydrodesign.report.markup import esc
from hydrodesign.sweep import SweepError, grid_product, sweep, using, with_seeds


@pytest.fixture(scope="module")
def cluster():
    """A local cluster of two single-threaded worker processes, shared by the tests."""
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=logging.ERROR) as c:
        yield c


@pytest.fixture(scope="module")
def client(cluster):
    with distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def lvs():
    return study_mod.load_study("line_valve_sweep")


@pytest.fixture(scope="module")
def serial_rows(lvs):
    return sweep(lvs.evaluate, lvs.grid(quick=True), scheduler="serial", progress=False)


def monte_carlo(point: dict) -> dict:
    """A Monte-Carlo point: mean of 1000 normal samples scaled by the point's spread."""
    rng = np.random.default_rng(point["seed"])
    return {"i": point["i"], "mean": float(point["spread"] * rng.normal(size=1000).mean())}


def failing(point: dict) -> float:
    if point["a"] == 2:
        raise ValueError("no trim at a = 2")
    return float(point["a"])


# ---- the claim of the issue ------------------------------------------------------------------
def test_study_sweep_on_local_cluster_equals_serial(lvs, cluster, serial_rows):
    """Same numbers, bit for bit and in grid order, on the cluster (reached by its address, as
    with --scheduler) as in a plain loop."""
    grid = lvs.grid(quick=True)
    rows = sweep(lvs.evaluate, grid, scheduler=cluster.scheduler_address, progress=False)
    assert rows == serial_rows
    assert [(r["dV_L"], r["f90_Hz"]) for r in rows] == [(1e3 * p["dV"], p["f90"])
                                                         for p in grid]
    assert all(np.isfinite(v) for r in rows for v in r.values())


def test_monte_carlo_with_seeds_is_identical_on_the_cluster(client):
    grid = grid_product(spread=[1.0, 2.0, 3.0], i=list(range(4)))
    serial = sweep(monte_carlo, grid, scheduler="serial", seed=2024, progress=False)
    remote = sweep(monte_carlo, grid, scheduler=client, seed=2024, progress=False)
    assert remote == serial
    assert [r["i"] for r in remote] == [p["i"] for p in grid]
    # the per-point seeds differ, and a different root seed gives different samples
    seeds = [p["seed"] for p in with_seeds(grid, 2024)]
    assert len(set(seeds)) == len(seeds)
    other = sweep(monte_carlo, grid, scheduler="serial", seed=7, progress=False)
    assert other != serial
    # sample means of N(0, s²/1000): within 5 standard errors of zero
    for p, r in zip(grid, serial, strict=True):
        assert abs(r["mean"]) < 5 * p["spread"] / np.sqrt(1000)


def test_a_failing_point_is_named(client):
    grid = [{"a": 1}, {"a": 2}, {"a": 3}]
    for scheduler in ("serial", client):
        with pytest.raises(SweepError, match=r"point 1 \(a=2\).*no trim at a = 2"):
            sweep(failing, grid, scheduler=scheduler, progress=False)
    with pytest.raises(InputError, match="already has a 'seed'"):
        sweep(failing, [{"a": 1, "seed": 3}], scheduler="serial", seed=1, progress=False)
    with pytest.raises(InputError, match="workers"):
        sweep(failing, grid, scheduler="serial", workers=0, progress=False)
    assert sweep(failing, [], scheduler="serial") == []


def slow_elsewhere(point: dict) -> float:
    """The point's value: at once in the process ``point["home"]``, after a minute on a
    worker."""
    if os.getpid() != point["home"]:
        time.sleep(60.0)
    return 2.0 * point["a"]


def test_a_pool_that_loses_every_worker_finishes_here(monkeypatch, capsys):
    """A local pool whose worker processes are all gone (here closed while they compute; on a
    real machine the out-of-memory killer) never completes a future; the sweep says so on
    stderr and computes the unfinished points in this process, in grid order."""
    import logging
    import threading

    import hydrodesign.sweep as sweep_mod

    monkeypatch.setattr(sweep_mod, "POOL_CHECK_S", 1.0)
    grid = [{"a": a, "home": os.getpid()} for a in (1, 2, 3)]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True,
                                  dashboard_address=None, silence_logs=logging.CRITICAL) as c, \
            distributed.Client(c) as client:
        closing = threading.Timer(2.0, c.scale, (0,))
        closing.start()
        t0 = time.monotonic()
        assert sweep(slow_elsewhere, grid, scheduler=client, progress=False) == [2.0, 4.0, 6.0]
        closing.join()
    assert time.monotonic() - t0 < 30.0
    assert "no workers left" in capsys.readouterr().err


# ---- the study's physics (facts from outside the code) ---------------------------------------
def test_critical_gain_puts_closed_loop_poles_on_the_axis(lvs, serial_rows):
    """Nyquist: with u = K (Δp_ref − Δp) the closed loop A − K B C (D = 0) is stable below K_c,
    unstable above, and at K_c has a pole pair at ±j 2π f₁₈₀."""
    for point, row in zip(lvs.grid(quick=True), serial_rows, strict=True):
        ss = lvs.loop_model(point)[0]
        A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
        assert np.allclose(D, 0.0)
        k_c = row["K_c_per_bar"] / 1e5

        def closed(k, A=A, B=B, C=C):
            return np.linalg.eigvals(A - k * B @ C)
        w = 2 * np.pi * row["f180_Hz"]
        lam = closed(k_c)
        nearest = lam[np.argmin(np.abs(lam - 1j * w))]
        assert abs(nearest.real) < 2e-3 * w and nearest.imag == pytest.approx(w, rel=5e-3)
        assert closed(0.9 * k_c).real.max() < 0 < closed(1.1 * k_c).real.max()


def test_hydraulic_frequency_and_capacitive_pressure_response(serial_rows):
    """PHYSICS.md §3: ω_h² = βA²(1/V₁ + 1/V₂)/M; above the resonance Δp answers the valve flow
    as a capacitance V/(2β), so at a fixed valve the critical gain grows with the chamber
    volume and the phase crossover stays at the valve's −90° frequency."""
    for r in serial_rows:
        assert r["f_h_Hz"] == pytest.approx(r["f_h_formula_Hz"], rel=0.01)
        assert r["f180_Hz"] == pytest.approx(r["f90_Hz"], rel=0.03)
    by = {(r["dV_L"], r["f90_Hz"]): r for r in serial_rows}
    dvs = sorted({r["dV_L"] for r in serial_rows})
    for f90 in sorted({r["f90_Hz"] for r in serial_rows}):
        lo, hi = by[(dvs[0], f90)], by[(dvs[-1], f90)]
        assert hi["K_c_per_bar"] / lo["K_c_per_bar"] == pytest.approx(
            hi["V_mid_L"] / lo["V_mid_L"], rel=0.05)


# ---- the command line ------------------------------------------------------------------------
def run_cli(args: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with redirect_stdout(out), redirect_stderr(err):
        rc = main(args)
    return rc, out.getvalue(), err.getvalue()


def test_study_list_names_every_study():
    rc, out, _ = run_cli(["study", "--list"])
    assert rc == 0
    names = [line.split()[0] for line in out.splitlines()]
    on_disk = sorted(p.stem for p in (Path(__file__).resolve().parents[1] / "studies")
                     .glob("*.py") if not p.name.startswith("_"))
    assert names == on_disk and "line_valve_sweep" in names


def test_study_errors_are_one_line():
    rc, _, err = run_cli(["study", "no_such_study"])
    assert rc == 2 and "no such study" in err and "line_valve_sweep" in err
    rc, _, err = run_cli(["study"])
    assert rc == 2 and "--list" in err


def test_cli_study_on_a_cluster_writes_outputs_and_section(cluster, serial_rows, tmp_path):
    out = tmp_path / "lvs"
    rc, text, _ = run_cli(["study", "line_valve_sweep", "--quick", "--out", str(out),
                           "--scheduler", cluster.scheduler_address])
    assert rc == 0
    with open(out / "line_valve_sweep.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [float(r["K_c_per_bar"]) for r in rows] == pytest.approx(
        [r["K_c_per_bar"] for r in serial_rows], rel=1e-9)
    for png in ("line_valve_sweep_gain.png", "line_valve_sweep_frequencies.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    section = (out / "section.typ").read_text(encoding="utf-8")
    conclusions = [line[2:] for line in text.splitlines() if line.startswith("- ")]
    assert len(conclusions) >= 3
    for c in conclusions:
        assert esc(c) in section
    assert 'image("line_valve_sweep_gain.png"' in section
    assert "f180_over_f90_min" in section


def test_section_escapes_text_and_typesets(tmp_path):
    """User text with Typst markup characters prints literally; the section compiles alone."""
    from PIL import Image

    fig = tmp_path / "a_figure.png"
    Image.new("RGB", (40, 30), (200, 50, 50)).save(fig)
    result = {"numbers": {"gain_#1": 2.5, "ratio": float("nan")},
              "conclusions": ["$x$ *is* _big_ #here @ref <lab>"],
              "figures": [fig], "csv": []}
    doc = "Title with #hash and `code`.\n\nIntro ``valve.u`` and :func:`f` (see [1]) — 5th *x*."
    paths = study_mod.write_section("demo", doc, result, tmp_path, pdf=True)
    text = paths[0].read_text(encoding="utf-8")
    assert esc(result["conclusions"][0]) in text
    assert '#raw("valve.u");' in text and '#raw("f");' in text
    assert paths[1].read_bytes()[:4] == b"%PDF"


def test_installed_copy_without_studies_is_refused(monkeypatch, tmp_path):
    fake = tmp_path / "site-packages" / "hydrodesign" / "study.py"
    monkeypatch.setattr(study_mod, "__file__", str(fake))
    with pytest.raises(InputError, match="no studies/ folder"):
        study_mod.list_studies()
    rc, _, err = run_cli(["study", "--list"])
    assert rc == 2 and "source repository" in err


def test_using_sets_the_default_scheduler():
    with using("serial"):
        assert sweep(failing, [{"a": 1}], progress=False) == [1.0]  # no cluster started
