"""Benchmark: a multistart of the grey-box SIDF fit on one NLP (``GreyBoxFit.solve_starts``,
the starts as data of the NLP) against one NLP built per start (what the diagnosis's
multistart did before).

Problem: the acceptance case of ``bench_identify.py`` (a virtual-rig campaign of the nominal
model of ``../shared/data/example_c`` with E −10 %, M +5 %, pilot frequencies −8 %), fitted
from the nominal start with the bulk modulus started at 0.4, 1 and 2.5 × nominal (the start
factors of the diagnosis's multistart candidates, ``diagnosis.candidates.MULTI_STARTS``).
Printed: per start the optimum of both ways (they must agree: the restarted NLP is the one
built at that start), the best start's cost, the wall-clock times (construction and solves
together) and their ratio, measured in this run.

    python benchmarks/bench_multistart.py
"""

from __future__ import annotations

import time

from bench_identify import PARAMS, problem

from hydrodesign.diagnosis.candidates import MULTI_STARTS
from hydrodesign.identification.fit import GreyBoxFit


def main() -> None:
    nom, truth, pts = problem()
    e0 = nom.parameter_value("actuator.E")
    starts = [({"actuator.E": f * e0}, None) for f in MULTI_STARTS]

    t0 = time.perf_counter()
    rebuilt = [GreyBoxFit(nom, pts, PARAMS, start=s).solve() for s, _ in starts]
    t_rebuilt = time.perf_counter() - t0

    t0 = time.perf_counter()
    one = GreyBoxFit(nom, pts, PARAMS, start=starts[0][0], restart=["actuator.E"])
    restarted = []
    for s, a in starts:
        one.restart(s, a)
        restarted.append(one.solve())
    t_one = time.perf_counter() - t0

    print(f"{'E start':>10} {'E fitted (rebuilt)':>20} {'E fitted (one NLP)':>20} "
          f"{'cost (rebuilt)':>15} {'cost (one NLP)':>15}  status (rebuilt / one NLP)")
    for (s, _), a, b in zip(starts, rebuilt, restarted, strict=True):
        print(f"{s['actuator.E'] / e0:9.2f}x {a.params['actuator.E']:20.6g} "
              f"{b.params['actuator.E']:20.6g} {a.cost:15.8g} {b.cost:15.8g}  "
              f"{a.status} / {b.status}")
    best = min(restarted, key=lambda r: (not r.converged, r.cost))
    print(f"truth E {truth.parameter_value('actuator.E'):.6g}; best start's E "
          f"{best.params['actuator.E']:.6g}")
    print(f"one NLP per start: {t_rebuilt:.2f} s; one NLP restarted: {t_one:.2f} s")
    print(f"time ratio rebuilt / restarted: {t_rebuilt / t_one:.2f}")


if __name__ == "__main__":
    main()
