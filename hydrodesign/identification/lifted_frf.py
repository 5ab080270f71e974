"""The model FRF at each SIDF point as lifted variables of the grey-box NLP (:mod:`.fit`).

At a point of frequency ω the open-loop plant FRF from the valve command (what the SIDF
measures: N = Y₁/U₁ with U₁ the command the valve got, so the run's position loop does not
bias it) is G(jω; θ) = C (jωI − A)⁻¹ B + D. Its state solution X is a vector of NLP variables
with the real 2n system [−A, −ωI; ωI, −A][X_r; X_i] = [B; 0] (states scaled by their nominal
values, rows by NLP data) as equality constraints: small, sparse expressions instead of a
symbolic inverse per frequency.

A, B, C, D are the equivalent linearisation at the point's trim (:mod:`.describing`; Gelb &
Vander Velde 1968), chosen here from the model and the measurement:

- the spool's describing function at the segment's measured spool amplitude (a critical-
  centre valve's flow gain and pressure-flow coefficient at null depend on the opening
  amplitude, which the plain Jacobian at the trim does not see), centred on the trim or, with
  ``centre="measured"``, on the measured window means of x_m, p_1, p_2 with the measured
  pressure swing averaged along (a two-input DF, Gelb & Vander Velde Ch. 6, the bias taken
  from the measurement): a spool that rests at the edge of an overlapped land to hold the
  load moves its mean under excitation, which the trim does not see;
- the pilot-flow limit (main-spool velocity saturation ``v_m_max``) and a pilot flow gain that
  fades with the opening (any static ẋ_m = F(y)): the amplitude A of the pilot flow that
  feeds them is one more NLP variable per point, fixed by the measured spool amplitude a (the
  first harmonic of ẋ_m = F(y) equals ω·a, quadrature over ``PILOT_NODES``), and the pilot-
  flow column of A and C is its 2cos²θ-weighted average over y = A sin θ;
- the piston velocity's describing function (Coulomb or Stribeck friction) at the measured
  velocity amplitude.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.system import Dae

from .describing import (
    PILOT_NODES,
    _equivalent,
    _first_harmonic,
    _frf_system,
)
from .points import FitPoint


@dataclasses.dataclass(frozen=True)
class Linearisation:
    """How the fit linearises its model at a point: the valve's component name, and whether
    the spool (``spool``), the pilot-flow limit (``pilot``) and the piston velocity
    (``velocity``) enter through their describing functions; ``centre``: ``"trim"`` or
    ``"measured"`` (module docstring)."""

    valve: str = "valve"
    spool: bool = True
    pilot: bool = True
    centre: str = "trim"
    velocity: bool = True


@dataclasses.dataclass
class LiftedStart:
    """What the start values of one lifted FRF point need (:meth:`start`): its spool
    describing function (``_equivalent``'s arguments), its measured centre (state index →
    value), ω, the state scales, and for the pilot-flow limit (``pilot``: state index,
    amplitude unit a₀, first harmonic of the spool rate, column function) its first-harmonic
    function."""

    lin: ca.Function
    centre: dict[int, float]
    omega: float
    im: int | None
    amp: float
    co: list[tuple[int, complex]]
    vdf: tuple | None
    sx: np.ndarray
    pilot_fh: ca.Function | None
    pilot: tuple | None

    def start(self, X0, Z0, U0, p0) -> tuple[list[np.ndarray], np.ndarray]:
        """([pilot amplitude factor (if any), lifted FRF], row scales of its 2n system) at the
        trim (X0, Z0, U0) and parameters p0: the factor by bisection (:func:`pilot_alpha`),
        the FRF by a dense solve, the rows by their maxima (equilibration)."""
        Xc0 = ca.DM(X0)
        for j, val in self.centre.items():
            Xc0 = ca.vertcat(Xc0[:j], ca.DM(val), Xc0[j + 1:])
        vals: list[np.ndarray] = []
        rate0 = None
        if self.pilot is not None:
            iy, a0, vel, colf = self.pilot
            alpha0 = pilot_alpha(self.pilot_fh, X0, Z0, U0, p0, a0, vel)
            vals.append(np.array([alpha0]))
            rate0 = (iy, alpha0 * a0, colf)
        mats0 = _equivalent(self.lin, Xc0, ca.DM(Z0), ca.DM(U0), ca.DM(p0), self.im, self.amp,
                            rate0, PILOT_NODES, self.co, self.vdf)
        M0, rhs0 = (np.array(ca.DM(m)) for m in _frf_system(*mats0[:2], self.sx, self.omega))
        vals.append(np.linalg.solve(M0, rhs0).ravel())
        row = np.max(np.abs(M0), axis=1)
        row[row == 0] = 1.0
        return vals, row


@dataclasses.dataclass
class LiftedFrf:
    """One lifted FRF point: its NLP variables (the pilot amplitude factor, if any, then the
    2n state solution), its constraints in that order, the data symbols of its rows, what its
    start needs, and the model gain (real, imaginary part per output) in its variables."""

    variables: list[ca.SX]
    constraints: list[ca.SX]
    rows: ca.SX
    start: LiftedStart
    gain: tuple[ca.SX, ca.SX]


def lifted_frf(lin: ca.Function, X: ca.SX, Z: ca.SX, U: ca.SX, p: ca.SX, omega: float,
               centre: Mapping[int, float], im: int | None, amp: float,
               co: list[tuple[int, complex]], vdf: tuple | None, sx: np.ndarray,
               pilot: tuple | None, pilot_fh: ca.Function | None, spool_amplitude: float,
               n_lifted: int) -> LiftedFrf:
    """The lifted FRF of one point at the trim expressions (X, Z, U) and parameters ``p``:
    the describing functions of :func:`~.describing._equivalent` (spool amplitude ``amp``
    about ``centre``, pilot flow per :func:`pilot_flow` for the measured
    ``spool_amplitude``, velocity ``vdf``) and its 2n system as constraints. ``n_lifted``:
    the lifted variables before it (their symbols' numbering)."""
    Xc = X
    for j, val in centre.items():
        Xc = ca.vertcat(Xc[:j], ca.SX(val), Xc[j + 1:])
    variables: list[ca.SX] = []
    constraints: list[ca.SX] = []
    rate = None
    pilot_start = None
    if pilot is not None and spool_amplitude > 0:
        iy, fxm, colf, slope0, sc = pilot
        vel = omega * spool_amplitude * sc  # first harmonic of dx_m/dt
        a0 = vel / slope0
        al = ca.SX.sym(f"a_{n_lifted}")
        variables.append(al)
        constraints.append((_first_harmonic(fxm, X, Z, U, p, iy, al * a0, PILOT_NODES) - vel)
                           / vel)
        rate = (iy, al * a0, colf)
        pilot_start = (iy, a0, vel, colf)
    mats = _equivalent(lin, Xc, Z, U, p, im, amp, rate, PILOT_NODES, co, vdf)
    Mq, rhs = _frf_system(*mats[:2], sx, omega)
    v = ca.SX.sym(f"v_{n_lifted + len(variables)}", rhs.numel())
    variables.append(v)
    rows = ca.SX.sym(f"vrows_{n_lifted + len(variables)}", rhs.numel())
    constraints.append((Mq @ v - rhs) / rows)
    start = LiftedStart(lin, dict(centre), omega, im, amp, co, vdf, sx, pilot_fh, pilot_start)
    nn = rhs.numel() // 2
    Cs = mats[2] @ ca.diag(ca.DM(sx))
    return LiftedFrf(variables, constraints, rows, start, (Cs @ v[:nn] + mats[3], Cs @ v[nn:]))


def point_describing(pt: FitPoint, im: int | None, xscale: float,
                     velocity: tuple[int, ca.Function] | None, dae: Dae,
                     columns: Mapping[str, str], how: Linearisation
                     ) -> tuple[float, dict[int, float], float, tuple | None]:
    """(spool amplitude in its state's unit, measured centre, velocity amplitude, velocity
    describing function's arguments) of one point; none of them for a valve point."""
    amp = pt.spool_amplitude * xscale if (im is not None and pt.setup != "valve") else 0.0
    centre = measured_centre(dae, pt, xscale, columns, how.valve) if (
        how.centre == "measured" and pt.setup != "valve" and amp > 0) else {}
    v_amp = pt.velocity_amplitude if (velocity is not None and pt.setup != "valve") else 0.0
    vdf = (velocity[0], v_amp, velocity[1]) if v_amp > 0 else None
    return amp, centre, v_amp, vdf


def measured_centre(dae: Dae, pt: FitPoint, xscale: float, columns: Mapping[str, str],
                    valve: str) -> dict[int, float]:
    """State index → measured window mean (state units) for ``centre="measured"``."""
    out: dict[int, float] = {}
    for col, val in pt.means:
        if col == "x_m":
            name = f"{valve}.x_m"
            if name in dae.state_names:
                out[dae.state_names.index(name)] = val * xscale
        elif col in columns and columns[col] in dae.state_names:
            out[dae.state_names.index(columns[col])] = val
    return out


def measured_harmonics(dae: Dae, pt: FitPoint, xscale: float, columns: Mapping[str, str]
                       ) -> list[tuple[int, complex]]:
    """(state index, first harmonic per unit of the spool state) of the measured chamber
    pressures, for the two-input describing function of ``centre="measured"``."""
    out = []
    for col, ratio in pt.harmonics:
        if col in columns and columns[col] in dae.state_names:
            out.append((dae.state_names.index(columns[col]), complex(ratio) / xscale))
    return out


def pilot_flow(dae: Dae, full: Dae, outs: Sequence[str], columns: Mapping[str, str],
               how: Linearisation):
    """(index of the pilot-flow state, f of the spool rate, its column function, small-
    signal slope at the start, metres per normalised spool unit) when the spool rate of
    ``dae`` (the model ``full`` or its valve alone) depends non-linearly on the pilot flow
    (pilot-flow limit) and ``how.pilot``; else None."""
    iy_name, im_name = f"{how.valve}.y_2", f"{how.valve}.x_m"
    if not (how.pilot and iy_name in dae.state_names and im_name in dae.state_names):
        return None
    iy, im = dae.state_names.index(iy_name), dae.state_names.index(im_name)
    y = dae.x[iy]
    fxm = dae.f[im]
    dfy = ca.jacobian(fxm, y)
    if not ca.depends_on(dfy, y) or (dae.z.numel() and ca.depends_on(dae.g, y)):
        return None
    h = ca.vertcat(*[dae.expr(o) for o in outs])
    colf = ca.Function("col", [dae.x, dae.z, dae.u, dae.p],
                       [ca.jacobian(dae.f, y), ca.jacobian(h, y)])
    f = ca.Function("fxm", [dae.x, dae.z, dae.u, dae.p], [fxm])
    slope0 = float(ca.Function("d", [dae.x, dae.z, dae.u, dae.p], [dfy])(
        np.zeros(dae.x.numel()), np.zeros(dae.z.numel()), dae.u_default(), dae.p_values))
    spool = ca.Function("s", [full.x, full.z, full.u, full.p],
                        [ca.jacobian(full.expr(columns["x_m"]), full.x)])(
        full.x_start(), full.z_start(), full.u_default(), full.p_values)
    g = float(np.array(spool).ravel()[full.state_names.index(im_name)])
    if slope0 <= 0 or g == 0:
        return None
    return iy, f, colf, slope0, 1.0 / g


def velocity_describing(dae: Dae, outs: Sequence[str], columns: Mapping[str, str],
                        how: Linearisation) -> tuple[int, ca.Function] | None:
    """(index of the piston-velocity state, ``[f, h](x, z, u, p)`` of the outputs ``outs``)
    when the state derivatives depend non-linearly on the piston velocity (Coulomb or
    Stribeck friction) and ``how.velocity``; else None (a linear friction needs no
    describing function). The velocity state is the one state that dx_p/dt depends on."""
    xp = columns.get("x_p")
    if not how.velocity or xp not in dae.state_names:
        return None
    ix = dae.state_names.index(xp)
    dep = [j for j in range(dae.x.numel()) if ca.depends_on(dae.f[ix], dae.x[j])]
    if len(dep) != 1:
        return None
    iv = dep[0]
    v = dae.x[iv]
    if not ca.depends_on(ca.jacobian(dae.f, v), v) or (
            dae.z.numel() and ca.depends_on(dae.g, v)):
        return None
    h = ca.vertcat(*[dae.expr(o) for o in outs])
    return iv, ca.Function("fh", [dae.x, dae.z, dae.u, dae.p], [dae.f, h])


def spool_state(dae: Dae, columns: Mapping[str, str], how: Linearisation
                ) -> tuple[int | None, float]:
    """Index of the spool state for the equivalent linearisation and the factor from the
    measured (normalised) spool amplitude to that state's unit."""
    name = f"{how.valve}.x_m"
    if how.spool and name in dae.state_names and "x_m" in columns:
        i = dae.state_names.index(name)
        d = ca.Function("d", [dae.x, dae.z, dae.u, dae.p],
                        [ca.jacobian(dae.expr(columns["x_m"]), dae.x[i])])
        g = float(d(dae.x_start(), dae.z_start(), dae.u_default(), dae.p_values))
        if g != 0.0:
            return i, 1.0 / g
    return None, 0.0


def pilot_alpha(fh: ca.Function, X0, Z0, U0, p0, a0: float, vel: float) -> float:
    """Start value of the pilot-amplitude factor: F(α a0) = vel solved by bisection
    (F, the first harmonic of the spool rate, grows monotonically with the amplitude);
    ``fh(x, z, u, p, a)``: :func:`~.describing._first_harmonic_function`."""
    def F(al: float) -> float:
        return float(fh(X0, Z0, U0, p0, al * a0)) - vel
    lo, hi = 1.0, 2.0
    if F(lo) >= 0:
        return 1.0
    while F(hi) < 0 and hi < 1e4:
        hi *= 2.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if F(mid) < 0 else (lo, mid)
    return 0.5 * (lo + hi)

