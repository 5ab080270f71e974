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
(x₀ + Im X, X = (jωI − A)⁻¹ B a), or from an earlier orbit where one is given (the fit on the
orbits passes each evaluation the orbits a parameter step back; :func:`run_gain_sensitivities`
``starts``); steps are limited to :data:`ORBIT_MAX_STEP` and halved until the residual falls
(damped Newton), the monodromy matrix is kept while steps halve the residual (chord), and the
orbit is converged when the largest residual, in the states' nominal units, is below
:data:`ORBIT_TOL`.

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
#: relative tolerance of the integration of the orbit's parameter sensitivities
#: (:meth:`PeriodicResponse.harmonic_sensitivities`; the orbit itself is integrated to
#: ``rtol``, default 1e-9)
SENSITIVITY_RTOL = 1e-7


def _variational(system: Mapping[str, ca.SX], xs: ca.SX, zs: ca.SX, cols: int,
                 theta: Mapping[str, ca.SX] | None = None) -> dict[str, ca.SX]:
    """The system ``system`` ({"ode": f} or, for an index-1 DAE, {"ode": f, "alg": g} in the
    states ``xs`` and algebraic variables ``zs``) with its variational equations appended,
    W' = f_x W + f_z V + [0 F], 0 = g_x W + g_z V + [0 G], W = [Φ S] (n × ``cols``), V its
    algebraic counterpart: Φ = ∂x/∂x₀ (Φ(0) = I; Φ(T) the monodromy matrix) and, with
    ``theta`` ({"ode": F = ∂f/∂θ, "alg": G = ∂g/∂θ}), S = ∂x/∂θ with x₀ held (S(0) = 0). The
    augmented states are (x, vec W), the algebraic variables (z, vec V). Exact derivatives
    from CasADi."""
    n, nz = xs.numel(), zs.numel()
    m = cols - n
    w, v = ca.SX.sym("W", n, cols), ca.SX.sym("V", nz, cols)

    def forced(e: ca.SX, key: str) -> ca.SX:
        lin = ca.jacobian(e, xs) @ w + (ca.jacobian(e, zs) @ v if nz else 0)
        if m:
            lin = lin + ca.horzcat(ca.SX(e.numel(), n), theta[key])
        return ca.vec(lin)

    out = {"x": ca.vertcat(xs, ca.vec(w)),
           "ode": ca.vertcat(system["ode"], forced(system["ode"], "ode"))}
    if nz:
        out.update({"z": ca.vertcat(zs, ca.vec(v)),
                    "alg": ca.vertcat(system["alg"], forced(system["alg"], "alg"))})
    return out


@dataclasses.dataclass(frozen=True)
class Orbit:
    """A periodic steady state: the state at the start of a period (SI), the Newton
    iterations, the final residual (max, states' nominal units) and whether it converged."""

    x0: np.ndarray
    iterations: int
    residual: float
    converged: bool


@dataclasses.dataclass(frozen=True)
class OrbitGuess:
    """Where Newton starts an orbit: the state (SI) and, from a nearby orbit, the monodromy
    matrix (scaled states) to take as its first Jacobian (chord; none: the variational
    equations at the guess)."""

    x0: np.ndarray
    monodromy: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class OrbitSensitivities:
    """∂Y_k/∂θ of every output (:meth:`PeriodicResponse.harmonic_sensitivities`), with the
    orbit's monodromy matrix M (scaled states) and the start's sensitivity
    ∂x₀/∂θ = (I − M)⁻¹ S(T) (SI per unit of θ), from which the orbit a parameter step away
    is predicted to first order."""

    harmonics: dict[str, np.ndarray]
    monodromy: np.ndarray
    start: np.ndarray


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
        self._u_samples = self._u_of.map(SAMPLES_PER_PERIOD)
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
        # from CasADi, several times faster here than the integrator's own forward
        # sensitivities
        var = _variational(ode, xs, zs, n)
        var.update({"t": tau, "p": prm})
        self._variational = ca.integrator("monodromy", plugin, var, 0.0, 1.0, opts)
        self._n = n
        grid = (np.arange(1, SAMPLES_PER_PERIOD) / SAMPLES_PER_PERIOD).tolist()
        self._sample = ca.integrator("samples", plugin, ode, 0.0, grid, opts)
        h = ca.vertcat(*[dae.expr(o) for o in self.outputs])
        self._h = ca.Function("h", [dae.x, dae.z, dae.u, dae.t], [ca.substitute(
            h, dae.p, ca.DM(dae.p_values))]).map(SAMPLES_PER_PERIOD)
        self._h_sym = h
        self._sens: dict[tuple[int, ...], tuple[ca.Function, ca.Function]] = {}
        self._g_jac: dict[tuple[int, ...], ca.Function] = {}

    def _inputs(self, p: np.ndarray) -> np.ndarray:
        """The inputs at the samples τ = k/N, k = 0 … N−1 of a period (inputs × N), for the
        integrator parameters ``p`` = (f, a, r₀)."""
        tau = np.arange(SAMPLES_PER_PERIOD) / SAMPLES_PER_PERIOD
        return np.array(self._u_samples(tau[None, :], p))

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
                     x_guess: np.ndarray, monodromy: np.ndarray | None = None) -> Orbit:
        """Damped Newton–chord iterations: the monodromy matrix (an integration of the
        variational equations, some 20 times the cost of a plain period) is kept while a
        step at least halves the residual, and recomputed at the current iterate when one
        does not; ``monodromy`` (scaled states, of a nearby orbit): the first chord."""
        p = np.array([frequency, amplitude, offset])
        z = np.asarray(x_guess, float) / self._sx
        # a guess that is an orbit already (a warm start at the same parameters) needs no
        # monodromy matrix
        try:
            r = np.array(self._residual(z, p)).ravel()
        except RuntimeError:
            return Orbit(z * self._sx, 0, math.inf, False)
        if float(np.max(np.abs(r))) < ORBIT_TOL:
            return Orbit(z * self._sx, 0, float(np.max(np.abs(r))), True)
        if monodromy is not None:
            jac, fresh = np.asarray(monodromy, float) - np.eye(z.size), False
        else:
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

    def _sensitivity_functions(self, idx: tuple[int, ...]) -> tuple[ca.Function, ca.Function]:
        """For the parameters ``idx`` (indices into the DAE's p, each scaled by the integrator
        parameter ``ps``: ∂/∂θ_j = ps_j ∂/∂p_j): the integrator of the orbit with its state
        sensitivities along the sample grid, Φ (∂x/∂x₀) and S (∂x/∂θ from x₀ held), and
        their algebraic counterparts, Φ' = f_x Φ + f_z Ψ, S' = f_x S + f_z R + f_θ,
        0 = g_x Φ + g_z Ψ, 0 = g_x S + g_z R + g_θ; and the output Jacobians
        (∂h/∂x, ∂h/∂z, ∂h/∂θ) at one sample. Exact derivatives from CasADi."""
        if idx in self._sens:
            return self._sens[idx]
        dae = self.dae
        n, nz, m = self._n, dae.z.numel(), len(idx)
        prm = ca.SX.sym("fao", 3)
        pv = ca.SX.sym("pv", dae.p.numel())
        ps = ca.SX.sym("ps", m)
        tau = ca.SX.sym("tau")
        xs, zs = ca.SX.sym("xs", n), ca.SX.sym("zs", nz)
        u = self._u_of(tau, prm)
        frm = ca.vertcat(dae.x, dae.z, dae.u, dae.p, dae.t)
        subs = ca.vertcat(xs * ca.DM(self._sx), zs * ca.DM(self._sz), u, pv, tau / prm[0])
        rhs = ca.substitute(dae.f, frm, subs) / ca.DM(self._sx) / prm[0]
        cols = list(idx)
        base = {"ode": rhs}
        if nz:
            base["alg"] = ca.substitute(dae.g, frm, subs)
        theta = {k: ca.jacobian(e, pv)[:, cols] @ ca.diag(ps) for k, e in base.items()}
        ode = _variational(base, xs, zs, n + m, theta)
        ode.update({"t": tau, "p": ca.vertcat(prm, pv, ps)})
        # derivatives to SENSITIVITY_RTOL: they set the fit's steps, not its residuals
        opts = {"reltol": SENSITIVITY_RTOL, "abstol": SENSITIVITY_RTOL * 1e-2,
                "max_num_steps": 50000, "disable_internal_warnings": True}
        plugin = "idas" if nz else "cvodes"
        if nz:
            opts["calc_ic"] = True
        grid = (np.arange(1, SAMPLES_PER_PERIOD + 1) / SAMPLES_PER_PERIOD).tolist()
        integ = ca.integrator("orbit_sensitivity", plugin, ode, 0.0, grid, opts)
        h = ca.substitute(self._h_sym, dae.p, pv)
        jac = ca.Function("dh", [dae.x, dae.z, dae.u, dae.t, pv, ps],
                          [ca.jacobian(h, dae.x), ca.jacobian(h, dae.z),
                           ca.jacobian(h, pv)[:, cols] @ ca.diag(ps)])
        self._sens[idx] = (integ, jac)
        return self._sens[idx]

    def harmonic_sensitivities(self, orbit: Orbit, frequency: float, amplitude: float,
                               offset: float, k_max: int, parameters: Sequence[str],
                               scales: Sequence[float]) -> OrbitSensitivities:
        """∂Y_k/∂θ (k = 1 … ``k_max``, one column per parameter) of every output's complex
        Fourier coefficients along the periodic ``orbit``, θ_j the parameter
        ``parameters[j]`` in units of ``scales[j]`` (p_j = p_j0 + scales_j·Δθ_j), the orbit
        moving with θ: x₀ satisfies Φ_T(x₀, θ) = x₀, so ∂x₀/∂θ = (I − M)⁻¹ S(T) (M the
        monodromy matrix), and along the period ∂x/∂θ = Φ(τ) ∂x₀/∂θ + S(τ). The input's
        coefficients do not depend on θ (it is the drive). Returned with M and ∂x₀/∂θ."""
        from ..core.trim import consistent_algebraics

        dae = self.dae
        n, nz = self._n, dae.z.numel()
        idx = tuple(dae.kind_of(q)[1] for q in parameters)
        m = len(idx)
        integ, jac = self._sensitivity_functions(idx)
        p = np.array([frequency, amplitude, offset])
        pv = np.asarray(dae.p_values, float)
        ps = np.asarray(scales, float)
        tau = np.arange(SAMPLES_PER_PERIOD) / SAMPLES_PER_PERIOD
        u = self._inputs(p)
        z0 = (consistent_algebraics(dae, orbit.x0, u[:, 0], pv, self.z_guess) / self._sz
              if nz else np.zeros(0))
        x0 = np.concatenate([orbit.x0 / self._sx, np.eye(n).ravel(order="F"),
                             np.zeros(n * m)])
        zz0 = np.concatenate([z0, np.zeros(nz * (n + m))]) if nz else ca.DM(0, 1)
        res = integ(x0=x0, z0=zz0, p=np.concatenate([p, pv, ps]))
        xf = np.array(res["xf"])  # (n + n² + n m) × samples at τ = 1/N … 1
        zf = np.array(res["zf"]) if nz else np.zeros((0, SAMPLES_PER_PERIOD))
        mono = xf[n:n + n * n, -1].reshape(n, n, order="F")
        dx0 = np.linalg.solve(np.eye(n) - mono, xf[n + n * n:, -1].reshape(n, m, order="F"))

        # samples τ = 0 … (N−1)/N: the start, then the grid but its last point (= the start)
        N = SAMPLES_PER_PERIOD
        xs = np.column_stack([orbit.x0 / self._sx, xf[:n, :N - 1]])
        zs = np.column_stack([z0, zf[:nz, :N - 1]]) if nz else np.zeros((0, N))
        phi = np.concatenate([np.eye(n)[:, :, None],
                              xf[n:n + n * n, :N - 1].reshape(n, n, N - 1, order="F")], axis=2)
        sen = np.concatenate([np.zeros((n, m, 1)),
                              xf[n + n * n:, :N - 1].reshape(n, m, N - 1, order="F")], axis=2)
        dxs = np.einsum("ijk,jl->ilk", phi, dx0) + sen  # ∂x_s/∂θ, n × m × N
        hx, hz, hth = (np.array(a) for a in jac.map(N)(
            xs * self._sx[:, None], zs * self._sz[:, None], u, tau[None, :] / frequency, pv, ps))
        ny = len(self.outputs)
        dy = (np.einsum("ijk,jlk->ilk", hx.reshape(ny, n, N, order="F"),
                        self._sx[:, None, None] * dxs)
              + hth.reshape(ny, m, N, order="F"))
        if nz:
            # the algebraic sensitivities: at the start from 0 = g, then along the grid
            gz, gx, gth = self._g_jacobians(xs[:, 0], zs[:, 0], u[:, 0], pv, ps, idx)
            first = -np.linalg.solve(gz, gx @ dxs[:, :, 0] + gth)
            psi = zf[nz:nz + nz * n, :N - 1].reshape(nz, n, N - 1, order="F")
            rz = zf[nz + nz * n:, :N - 1].reshape(nz, m, N - 1, order="F")
            dzs = np.concatenate([first[:, :, None],
                                  np.einsum("ijk,jl->ilk", psi, dx0) + rz], axis=2)
            dy = dy + np.einsum("ijk,jlk->ilk", hz.reshape(ny, nz, N, order="F"),
                                self._sz[:, None, None] * dzs)
        t = np.append(tau, 1.0) / frequency
        out = {}
        for i, o in enumerate(self.outputs):
            out[o] = np.array([[fourier_coefficient(t, np.append(dy[i, j], dy[i, j, 0]),
                                                    frequency, kk) for j in range(m)]
                               for kk in range(1, k_max + 1)])
        return OrbitSensitivities(out, mono, self._sx[:, None] * dx0)

    def _g_jacobians(self, xs: np.ndarray, zs: np.ndarray, u: np.ndarray, pv: np.ndarray,
                     ps: np.ndarray, idx: tuple[int, ...]):
        """(∂g/∂z_s, ∂g/∂x_s, ∂g/∂θ) at a sample, in the scaled variables."""
        dae = self.dae
        if idx not in self._g_jac:
            pvs = ca.SX.sym("pv", dae.p.numel())
            pss = ca.SX.sym("ps", len(idx))
            g = ca.substitute(dae.g, dae.p, pvs)
            self._g_jac[idx] = ca.Function("dg", [dae.x, dae.z, dae.u, pvs, pss],
                                          [ca.jacobian(g, dae.z) @ ca.diag(ca.DM(self._sz)),
                                           ca.jacobian(g, dae.x) @ ca.diag(ca.DM(self._sx)),
                                           ca.jacobian(g, pvs)[:, list(idx)] @ ca.diag(pss)])
        gz, gx, gth = self._g_jac[idx](xs * self._sx, zs * self._sz, u, pv, ps)
        return np.array(gz), np.array(gx), np.array(gth)

    def harmonics(self, orbit: Orbit, frequency: float, amplitude: float, offset: float,
                  k_max: int) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """First ``k_max`` complex Fourier coefficients Y_k
        (:func:`~hydrodesign.core.frequency.fourier_coefficient` over the closed period) of
        the driving input and of each output along ``orbit``."""
        from ..core.trim import consistent_algebraics

        p = np.array([frequency, amplitude, offset])
        tau = np.arange(SAMPLES_PER_PERIOD) / SAMPLES_PER_PERIOD
        u = self._inputs(p)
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


def _response(dae: Dae, run: Run, cols: Mapping[str, str], wanted: Sequence[str]
              ) -> tuple[PeriodicResponse, np.ndarray, str]:
    """The periodic response of ``run``'s setup (module docstring), its rest state and the
    name of the command whose first harmonic is the SIDF's input."""
    from .rig import R_NAME, U_NAME, XREF_NAME, closed_loop, loop_rest, valve_alone

    if run.setup == "valve":
        model = valve_alone(dae, cols["u"].split(".")[0], wanted)
        return PeriodicResponse(model, cols["u"], wanted), np.zeros(model.x.numel()), cols["u"]
    if run.setup == "actuator":
        if run.controller is None:
            raise ValueError(f"run {run.file}: an actuator run needs its controller")
        model = closed_loop(dae, run.controller.kp, cols["u"], cols["x_p"])
        rest = loop_rest(dae, model, run, cols)
        response = PeriodicResponse(model, R_NAME, [U_NAME, *wanted],
                                    {XREF_NAME: float(run.controller.x_ref)}, z_guess=rest.z)
        return response, rest.x, U_NAME
    raise ValueError(f"run {run.file}: unknown setup '{run.setup}'")


def run_gain_sensitivities(dae: Dae, run: Run, outputs: Sequence[str],
                           parameters: Sequence[str], scales: Sequence[float],
                           columns: Mapping[str, str] | None = None,
                           starts: Mapping[float, OrbitGuess] | None = None,
                           found: dict[float, tuple[np.ndarray, OrbitSensitivities | None]]
                           | None = None
                           ) -> dict[tuple[str, float], tuple[complex, np.ndarray]]:
    """Per (output, segment frequency) of the stepped-sine ``run``: the model's describing
    function G = Y₁/U₁ from its periodic steady state and ∂log G/∂θ (complex, one entry per
    parameter; θ_j = ``parameters[j]`` in units of ``scales[j]``,
    :meth:`PeriodicResponse.harmonic_sensitivities`; none without ``parameters``). A segment
    without an orbit is absent.

    ``starts`` (segment frequency → :class:`OrbitGuess`): where Newton starts that segment's
    orbit, e.g. the orbit of the same model a small parameter step away predicted to first
    order, with its monodromy matrix as the first chord (the fit on the orbits passes them
    on; where Newton fails from there it starts again from the linear guess); ``found``, if
    given, receives per segment the orbit's start (SI) and its sensitivities (none without
    ``parameters``)."""
    from .rig import COLUMNS

    cols = dict(COLUMNS if columns is None else columns)
    wanted = [cols[o] for o in outputs]
    response, x_rest, u_name = _response(dae, run, cols, wanted)
    offset = float(run.offset or 0.0)
    out: dict[tuple[str, float], tuple[complex, np.ndarray]] = {}
    for seg in run.segments:
        warm = (starts or {}).get(seg.frequency)
        orb = (response._newton_from(seg.frequency, seg.amplitude, offset, warm.x0,
                                     warm.monodromy) if warm is not None else None)
        if orb is None or not orb.converged:
            guess = response.linear_guess(x_rest, seg.frequency, seg.amplitude)
            orb = response.orbit(seg.frequency, seg.amplitude, offset, guess, x_rest)
        if not orb.converged:
            continue
        u_k, y_k = response.harmonics(orb, seg.frequency, seg.amplitude, offset, 1)
        sens = (response.harmonic_sensitivities(orb, seg.frequency, seg.amplitude, offset, 1,
                                                parameters, scales) if parameters else None)
        if found is not None:
            found[seg.frequency] = (orb.x0, sens)
        d_k = (sens.harmonics if sens is not None
               else {name: np.zeros((1, 0), complex) for name in response.outputs})
        if run.setup == "actuator":
            u_k = y_k[u_name]
        du = d_k[u_name][0] / u_k[0] if run.setup == "actuator" else 0.0
        for o, name in zip(outputs, wanted, strict=True):
            out[(o, seg.frequency)] = (complex(y_k[name][0] / u_k[0]),
                                       d_k[name][0] / y_k[name][0] - du)
    return out


def run_describing_function(dae: Dae, run: Run, sample_rate: float,
                            outputs: Sequence[str] | None = None,
                            columns: Mapping[str, str] | None = None,
                            harmonics: int = 5) -> tuple[SidfTable, list[Orbit]]:
    """The model's SIDF of every segment of the stepped-sine ``run`` from its periodic
    steady state (module docstring): a table whose rows are in the order of
    :func:`~.sidf.sidf_of_run` (per output, by frequency), each point with its distortion
    and no noise; and the orbits, by frequency. A point whose orbit did not converge has a
    NaN gain."""
    from .rig import COLUMNS

    cols = dict(COLUMNS if columns is None else columns)
    outs = list(outputs) if outputs is not None else [o for o in run.outputs
                                                      if o not in ("t", "r", "u")]
    wanted = [cols[o] for o in outs]
    response, x_rest, u_name = _response(dae, run, cols, wanted)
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
