"""Benchmark: a model's describing function from its periodic steady state by single shooting
(``identification.periodic``: Newton on the period map, the monodromy matrix from the
variational equations) against the brute force, simulating from rest until the transient has
died out and taking the first harmonics of the last periods.

Problem: the nominal model of ``../shared/data/example_c`` in the campaign's position loop
(kp = 2 1/m, x = 0.575 m), driven at the 9.75 and 15.4 Hz segments of its ``x057_a050`` run.
The loop's 11 Hz mode is nearly undamped there (ζ ≈ 0.0006 at rest), so the brute force
settles slowly (its decay time 1/(ζω) is about 24 s): it is run for 20, 80 and 320 periods.
Then the same at kp = 3 1/m, beyond the loop's margin at rest, where no record settles.
Printed per segment: ΔP/u of the orbit (dB, degrees) and the brute force's error against it;
the wall-clock times of the shooting (its construction, once per model and run, apart) and
of each brute force, and their ratios, measured in this run.

    python benchmarks/bench_periodic.py
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from hydrodesign.core.frequency import fourier_coefficient
from hydrodesign.core.simulate import simulate, sine
from hydrodesign.identification.campaign import read_campaign
from hydrodesign.identification.periodic import PeriodicResponse
from hydrodesign.identification.rig import R_NAME, U_NAME, XREF_NAME, closed_loop, loop_rest
from hydrodesign.identification.rig_model import model_from_campaign
from hydrodesign.modelfile import loads_model

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "example_c"
RUN = "runs/act_sine_x057_a050.csv.gz"
FREQUENCIES = (9.75287, 15.3801)
PERIODS = (20, 80, 320)
#: periods at the end of a brute-force record whose first harmonics are taken
TAIL = 4


def brute_force(cl, rest, f: float, a: float, x_ref: float, periods: int) -> complex:
    """ΔP₁/U₁ over the last :data:`TAIL` periods of a simulation of ``periods`` periods from
    rest, sampled at 64 points per period."""
    t = np.arange(periods * 64 + 1) / (64 * f)
    res = simulate(cl, t, inputs={R_NAME: sine(f, a), XREF_NAME: x_ref}, x0=rest,
                   outputs=[U_NAME, "actuator.dp"])
    k = t >= t[-1] - TAIL / f - 1e-12
    u1 = fourier_coefficient(t[k], res[U_NAME][k], f, 1)
    y1 = fourier_coefficient(t[k], res["actuator.dp"][k], f, 1)
    return complex(y1 / u1)


def main() -> None:
    camp = read_campaign(DATA)
    _, info = loads_model(model_from_campaign(camp), "nominal")
    run = next(r for r in camp.runs if r.file == RUN)
    for kp in (float(run.controller.kp), 3.0):
        print(f"position loop kp = {kp:g} 1/m")
        compare(info.dae, run, kp)


def compare(dae, run, kp: float) -> None:
    """The table and timings of the module docstring for the loop gain ``kp``."""
    x_ref = float(run.controller.x_ref)
    cl = closed_loop(dae, kp)
    rest = loop_rest(dae, cl, run)
    segs = [s for s in run.segments if any(abs(s.frequency - f) < 1e-3 for f in FREQUENCIES)]

    t0 = time.perf_counter()
    resp = PeriodicResponse(cl, R_NAME, [U_NAME, "actuator.dp"], {XREF_NAME: x_ref})
    t_build = time.perf_counter() - t0
    t0 = time.perf_counter()
    orbit_df = []
    for s in segs:
        orb = resp.orbit(s.frequency, s.amplitude, 0.0,
                         resp.linear_guess(rest.x, s.frequency, s.amplitude), rest.x)
        _, y = resp.harmonics(orb, s.frequency, s.amplitude, 0.0, 1)
        orbit_df.append((complex(y["actuator.dp"][0] / y[U_NAME][0]), orb))
    t_orbit = time.perf_counter() - t0

    print(f"{'f [Hz]':>8} {'orbit dP/u':>22} {'Newton it':>9} "
          + "".join(f"{f'brute force, {n} periods':>31}" for n in PERIODS))
    t_brute = dict.fromkeys(PERIODS, 0.0)
    rows = []
    for s, (g, orb) in zip(segs, orbit_df, strict=True):
        line = (f"{s.frequency:8.3f} {20 * math.log10(abs(g)):9.3f} dB "
                f"{math.degrees(math.atan2(g.imag, g.real)):7.2f}° {orb.iterations:9d}")
        for n in PERIODS:
            t0 = time.perf_counter()
            b = brute_force(cl, rest, s.frequency, s.amplitude, x_ref, n)
            t_brute[n] += time.perf_counter() - t0
            r = b / g
            line += (f"   error {20 * math.log10(abs(r)):+7.3f} dB "
                     f"{math.degrees(math.atan2(r.imag, r.real)):+6.2f}°")
        rows.append(line)
    print("\n".join(rows))
    print(f"time: shooting {t_orbit:.2f} s for {len(segs)} orbits (+ {t_build:.2f} s to build "
          f"the period map and its Jacobian once)")
    for n in PERIODS:
        print(f"      brute force, {n:3d} periods: {t_brute[n]:.2f} s, time ratio brute force / "
              f"shooting {t_brute[n] / t_orbit:.2f} ({t_brute[n] / (t_orbit + t_build):.2f} "
              f"with its construction)")


if __name__ == "__main__":
    main()
