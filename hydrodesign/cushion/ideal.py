"""The idealised cushion problem whose optimum is known in closed form (PHYSICS.md §7).

Model: rigid oil (no compressibility), a turbulent drain of open area A(ξ) and a constant
driving force F on the piston of the cushion area A_p; the cushion pressure follows from the
outflow Q = A_p v through the orifice law Q = C_d A √(2p/ρ) (PHYSICS.md §7):

    p = ρ/2 · (A_p v / (C_d A))²,      M dv/dt = −(A_p p − F).

With the penetration ξ as independent variable and w = v², dw/dξ = −2a with
a = (A_p p − F)/M. The design problem "minimise the peak deceleration max_ξ a(ξ) over the area
profile A(ξ), from v₀ at ξ = 0 to v_f at ξ = s_c" has the analytic optimum of constant
deceleration a* = (v₀² − v_f²)/(2 s_c): v(ξ) = √(v₀² − 2a*ξ) (= v₀√(1 − ξ/s_c) for v_f = 0),
constant pressure p* = (M a* + F)/A_p and the area A(ξ) = A_p v(ξ) / (C_d √(2p*/ρ)) ∝ v(ξ).

:func:`optimal_area_profile` solves this problem numerically (CasADi Opti + Ipopt, trapezoidal
rule in ξ on n intervals, areas at the nodes free, epigraph variable for the peak) without
using the analytic answer; :func:`analytic_area_profile` is the closed form to compare with.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass(frozen=True)
class IdealCase:
    """Data of the idealised stop (SI)."""

    mass: float
    v0: float
    area_piston: float
    length: float
    force: float = 0.0
    v_final: float = 0.0
    cd: float = 0.7
    rho: float = 870.0

    @property
    def deceleration(self) -> float:
        """a* = (v₀² − v_f²)/(2 s_c)."""
        return (self.v0**2 - self.v_final**2) / (2.0 * self.length)

    @property
    def pressure(self) -> float:
        """p* = (M a* + F)/A_p."""
        return (self.mass * self.deceleration + self.force) / self.area_piston


def analytic_area_profile(case: IdealCase, xi: np.ndarray) -> np.ndarray:
    """A(ξ) = A_p v(ξ) / (C_d √(2p*/ρ)), v(ξ) = √(v₀² − 2a*ξ) (module docstring)."""
    v = np.sqrt(np.maximum(case.v0**2 - 2.0 * case.deceleration * np.asarray(xi), 0.0))
    return case.area_piston * v / (case.cd * math.sqrt(2.0 * case.pressure / case.rho))


def optimal_area_profile(case: IdealCase, intervals: int = 60
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ξ nodes, optimal open area, deceleration) of the min-max-deceleration NLP.

    Decision variables: c_k = (A_ref/A_k)² at the nodes (A_ref the entry area of the
    analytic optimum, used only for scaling), w_k = v_k²/v₀², the peak ratio."""
    n = intervals
    xi = np.linspace(0.0, case.length, n + 1)
    h = case.length / n
    a_ref = case.deceleration
    area_ref = float(analytic_area_profile(case, np.array([0.0]))[0])
    opti = ca.Opti()
    c = opti.variable(n + 1)               # (A_ref / A)², O(1): makes p bilinear in (c, w)
    w_s = opti.variable(n + 1)             # v² / v₀²
    peak_s = opti.variable()               # max a / a_ref
    w = w_s * case.v0**2
    p = 0.5 * case.rho * case.area_piston**2 * w * c / (case.cd * area_ref) ** 2
    acc = (case.area_piston * p - case.force) / case.mass
    opti.subject_to(w_s[0] == 1.0)
    opti.subject_to(w[n] == case.v_final**2)
    opti.subject_to(w[1:] - w[:-1] == -h * (acc[1:] + acc[:-1]))
    opti.subject_to(acc / a_ref <= peak_s)
    opti.subject_to(opti.bounded(1e-2, c, 1e6))
    opti.subject_to(w_s >= 0)
    # a deliberately poor start: a straight area taper and a linear v
    opti.set_initial(c, np.linspace(1.5, 0.2, n + 1) ** -2)
    opti.set_initial(w_s, np.linspace(1.0, (case.v_final / case.v0) ** 2, n + 1))
    opti.set_initial(peak_s, 3.0)
    opti.minimize(peak_s)
    opti.solver("ipopt", {"print_time": False},
                {"print_level": 0, "sb": "yes", "tol": 1e-10, "max_iter": 500})
    sol = opti.solve()
    area = area_ref / np.sqrt(np.array(sol.value(c)).ravel())
    return xi, area, np.array(sol.value(acc)).ravel()
