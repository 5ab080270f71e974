"""Workspace of the motion base: the poses whose six legs stay within the stroke.

A pose q is reachable when every leg length is within [L_min, L_min + stroke]; its leg-length
margin is min_i min(L_i − L_min, L_max − L_i) (negative outside). Reported (the usual
motion-base figures, e.g. Advani 1998, ch. 3):

- per DOF: the excursions from the neutral pose along that DOF alone (the others at neutral),
  found by bisection on the margin (the margin is continuous in q, so the boundary is where it
  crosses zero);
- combined: the largest factor λ such that every one of the 2⁶ = 64 corners of the box
  λ·[lower_k, upper_k] (k = the six DOF) is reachable — the share of each DOF's excursion that
  is available whatever the other five do at the same time (corners only: a leg length is not
  convex in the rotations, so interior points are checked on a sample as well).
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from .geometry import Geometry
from .kinematics import DOF, inverse_kinematics, neutral_pose


def margins(geometry: Geometry, pose: np.ndarray) -> np.ndarray:
    """Per leg: min(L − L_min, L_max − L) [m] at ``pose`` (negative: out of stroke)."""
    L = inverse_kinematics(geometry, pose)
    return np.minimum(L - geometry.L_min, geometry.L_max - L)


def margin(geometry: Geometry, pose: np.ndarray) -> float:
    """The smallest leg-length margin at ``pose`` [m]."""
    return float(np.min(margins(geometry, pose)))


@dataclass(frozen=True)
class DofRange:
    """Excursion of one DOF from the neutral pose, the others held: ``lower`` < 0 < ``upper``
    (m or rad), and the leg that reaches its stroke end at each."""

    dof: str
    lower: float
    upper: float
    leg_lower: int
    leg_upper: int


def _bisect(geometry: Geometry, direction: np.ndarray, reach: float, tol: float) -> float:
    q0 = neutral_pose(geometry)
    lo, hi = 0.0, reach
    if margin(geometry, q0 + hi * direction) >= 0:
        return hi
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if margin(geometry, q0 + mid * direction) >= 0 else (lo, mid)
    return lo


def dof_ranges(geometry: Geometry, tol: float = 1e-7) -> list[DofRange]:
    """The six one-DOF excursions (module docstring), within ``tol`` (m or rad)."""
    out = []
    q0 = neutral_pose(geometry)
    for k, dof in enumerate(DOF):
        e = np.zeros(6)
        e[k] = 1.0
        reach = 2.0 * geometry.stroke if k < 3 else np.radians(80.0)
        up = _bisect(geometry, e, reach, tol)
        down = _bisect(geometry, -e, reach, tol)
        leg_up = int(np.argmin(margins(geometry, q0 + up * e))) + 1
        leg_down = int(np.argmin(margins(geometry, q0 - down * e))) + 1
        out.append(DofRange(dof, -down, up, leg_down, leg_up))
    return out


def box_corners(ranges: list[DofRange], scale: float) -> np.ndarray:
    """The 64 corners of the box scale·[lower_k, upper_k] as pose offsets (rows)."""
    return np.array([[scale * (r.upper if s else r.lower) for r, s in zip(ranges, signs,
                                                                          strict=True)]
                     for signs in itertools.product((0, 1), repeat=6)])


def combined_scale(geometry: Geometry, ranges: list[DofRange], samples: int = 2000,
                   seed: int = 0, tol: float = 1e-6) -> float:
    """The largest λ with all corners (and ``samples`` random interior points) of the box
    λ·ranges reachable (module docstring), by bisection."""
    q0 = neutral_pose(geometry)
    rng = np.random.default_rng(seed)
    unit = rng.uniform(0.0, 1.0, (samples, 6))
    lower = np.array([r.lower for r in ranges])
    upper = np.array([r.upper for r in ranges])
    interior = lower + unit * (upper - lower)

    def ok(lam: float) -> bool:
        points = np.vstack([box_corners(ranges, lam), lam * interior])
        return all(margin(geometry, q0 + d) >= 0 for d in points)

    lo, hi = 0.0, 1.0
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def sample_reachable(geometry: Geometry, ranges: list[DofRange], n: int, seed: int = 0,
                     batch: int = 2000) -> np.ndarray:
    """``n`` poses drawn uniformly from the box of the one-DOF ranges and kept if reachable
    (rejection sampling: uniform over the reachable part of the box)."""
    q0 = neutral_pose(geometry)
    rng = np.random.default_rng(seed)
    lower = np.array([r.lower for r in ranges])
    upper = np.array([r.upper for r in ranges])
    out: list[np.ndarray] = []
    for _ in range(1000):
        for u in rng.uniform(0.0, 1.0, (batch, 6)):
            q = q0 + lower + u * (upper - lower)
            if margin(geometry, q) >= 0:
                out.append(q)
                if len(out) == n:
                    return np.array(out)
    raise RuntimeError(f"fewer than {n} reachable poses in {1000 * batch} draws")


def dof_extremes(geometry: Geometry, ranges: list[DofRange], share: float = 0.999
                 ) -> np.ndarray:
    """The 12 poses at ``share`` of each one-DOF excursion (rows)."""
    q0 = neutral_pose(geometry)
    out = []
    for k, r in enumerate(ranges):
        for v in (r.lower, r.upper):
            e = np.zeros(6)
            e[k] = share * v
            out.append(q0 + e)
    return np.array(out)
