"""A model's describing function from its periodic steady state (single shooting).

The SIDF of a stepped-sine segment is the ratio of first harmonics Y₁/U₁ of the *periodic*
response that the transients decay to under r = r₀ + a sin ωt (Gelb & Vander Velde 1968,
Ch. 1; PHYSICS.md §5). For a model it is computed here without a transient at all: the
state x* at the start of a period with Φ_T(x*) = x*, where Φ_T is the flow of the ODE over
one period T = 2π/ω, found by Newton on Φ_T(x) − x with the monodromy matrix ∂Φ_T/∂x from
the variational equations, their Jacobians from CasADi, integrated along by CVODES (IDAS for
an index-1 DAE, whose algebraic variables follow the states; no finite differences). Time is
scaled, τ = t/T ∈ [0, 1], so that one integrator, with (f, a, r₀) as its parameters, serves
every segment of a run. Newton starts from the linearised model's periodic response at τ = 0
(x₀ + Im X, X = (jωI − A)⁻¹ B a); steps are limited to :data:`ORBIT_MAX_STEP` and halved
until the residual falls (damped Newton), the monodromy matrix is kept while steps halve the
residual (chord), and the orbit is converged when the largest residual, in the states'
nominal units, is below :data:`ORBIT_TOL`.

Why not the SIDF of a simulation of the measured run (:func:`~.validate.model_sidf`): the
position loop of example_c's runs (kp = 2 1/m) rings at 11–12 Hz with a damping ratio near
zero, in the rig and in the identified model alike (free-mode fits of both: ζ between −0.01
and +0.01 in most segments). The amplitude of that ringing in a segment integrates the
whole run before it, so the model's record rings up to three times as much as the rig's
(x = 0.85 m, 15.4 Hz: the plain Fourier estimates differ by 10 dB), and the free-mode
regression (:mod:`.sidf`) takes out a ring within 1.3× of the excitation frequency only
approximately (1.36 dB of x_p left there). The orbit has no ringing; an orbit that is
unstable (ζ < 0 under some excitations) is found all the same, and its first harmonic is
the forced response the free-mode regression estimates from the measurement.

Ports blocked (setup ``"valve"``): the valve's own states
(:func:`~.rig.valve_alone`) driven by u. Setup ``"actuator"``: the closed loop of the run's
controller (:func:`~.rig.closed_loop`) driven by r at the run's reference.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from ..core.frequency import fourier_coefficient
from ..core.linearise import linearise
from ..core.system import Dae
from .data import Run
from .sidf import SidfPoint, SidfTable

#: Newton has converged when max |Φ_T(x) − x| / x_nominal is below this (the integrator's
#: own error over a period, at ``rtol`` 1e-9, is 1e-9 to 5e-8: example_c's large run)
ORBIT_TOL = 1e-7
#: periods integrated plainly from the rest state before Newton is tried again, where Newton
#: from the linear guess fails (a strongly non-linear orbit: example_c's large run at 2.8 and
#: 4 Hz, where the linear guess puts a chamber at −79 bar and the cavitating chamber recovers
#: from there by a tenth of its nominal per period)
SETTLE_PERIODS = 6
#: Newton iterations at most (each one or two integrations over a period)
ORBIT_MAX_ITER = 20
#: largest Newton step, in the states' nominal units (a trust region: a full step from a poor
#: guess can leave the physical range, e.g. a spool far beyond its stroke, where the
#: integrator crawls)
ORBIT_MAX_STEP = 1.0
#: samples per period for the harmonics of the orbit (K ≤ 5 harmonics: far from aliasing)
SAMPLES_PER_PERIOD = 256


@dataclasses.dataclass(frozen=True)
class Orbit:
    """A periodic steady state: the state at the start of a period (SI), the Newton
    iterations, the final residual (max, states' nominal units) and whether it converged."""

    x0: np.ndarray
    iterations: int
    residual: float
    converged: bool


class PeriodicResponse:
    """Periodic steady states of ``dae`` (an ODE or an index-1 DAE) with its input ``drive``
    = r₀ + a sin 2πft and its other inputs held at ``held`` (name → value; default their
    defaults); ``outputs``: the named quantities sampled along an orbit; ``z_guess``: the
    algebraic variables near the orbit (SI; default their start values)."""

    def __init__(self, dae: Dae, drive: str, outputs: Sequence[str],
                 held: Mapping[str, float] | None = None,
                 z_guess: np.ndarray | None = None,
                 rtol: float = 1e-9, atol: float = 1e-11):
        self.dae = dae
        self.outputs = list(outputs)
        kind, i_drive = dae.kind_of(drive)
        if kind != "input":
            raise ValueError(f"'{drive}' is not an input of {dae.name}")
        held = {dae.canonical(k): float(v) for k, v in (held or {}).items()}
        n, nz = dae.x.numel(), dae.z.numel()
        self._sx, self._sz = dae.x_nominal(), dae.z_nominal()
        #: algebraic variables (an index-1 DAE): a guess for IDAS's consistent start, SI
        self.z_guess = (np.asarray(z_guess, float) if z_guess is not None
                        else dae.z_start())
        prm = ca.SX.sym("fao", 3)  # frequency [Hz], amplitude, offset
        tau = ca.SX.sym("tau")
        xs = ca.SX.sym("xs", n)
        zs = ca.SX.sym("zs", nz)
        u_vals = []
        for k, s in enumerate(dae.inputs):
            if k == i_drive:
                u_vals.append(prm[2] + prm[1] * ca.sin(2 * ca.pi * tau))
            else:
                u_vals.append(ca.SX(held.get(s.name, float(s.start))))
        self._u_of = ca.Function("u", [tau, prm], [ca.vertcat(*u_vals)])
        self._u_held = np.array([held.get(s.name, float(s.start)) for s in dae.inputs])
        self._i_drive = i_drive
        subs = ca.vertcat(xs * ca.DM(self._sx), zs * ca.DM(self._sz), ca.vertcat(*u_vals),
                          ca.DM(dae.p_values), tau / prm[0])
        frm = ca.vertcat(dae.x, dae.z, dae.u, dae.p, dae.t)
        rhs = ca.substitute(dae.f, frm, subs)
        ode = {"x": xs, "t": tau, "p": prm, "ode": rhs / ca.DM(self._sx) / prm[0]}
        opts = {"reltol": rtol, "abstol": atol, "max_num_steps": 50000,
                "disable_internal_warnings": True}
        plugin = "cvodes"
        if nz:
            ode.update({"z": zs, "alg": ca.substitute(dae.g, frm, subs)})
            plugin = "idas"
            opts["calc_ic"] = True
        period = ca.integrator("period", plugin, ode, 0.0, 1.0, opts)
        x0 = ca.MX.sym("x0", n)
        p_mx = ca.MX.sym("p", 3)
        self._z0 = ca.DM(self.z_guess / self._sz) if nz else ca.DM(0, 1)
        xf = period(x0=x0, z0=self._z0, p=p_mx)["xf"]
        self._residual = ca.Function("res", [x0, p_mx], [xf - x0])
        self._flow = ca.Function("flow", [x0, p_mx], [xf])
        # the monodromy matrix from the variational equations integrated along the orbit,
        # Φ' = f_x Φ + f_z Ψ, 0 = g_x Φ + g_z Ψ (Ψ = ∂z/∂x₀), Φ(0) = I: exact derivatives
        # from CasADi, 7× faster here than the integrator's own forward sensitivities
        # (example_c's loop, 9 states: 0.12 s against 0.8 s a period)
        phi = ca.SX.sym("Phi", n, n)
        psi = ca.SX.sym("Psi", nz, n)
        dphi = ca.jacobian(ode["ode"], xs) @ phi
        var = {"x": ca.vertcat(xs, ca.vec(phi)), "t": tau, "p": prm}
        if nz:
            dphi = dphi + ca.jacobian(ode["ode"], zs) @ psi
            var.update({"z": ca.vertcat(zs, ca.vec(psi)),
                        "alg": ca.vertcat(ode["alg"], ca.vec(
                            ca.jacobian(ode["alg"], xs) @ phi
                            + ca.jacobian(ode["alg"], zs) @ psi))})
        var["ode"] = ca.vertcat(ode["ode"], ca.vec(dphi))
        self._variational = ca.integrator("monodromy", plugin, var, 0.0, 1.0, opts)
        self._n = n
        grid = (np.arange(1, SAMPLES_PER_PERIOD) / SAMPLES_PER_PERIOD).tolist()
        self._sample = ca.integrator("samples", plugin, ode, 0.0, grid, opts)
        h = ca.vertcat(*[dae.expr(o) for o in self.outputs])
        self._h = ca.Function("h", [dae.x, dae.z, dae.u, dae.t], [ca.substitute(
            h, dae.p, ca.DM(dae.p_values))]).map(SAMPLES_PER_PERIOD)

    def linear_guess(self, x_rest: np.ndarray, frequency: float, amplitude: float
                     ) -> np.ndarray:
        """The linearised model's periodic state at τ = 0 (x_rest + Im X, X = (jωI − A)⁻¹B a)
        about the rest state ``x_rest`` (the algebraic variables eliminated at the rest)."""
        from ..core.trim import OperatingPoint, consistent_algebraics

        u = self._u_held.copy()
        p = np.asarray(self.dae.p_values, float)
        x_rest = np.asarray(x_rest, float)
        z = consistent_algebraics(self.dae, x_rest, u, p, self.z_guess)
        op = OperatingPoint(self.dae, x_rest, z, u, p)
        name = self.dae.inputs[self._i_drive].name
        ss = linearise(self.dae, op, inputs=[name], outputs=[self.dae.states[0].name])
        a, b = np.asarray(ss.A), np.asarray(ss.B)[:, 0]
        w = 2 * math.pi * frequency
        x = np.linalg.solve(1j * w * np.eye(a.shape[0]) - a, b * amplitude)
        return x_rest + x.imag

    def orbit(self, frequency: float, amplitude: float, offset: float, x_guess: np.ndarray,
              x_rest: np.ndarray | None = None) -> Orbit:
        """The periodic state at τ = 0 by damped Newton from ``x_guess`` (SI); where that
        fails, again after :data:`SETTLE_PERIODS` periods of plain integration from the rest
        state ``x_rest`` (default ``x_guess``)."""
        first = self._newton_from(frequency, amplitude, offset, x_guess)
        if first.converged:
            return first
        p = np.array([frequency, amplitude, offset])
        z = np.asarray(x_guess if x_rest is None else x_rest, float) / self._sx
        try:
            for _ in range(SETTLE_PERIODS):
                z = np.array(self._flow(z, p)).ravel()
        except RuntimeError:
            return first
        second = self._newton_from(frequency, amplitude, offset, z * self._sx)
        second = dataclasses.replace(second, iterations=first.iterations + second.iterations)
        return second if second.residual < first.residual else first

    def _newton_from(self, frequency: float, amplitude: float, offset: float,
                     x_guess: np.ndarray) -> Orbit:
        """Damped Newton–chord iterations: the monodromy matrix (an integration of the
        variational equations, some 20 times the cost of a plain period) is kept while a
        step at least halves the residual, and recomputed at the current iterate when one
        does not."""
        p = np.array([frequency, amplitude, offset])
        z = np.asarray(x_guess, float) / self._sx
        r, jac = self._shoot(z, p)
        fresh = True
        norm = float(np.max(np.abs(r)))
        it = 0
        while norm >= ORBIT_TOL and it < ORBIT_MAX_ITER:
            it += 1
            try:
                step = np.linalg.solve(jac, -r)
            except np.linalg.LinAlgError:
                break
            lam = min(1.0, ORBIT_MAX_STEP / max(float(np.max(np.abs(step))), 1e-300))
            while True:
                z_new = z + lam * step
                try:
                    r_new = np.array(self._residual(z_new, p)).ravel()
                    n_new = float(np.max(np.abs(r_new)))
                except RuntimeError:  # the integrator failed on a wild step
                    n_new = math.inf
                if n_new < norm or lam < 1e-4 or not fresh:
                    break
                lam *= 0.5
            if n_new < 0.5 * norm or (fresh and n_new < norm):
                z, r, norm = z_new, r_new, n_new
                fresh = False
            elif fresh:
                break  # not even a fresh Jacobian's damped step lowers the residual
            else:
                r, jac = self._shoot(z, p)
                fresh = True
        return Orbit(z * self._sx, it, norm, norm < ORBIT_TOL)

    def _shoot(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Φ_T(x) − x and its Jacobian M − I at the scaled state ``z`` (the variational
        equations; algebraic sensitivities started at zero, made consistent by IDAS)."""
        n = self._n
        nz = self.dae.z.numel()
        z0 = (ca.vertcat(self._z0, ca.DM.zeros(nz * n)) if nz else ca.DM(0, 1))
        res = self._variational(x0=np.concatenate([z, np.eye(n).ravel(order="F")]), z0=z0,
                                p=p)
        xf = np.array(res["xf"]).ravel()
        return xf[:n] - z, xf[n:].reshape(n, n, order="F") - np.eye(n)

    def harmonics(self, orbit: Orbit, frequency: float, amplitude: float, offset: float,
                  k_max: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """First ``k_max`` complex Fourier coefficients Y_k
        (:func:`~hydrodesign.core.frequency.fourier_coefficient` over the closed period) of
        the driving input and of each output along ``orbit``."""
        from ..core.trim import consistent_algebraics

        p = np.array([frequency, amplitude, offset])
        tau = np.arange(SAMPLES_PER_PERIOD) / SAMPLES_PER_PERIOD
        u = np.column_stack([np.array(self._u_of(tk, p)).ravel() for tk in tau])
        nz = self.dae.z.numel()
        z0 = consistent_algebraics(self.dae, orbit.x0, u[:, 0], np.asarray(
            self.dae.p_values, float), self.z_guess) if nz else np.zeros(0)
        res = self._sample(x0=orbit.x0 / self._sx, z0=z0 / self._sz if nz else ca.DM(0, 1),
                           p=p)
        x = np.column_stack([orbit.x0 / self._sx, np.array(res["xf"])]) * self._sx[:, None]
        z = (np.column_stack([z0 / self._sz, np.array(res["zf"])]) * self._sz[:, None]
             if nz else np.zeros((0, tau.size)))
        y = np.array(self._h(x, z, u, tau[None, :] / frequency))
        # one closed period: the orbit's end sample is its start
        t = np.append(tau, 1.0) / frequency

        def coefficients(v: np.ndarray) -> np.ndarray:
            closed = np.append(v, v[0])
            return np.array([fourier_coefficient(t, closed, frequency, k)
                             for k in range(1, k_max + 1)])

        return (coefficients(u[self._i_drive]),
                {o: coefficients(y[i]) for i, o in enumerate(self.outputs)})


def run_describing_function(dae: Dae, run: Run, sample_rate: float,
                            outputs: Sequence[str] | None = None,
                            columns: Mapping[str, str] | None = None,
                            harmonics: int = 5) -> tuple[SidfTable, list[Orbit]]:
    """The model's SIDF of every segment of the stepped-sine ``run`` from its periodic
    steady state (module docstring): a table whose rows are in the order of
    :func:`~.sidf.sidf_of_run` (per output, by frequency), each point with its distortion
    and no noise; and the orbits, by frequency. A point whose orbit did not converge has a
    NaN gain."""
    from .rig import COLUMNS, R_NAME, U_NAME, XREF_NAME, closed_loop, loop_rest, valve_alone

    cols = dict(COLUMNS if columns is None else columns)
    outs = list(outputs) if outputs is not None else [o for o in run.outputs
                                                      if o not in ("t", "r", "u")]
    wanted = [cols[o] for o in outs]
    if run.setup == "valve":
        vname = cols["u"].split(".")[0]
        model = valve_alone(dae, vname, wanted)
        response = PeriodicResponse(model, cols["u"], wanted)
        x_rest = np.zeros(model.x.numel())
        u_name = cols["u"]
    elif run.setup == "actuator":
        if run.controller is None:
            raise ValueError(f"run {run.file}: an actuator run needs its controller")
        model = closed_loop(dae, run.controller.kp, cols["u"], cols["x_p"])
        x_ref = float(run.controller.x_ref)
        rest = loop_rest(dae, model, run, cols)
        response = PeriodicResponse(model, R_NAME, [U_NAME, *wanted], {XREF_NAME: x_ref},
                                    z_guess=rest.z)
        x_rest = rest.x
        u_name = U_NAME
    else:
        raise ValueError(f"run {run.file}: unknown setup '{run.setup}'")
    offset = float(run.offset or 0.0)
    nyquist = 0.5 * sample_rate
    rows: dict[str, list[SidfPoint]] = {o: [] for o in outs}
    orbits = []
    for seg in sorted(run.segments, key=lambda s: s.frequency):
        k_max = max(1, min(harmonics, int(math.floor(nyquist / seg.frequency - 1e-9))))
        guess = response.linear_guess(x_rest, seg.frequency, seg.amplitude)
        orb = response.orbit(seg.frequency, seg.amplitude, offset, guess, x_rest)
        orbits.append(orb)
        if orb.converged:
            u_k, y_k = response.harmonics(orb, seg.frequency, seg.amplitude, offset, k_max)
            if run.setup == "actuator":
                u_k = y_k[u_name]
        else:  # no orbit: no describing function (frf_check counts the point as failed)
            nan = np.full(k_max, complex(math.nan, math.nan))
            u_k, y_k = nan, dict.fromkeys(wanted, nan)
        for o, name in zip(outs, wanted, strict=True):
            yk = y_k[name]
            gain = complex(yk[0] / u_k[0]) if orb.converged else complex(math.nan, math.nan)
            ratios = (tuple(float(v) for v in np.abs(yk[1:]) / abs(yk[0]))
                      if k_max >= 2 and orb.converged else ())
            rows[o].append(SidfPoint(
                run=run.file, output=o, frequency_hz=seg.frequency, amplitude=seg.amplitude,
                gain=gain, phase_deg=math.degrees(np.angle(gain)),
                distortion=float(np.sqrt(np.sum(np.square(ratios)))) if ratios else math.nan,
                input_amplitude=float(abs(u_k[0])),
                input_distortion=(float(np.sqrt(np.sum(np.abs(u_k[1:]) ** 2)) / abs(u_k[0]))
                                  if k_max >= 2 and orb.converged else math.nan),
                output_amplitude=float(abs(yk[0])), gain_db_std=0.0, phase_deg_std=0.0,
                periods=1, harmonic_ratios=ratios))
    out: list[SidfPoint] = []
    for o in outs:
        pts = rows[o]
        phases = np.degrees(np.unwrap(np.radians([p.phase_deg for p in pts])))
        out += [dataclasses.replace(p, phase_deg=float(ph))
                for p, ph in zip(pts, phases, strict=True)]
    return SidfTable(out), orbits
