"""The Hopsan peer circuit (``models/peer_hopsan.toml``, ``../shared/peer/README.md``) simulated for
its step and sine runs; prints the NRMSE against Hopsan's results and, last, the ratio of
simulated time to wall-clock time.

``python benchmarks/bench_peer.py [--lines REPR] [--quick]``: REPR as ``hydrodesign --lines``
(default: the model file's own, lumped lines); ``--quick`` simulates only the first 0.3 s of the
step run. The ratio is the simulated seconds per wall-clock second of the CVODES/IDAS runs
(:func:`hydrodesign.core.simulate.simulate`), without model loading and flattening.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from hydrodesign.core.simulate import simulate, sine, step, value_of
from hydrodesign.modelfile import load_model

ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "models" / "peer_hopsan.toml"
PEER = ROOT.parent / "shared" / "peer"
#: Hopsan column -> hydrodesign variable of the peer model (README "Columns"). Flows out of the
#: valve ports are the valve outputs Q_A/Q_B; the chamber-end pressures are the actuator's.
COLUMNS = {"x_v": "valve.x", "p_valve_a": "valve.A.p", "p_valve_b": "valve.B.p",
           "p_chamber_1": "actuator.p_1", "p_chamber_2": "actuator.p_2",
           "q_valve_a": "valve.Q_A", "q_valve_b": "valve.Q_B", "x_p": "actuator.x",
           "v_p": "actuator.v"}
RUNS = {"step": "hopsan_step.csv", "sine": "hopsan_sine.csv"}


def read_hopsan(run: str) -> dict[str, np.ndarray]:
    """The columns of one Hopsan result file (SI)."""
    with open(PEER / RUNS[run], newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    data = np.array(rows[1:], dtype=float)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def initial_state(dae, pressure: float = 1e5, piston: float = 0.5) -> dict[str, float]:
    """The peer's initial state: piston at ``piston``, at rest, spool centred, every pressure
    state at ``pressure`` and every other state (velocities, line flows) zero."""
    x0 = {}
    for s in dae.states:
        x0[s.name] = pressure if s.unit == "Pa" else 0.0
    x0["actuator.x"] = piston
    return x0


def nrmse(sim: np.ndarray, ref: np.ndarray) -> float:
    """Root-mean-square error over the range (max − min) of the reference."""
    return float(np.sqrt(np.mean((sim - ref) ** 2)) / (np.max(ref) - np.min(ref)))


def run_peer(run: str, lines: str | None = None, t_end: float | None = None):
    """Simulate one run on Hopsan's time grid; returns (hopsan columns, {column: simulated},
    simulated seconds, wall seconds of the simulation)."""
    _, info = load_model(MODEL, lines=lines)
    dae = info.dae
    ref = read_hopsan(run)
    t = ref["t"] if t_end is None else ref["t"][ref["t"] <= t_end]
    x_max = dae.parameter_value("valve.x_max")
    # README: step 0 -> 0.5 mm at 0.1 s; sine 0.5 mm at 0.5 Hz (u = x_v_cmd / x_max)
    command = step(0.1, 0.5e-3 / x_max) if run == "step" else sine(0.5, 0.5e-3 / x_max)
    wall = time.perf_counter()
    res = simulate(dae, t, inputs={"valve.u": command}, x0=initial_state(dae), rtol=1e-7,
                   atol=1e-9)
    wall = time.perf_counter() - wall
    sim = {col: np.asarray(value_of(res, dae, name), dtype=float).ravel()
           for col, name in COLUMNS.items()}
    return {k: v[:t.size] for k, v in ref.items()}, sim, float(t[-1] - t[0]), wall


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lines", default=None, help="line representation (default: the file's)")
    ap.add_argument("--quick", action="store_true", help="0.3 s of the step run only")
    args = ap.parse_args()
    simulated = wall = 0.0
    for run in (("step",) if args.quick else tuple(RUNS)):
        ref, sim, t_sim, t_wall = run_peer(run, args.lines, 0.3 if args.quick else None)
        simulated += t_sim
        wall += t_wall
        errs = ", ".join(f"{col} {100 * nrmse(sim[col], ref[col]):.2f} %" for col in COLUMNS)
        print(f"{run}: {t_sim:g} s simulated in {t_wall:.2f} s; NRMSE {errs}")
    print(f"simulated time per wall time: {simulated / wall:.3g}")


if __name__ == "__main__":
    main()
