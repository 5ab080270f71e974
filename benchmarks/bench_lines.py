"""Benchmark: simulation cost of transmission-line models (embedded default model, both lines).

1. Cost against the number of modes: the default model with ``modal:N`` lines, N = 1, 2, 4, 8,
   simulated for 0.2 s from the mid-stroke trim with a 50 Hz sine on the valve command
   (CVODES); printed: states, wall time, and the growth (fitted exponent of time ~ N^k and
   ratio per doubling). Each line has N + 3 modes (N kept, 3 residual) with about five states
   each (``components/line.py``). N > 8 is left out: from N ≈ 9 CVODES needs ever smaller
   steps with many Newton convergence failures (measured, 0.02 s of the default model:
   N = 8 1.0 s, 9 5.3 s, 10 34 s, 12 124 s wall), the residual modes of the short line_2
   (0.4 m) ringing at 40–60 kHz against the valve orifice.
2. modal:N against lumped:M at equal accuracy: the u → Δp response of each against the exact
   dissipative composition (:func:`hydrodesign.lines.exact_frequency_response`), accuracy
   1 dB / 5° up to F_MAX; N and M are the smallest meeting it (M searched up to 24: beyond that
   the trim of this model gets slow). Both are then simulated as in 1; printed last: the ratio
   of wall-clock times lumped/modal measured in this run. F_MAX = 150 Hz lies below the first
   line mode (≈ 207 Hz): through the resonance the steady laminar friction of the lumped line
   cannot reach the accuracy for any M (its continuum limit is the linear-friction line, not
   the dissipative one, ``components/line.py``), which is printed too (300 Hz).

    python benchmarks/bench_lines.py
"""

from __future__ import annotations

import math
import time

import numpy as np

from hydrodesign.core.frequency import bode
from hydrodesign.core.linearise import linearise
from hydrodesign.core.simulate import simulate, sine
from hydrodesign.core.trim import trim
from hydrodesign.lines import exact_frequency_response, insert_lines
from hydrodesign.modelfile import load_model

TOL_DB, TOL_DEG = 1.0, 5.0
F_MAX = 150.0
T = np.linspace(0.0, 0.2, 401)


def build(info, spec: str):
    dae = insert_lines(info.base, info.lines, spec).flatten()
    return dae, trim(dae, at=dict(info.operating_point))


def sim_time(dae, op, repeat: int = 2) -> float:
    """Best wall time [s] of the 0.2 s simulation."""
    u0 = op.value("valve.u")
    best = math.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        simulate(dae, T, inputs={"valve.u": sine(50.0, 0.02, offset=u0)}, x0=op)
        best = min(best, time.perf_counter() - t0)
    return best


def error(dae, op, f, h_exact, f_max) -> tuple[float, float]:
    ss = linearise(dae, op, inputs=["valve.u"], outputs=["actuator.dp"])
    m = f <= f_max
    r = bode(ss, "valve.u", "actuator.dp", f_hz=f[m]).h / h_exact[m]
    return (float(np.max(np.abs(20 * np.log10(np.abs(r))))),
            float(np.max(np.abs(np.degrees(np.angle(r))))))


def smallest(info, kind: str, counts, f, h_exact, f_max):
    for n in counts:
        dae, op = build(info, f"{kind}:{n}")
        e = error(dae, op, f, h_exact, f_max)
        if e[0] <= TOL_DB and e[1] <= TOL_DEG:
            return n, dae, op, e
    return None, None, None, None


def main() -> None:
    _, info = load_model(None)
    print("1. simulation cost against the number of modes (0.2 s, 50 Hz sine on valve.u)")
    ns, ts = [], []
    for n in (1, 2, 4, 8):
        dae, op = build(info, f"modal:{n}")
        t = sim_time(dae, op)
        ns.append(n)
        ts.append(t)
        print(f"   modal:{n:<3d} states {dae.x.numel():4d}   {t * 1e3:8.1f} ms")
    k = np.polyfit(np.log(ns), np.log(ts), 1)[0]
    per_doubling = [b / a for a, b in zip(ts, ts[1:], strict=False)]
    print(f"   growth: time ~ N^{k:.2f}; per doubling of N: "
          + ", ".join(f"{r:.2f}x" for r in per_doubling))

    f = np.geomspace(1.0, 300.0, 1500)
    h_ex = exact_frequency_response(info.base, info.lines, "valve.u", "actuator.dp", f,
                                    at=dict(info.operating_point)).response.h
    print(f"2. modal:N against lumped:M at {TOL_DB:g} dB / {TOL_DEG:g} deg up to {F_MAX:g} Hz "
          "(u -> dp against the exact dissipative lines)")
    n, dae_m, op_m, e_m = smallest(info, "modal", (1, 2, 3, 4, 6, 8), f, h_ex, F_MAX)
    m, dae_l, op_l, e_l = smallest(info, "lumped", (1, 2, 3, 4, 6, 8, 12, 16, 24), f, h_ex,
                                   F_MAX)
    m300 = smallest(info, "lumped", (8, 16, 24), f, h_ex, 300.0)[0]
    n300 = smallest(info, "modal", (1, 2, 4), f, h_ex, 300.0)[0]
    print(f"   up to 300 Hz (through the first line mode): modal needs N = {n300}, lumped "
          f"{'M = ' + str(m300) if m300 else 'not reached for M <= 24'}")
    if n is None or m is None:
        print("   accuracy not reached by one of the models; no ratio")
        return
    t_m, t_l = sim_time(dae_m, op_m), sim_time(dae_l, op_l)
    print(f"   modal:{n}  states {dae_m.x.numel():4d}  error {e_m[0]:.2f} dB {e_m[1]:.2f} deg  "
          f"{t_m * 1e3:8.1f} ms")
    print(f"   lumped:{m} states {dae_l.x.numel():4d}  error {e_l[0]:.2f} dB {e_l[1]:.2f} deg  "
          f"{t_l * 1e3:8.1f} ms")
    print(f"ratio of simulation time lumped:{m} / modal:{n} at equal accuracy: {t_l / t_m:.2f}")


if __name__ == "__main__":
    main()
