"""Time simulation of any DAE: CVODES for ODEs, IDAS for index-1 DAEs (CasADi ``integrator``).

Inputs are either *time functions* — callables of the CasADi time symbol returning an expression
(:func:`sine`, :func:`step`, :func:`ramp`, :func:`constant`, or any ``lambda t: ...``), which are
substituted into the equations so the integrator sees them exactly — or *sampled signals*
(:func:`sampled`), interpolated linearly between samples through the integrator's piecewise
control input. Discontinuities (step times, sample times) are integration breakpoints.

Internally the states and algebraic variables are scaled by their nominal magnitudes, so one
relative/absolute tolerance pair suits pressures in Pa and flapper positions in µm alike.
Results come on the requested grid as a :class:`SimResult`, which plots and writes itself.
"""

from __future__ import annotations

import contextlib
import io
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..io import atomic_path, atomic_write
from .system import Dae
from .trim import OperatingPoint, consistent_algebraics


class SimulationError(RuntimeError):
    """The integrator failed (stiffness, a singular algebraic part, a blow-up)."""


class TimeFunction:
    """An input u(t) as a CasADi expression of t, with its discontinuity times."""

    def __init__(self, fn: Callable[[ca.SX], ca.SX], breakpoints: tuple[float, ...] = (),
                 text: str = ""):
        self.fn = fn
        self.breakpoints = tuple(float(b) for b in breakpoints)
        self.text = text

    def __call__(self, t):
        return self.fn(t)

    def __repr__(self) -> str:
        return self.text or "TimeFunction"


def sine(f_hz: float, amplitude: float, offset: float = 0.0, phase_deg: float = 0.0,
         t_start: float = 0.0) -> TimeFunction:
    """offset + amplitude·sin(2πf(t − t_start) + φ) for t ≥ t_start, offset before."""
    w = 2 * np.pi * f_hz
    ph = np.radians(phase_deg)

    def fn(t):
        s = offset + amplitude * ca.sin(w * (t - t_start) + ph)
        return s if t_start <= 0 else ca.if_else(t >= t_start, s, offset)
    bps = (t_start,) if t_start > 0 else ()
    return TimeFunction(fn, bps, f"sine({f_hz} Hz, {amplitude}, {offset})")


def step(t_step: float, value: float, initial: float = 0.0) -> TimeFunction:
    """``initial`` before ``t_step``, ``value`` from then on."""
    return TimeFunction(lambda t: ca.if_else(t >= t_step, value, initial), (t_step,),
                        f"step({t_step} s, {value})")


def ramp(t_start: float, slope: float, initial: float = 0.0) -> TimeFunction:
    """``initial`` until ``t_start``, then rising with ``slope`` per second."""
    return TimeFunction(lambda t: initial + slope * ca.fmax(t - t_start, 0.0), (t_start,),
                        f"ramp({t_start} s, {slope}/s)")


def constant(value: float) -> TimeFunction:
    return TimeFunction(lambda t: ca.SX(value) if isinstance(t, ca.SX) else value, (),
                        f"constant({value})")


@dataclass
class Sampled:
    """A sampled input, linearly interpolated between samples."""

    t: np.ndarray
    values: np.ndarray

    def __post_init__(self):
        self.t = np.asarray(self.t, dtype=float)
        self.values = np.asarray(self.values, dtype=float)
        if self.t.ndim != 1 or self.t.shape != self.values.shape or self.t.size < 2:
            raise ValueError("sampled input: t and values must be 1-D of the same length ≥ 2")
        if np.any(np.diff(self.t) <= 0) or not np.all(np.isfinite(self.values)):
            raise ValueError("sampled input: t must increase and values be finite")

    def at(self, t: np.ndarray) -> np.ndarray:
        return np.interp(t, self.t, self.values)


def sampled(t: np.ndarray, values: np.ndarray) -> Sampled:
    """A measured signal as an input (linear interpolation; held constant outside its span)."""
    return Sampled(t, values)


def spline(t: np.ndarray, values: np.ndarray, text: str = "") -> TimeFunction:
    """A sampled signal as a smooth input: the interpolating cubic B-spline through the
    samples (CasADi ``interpolant``, ``"bspline"``), a time function of the integrator's own
    time, so that the integrator is not restarted at every sample as for a piecewise-linear
    :class:`Sampled` input (whose slope jumps at each sample). For a record of a band-limited
    excitation (a stepped sine sampled at ≥ 5 samples per period) the spline is the closer
    reconstruction of the continuous signal, and the simulation costs about what one with the
    analytic excitation costs, less than the piecewise-linear input's restarts. Outside the
    record the end values hold."""
    s = Sampled(t, values)  # the same checks
    f = ca.interpolant("spline", "bspline", [s.t], s.values)
    t0, t1 = float(s.t[0]), float(s.t[-1])
    return TimeFunction(lambda tt: f(ca.fmin(ca.fmax(tt, t0), t1)), (),
                        text or f"spline of {s.t.size} samples")


@dataclass
class SimResult:
    """A time response: ``t`` and every state, algebraic variable, input and output by name."""

    t: np.ndarray
    signals: dict[str, np.ndarray]
    units: dict[str, str] = field(default_factory=dict)
    aliases: dict[str, str] = field(default_factory=dict)
    name: str = ""

    def __getitem__(self, name: str) -> np.ndarray:
        key = self.aliases.get(name, name)
        if key not in self.signals:
            raise KeyError(f"no signal '{name}' in the result (signals: {sorted(self.signals)})")
        return self.signals[key]

    def __contains__(self, name: str) -> bool:
        return self.aliases.get(name, name) in self.signals

    def plot(self, names: list[str] | None = None, path: str | None = None):
        """One axis per signal against time."""
        import matplotlib.pyplot as plt

        names = names or list(self.signals)[:6]
        fig, axes = plt.subplots(len(names), 1, sharex=True,
                                 figsize=(6.4, 1.8 * len(names) + 0.6), squeeze=False)
        for ax, n in zip(axes[:, 0], names, strict=True):
            key = self.aliases.get(n, n)
            ax.plot(self.t, self[n])
            ax.set_ylabel(f"{n} [{self.units.get(key, '')}]")
            ax.grid(True, alpha=0.3)
        axes[-1, 0].set_xlabel("time [s]")
        fig.tight_layout()
        if path:
            with atomic_path(path) as tmp:
                fig.savefig(tmp, dpi=150, bbox_inches="tight")
        return fig

    def to_csv(self, path: str, names: list[str] | None = None) -> None:
        """CSV with ``t`` first and one column per signal (SI), each header ``name [unit]``
        (``t [s]``; ``[1]`` for a dimensionless signal)."""
        names = names or list(self.signals)
        cols = [self[n] for n in names]
        heads = [f"{n} [{self.units.get(self.aliases.get(n, n)) or '1'}]" for n in names]
        with atomic_write(path) as fh:
            fh.write(",".join(["t [s]", *heads]) + "\n")
            for k in range(self.t.size):
                fh.write(",".join(f"{v:.10g}" for v in [self.t[k], *(c[k] for c in cols)]) + "\n")


def _initial(dae: Dae, x0) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    if x0 is None:
        return dae.x_start(), None, None
    if isinstance(x0, OperatingPoint):
        return x0.x.copy(), x0.z.copy(), x0.u.copy()
    if isinstance(x0, Mapping):
        x = dae.x_start()
        for k, v in x0.items():
            kind, i = dae.kind_of(k)
            if kind != "state":
                raise ValueError(f"initial value for '{k}', which is not a state")
            x[i] = float(v)
        return x, None, None
    x = np.asarray(x0, dtype=float).ravel()
    if x.size != dae.x.numel():
        raise ValueError(f"x0 has {x.size} entries, the DAE has {dae.x.numel()} states")
    return x, None, None


def simulate(dae: Dae, t: np.ndarray, inputs: Mapping[str, object] | None = None,
             x0: OperatingPoint | Mapping[str, float] | np.ndarray | None = None,
             rtol: float = 1e-6, atol: float = 1e-8, max_step: float | None = None,
             progress: Callable[[float], None] | None = None, chunks: int = 1,
             outputs: Sequence[str] | None = None, method: str = "reference",
             compile: bool | None = None) -> SimResult:
    """Simulate ``dae`` on the grid ``t`` (first entry is the start time).

    ``inputs``: name → number, time function or :class:`Sampled`; inputs not given keep the
    operating point's value (if ``x0`` is an :class:`OperatingPoint`) or their default.
    ``atol`` applies to the *scaled* states (state/nominal). ``progress(fraction)`` is called
    after each of ``chunks`` pieces of the time span. ``outputs``: the signals wanted besides
    the states, algebraic variables and inputs, which the result always holds; of the
    outputs only these are evaluated along the result (default: every output).

    ``method``: ``"reference"`` — CVODES (ODE) or IDAS (DAE), adaptive, to ``rtol``/``atol``;
    ``"bdf2"`` — the fixed-step BDF2 of :mod:`hydrodesign.core.bdf`, compiled (``compile``:
    as for :func:`hydrodesign.core.compile.compiled`), on a uniform grid ``t``, each sample
    interval divided into the fewest equal steps no longer than ``max_step`` (default: one);
    its accuracy is that of the step, not of ``rtol``/``atol``, and a step whose last Newton
    correction exceeds :data:`NEWTON_TOL` of the nominal values raises
    :class:`SimulationError`.

    The outputs are evaluated after the integration, only the wanted ones, mapped over the
    samples with the parameters substituted as numbers (several times faster than mapping
    the parameters as one column per sample).
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError("t must be an increasing grid of at least two times")
    if method not in ("reference", "bdf2"):
        raise ValueError(f"method '{method}': 'reference' (CVODES/IDAS) or 'bdf2'")
    dt = float(t[1] - t[0])
    if method == "bdf2" and np.any(np.abs(np.diff(t) - dt) > 1e-9 * dt):
        raise ValueError("method 'bdf2' needs a uniform grid t")
    out_idx = _wanted_outputs(dae, outputs)
    x_init, z_init, u_init = _initial(dae, x0)
    p_vals = np.asarray(x0.p if isinstance(x0, OperatingPoint) else dae.p_values, dtype=float)
    u_hold = dae.u_default() if u_init is None else u_init
    inputs = dict(inputs or {})

    nu = dae.u.numel()
    u_expr = [ca.SX(float(u_hold[i])) for i in range(nu)]
    breakpoints: set[float] = set()
    jumps: set[float] = set()  # the breakpoints of time functions
    sampled_in: list[tuple[int, Sampled]] = []
    for name, spec in inputs.items():
        kind, i = dae.kind_of(name)
        if kind != "input":
            raise ValueError(f"'{name}' is not an input of {dae.name} (inputs: "
                             f"{dae.input_names})")
        if isinstance(spec, Sampled):
            sampled_in.append((i, spec))
            breakpoints.update(float(v) for v in spec.t)
        elif callable(spec):
            u_expr[i] = ca.SX(spec(dae.t))
            breakpoints.update(getattr(spec, "breakpoints", ()))
            jumps.update(getattr(spec, "breakpoints", ()))
        else:
            u_expr[i] = ca.SX(float(spec))
    # sampled inputs: u_i = c0 + c1 (t - t_k) with (c0, c1, t_k) piecewise constant controls
    ctrl = ca.SX.sym("ctrl", 3 * len(sampled_in))
    for k, (i, _) in enumerate(sampled_in):
        u_expr[i] = ctrl[3 * k] + ctrl[3 * k + 1] * (dae.t - ctrl[3 * k + 2])

    sx, sz = dae.x_nominal(), dae.z_nominal()
    U = ca.vertcat(*u_expr) if nu else ca.SX(0, 1)

    # integration grid: requested times plus breakpoints inside the span
    inner = [b for b in breakpoints if t[0] < b < t[-1]]
    grid = np.unique(np.concatenate([t, np.asarray(inner, dtype=float)]))
    keep_idx = np.searchsorted(grid, t)

    # consistent algebraic start
    controls = _controls(sampled_in, grid)
    u0_num = np.array(ca.Function("u0", [dae.t, ctrl], [U])(
        grid[0], controls[:, 0])).ravel() if nu else np.zeros(0)
    z0 = consistent_algebraics(dae, x_init, u0_num, p_vals, z_init, float(grid[0]))

    outputs_fun = _output_function(dae, p_vals, out_idx)
    if method == "bdf2":
        Xa, Za = _fixed_step(dae, t, U, ctrl, sampled_in, sorted(jumps), x_init, z0, p_vals,
                             max_step or dt, compile)
        if progress:
            progress(1.0)
    else:
        xs = ca.SX.sym("xs", dae.x.numel())
        zs = ca.SX.sym("zs", dae.z.numel())
        subs_from = ca.vertcat(dae.x, dae.z, dae.u, dae.p)
        subs_to = ca.vertcat(xs * ca.DM(sx), zs * ca.DM(sz), U, ca.DM(p_vals))
        dae_dict = {"x": xs, "t": dae.t, "u": ctrl,
                    "ode": ca.substitute(dae.f, subs_from, subs_to) / ca.DM(sx)}
        opts: dict = {"reltol": rtol, "abstol": atol, "max_num_steps": 200000}
        if max_step:
            opts["max_step_size"] = max_step
        if dae.z.numel():
            dae_dict.update({"z": zs, "alg": ca.substitute(dae.g, subs_from, subs_to)})
            plugin = "idas"
            opts["calc_ic"] = True
        else:
            plugin = "cvodes"
        Xa, Za = _adaptive(dae_dict, plugin, opts, grid, keep_idx, controls, x_init, z0, sx,
                           sz, chunks, progress)
    Ua = np.zeros((t.size, nu))
    if nu:
        # each sample's controls are those of the interval starting at it (the last
        # sample, which starts none: those of the last interval)
        j = np.clip(np.searchsorted(grid, t, side="right"), 1, grid.size - 1)
        ufun = ca.Function("u", [dae.t, ctrl], [U]).map(t.size)
        Ua = np.array(ufun(t[None, :], controls[:, j - 1])).T.reshape(t.size, nu)
    Y = outputs_fun(Xa, Za, Ua, t)

    signals: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}
    for k, s in enumerate(dae.states):
        signals[s.name], units[s.name] = Xa[:, k], s.unit
    for k, s in enumerate(dae.algebraics):
        signals[s.name], units[s.name] = Za[:, k], s.unit
    for k, s in enumerate(dae.inputs):
        signals[s.name], units[s.name] = Ua[:, k], s.unit
    for k, i in enumerate(out_idx):
        s = dae.outputs[i]
        signals[s.name], units[s.name] = Y[:, k], s.unit
    return SimResult(t.copy(), signals, units, dict(dae.aliases), dae.name)


@contextlib.contextmanager
def _solver_messages() -> Iterator[None]:
    """The integrator's own messages (CasADi and SUNDIALS write them to Python's stderr) held
    back while it runs: passed on when it returns, dropped when it raises, since the caller
    then reports the failure (or the interrupt) in one line of its own."""
    held = io.StringIO()
    with contextlib.redirect_stderr(held):
        yield
    sys.stderr.write(held.getvalue())


def _adaptive(dae_dict: dict, plugin: str, opts: dict, grid: np.ndarray, keep_idx: np.ndarray,
              controls: np.ndarray, x_init: np.ndarray, z0: np.ndarray, sx: np.ndarray,
              sz: np.ndarray, chunks: int, progress: Callable[[float], None] | None
              ) -> tuple[np.ndarray, np.ndarray]:
    """States and algebraic variables (SI) on ``grid[keep_idx]`` from CVODES/IDAS (the scaled
    DAE ``dae_dict``), integrated in ``chunks`` pieces of the grid."""
    nz = sz.size
    xs_now = x_init / sx
    zs_now = z0 / sz if nz else np.zeros(0)
    X = [np.asarray(x_init)]
    Z = [np.asarray(z0)]
    pieces = np.array_split(np.arange(1, grid.size), max(1, min(chunks, grid.size - 1)))
    done = 0
    for piece in pieces:
        if piece.size == 0:
            continue
        t_start = grid[piece[0] - 1]
        tg = grid[piece]
        F = ca.integrator("sim", plugin, dae_dict, float(t_start), tg.tolist(), opts)
        us = controls[:, piece - 1]
        try:
            with _solver_messages():
                r = F(x0=xs_now, z0=zs_now, u=us)
        except RuntimeError as err:
            raise SimulationError(f"{plugin} failed between t = {t_start:.6g} s and "
                                  f"{tg[-1]:.6g} s: {str(err).splitlines()[-1][:160]}") from None
        xf = np.array(r["xf"]) * sx[:, None]
        X.extend(xf.T)
        if nz:
            zf = np.array(r["zf"]) * sz[:, None]
            Z.extend(zf.T)
            zs_now = np.array(r["zf"])[:, -1]
        else:
            Z.extend(np.zeros((piece.size, 0)))
        xs_now = np.array(r["xf"])[:, -1]
        done += piece.size
        if progress:
            progress(done / (grid.size - 1))
    Xa = np.array(X)[keep_idx]
    Za = np.array(Z)[keep_idx] if nz else np.zeros((keep_idx.size, 0))
    return Xa, Za


#: largest last Newton correction of a step of the fixed-step method (scaled states)
NEWTON_TOL = 1e-3
#: the BDF2 loops built, by model structure (the equations' identity, the scaling, compile)
_BDF2_LOOPS: dict[tuple, tuple[ca.SX, object]] = {}


def _fixed_step(dae: Dae, t: np.ndarray, U: ca.SX, ctrl: ca.SX,
                sampled_in: list[tuple[int, Sampled]], jumps: list[float], x_init: np.ndarray,
                z0: np.ndarray, p_vals: np.ndarray, max_step: float, compile: bool | None
                ) -> tuple[np.ndarray, np.ndarray]:
    """States and algebraic variables (SI) on the uniform grid ``t`` from the compiled BDF2
    loop (:mod:`hydrodesign.core.bdf`), with ``k`` equal steps per sample interval; at each
    time of ``jumps`` (inputs' discontinuities) the step ending on it takes the inputs just
    before it and the method restarts at the first step time from it."""
    from .bdf import Bdf2

    dt = float(t[1] - t[0])
    k = max(1, int(np.ceil(dt / max_step - 1e-9)))
    h = dt / k
    steps = (t.size - 1) * k
    fine = t[0] + h * np.arange(1, steps + 1)
    at = fine.copy()
    restarts = []
    for b in jumps:
        j = int(np.searchsorted(fine, b - 1e-9 * h))  # the first step ending at or after b
        if j < steps:
            if abs(fine[j] - b) <= 1e-9 * h:
                at[j] = b - 1e-6 * h
            if j + 1 < steps:
                restarts.append(j + 1)
    nu = dae.u.numel()
    u = np.zeros((nu, steps))
    if nu:
        ufun = ca.Function("u", [dae.t, ctrl], [U]).map(steps)
        u = np.array(ufun(at[None, :], np.zeros((ctrl.numel(), steps))))
        for i, s in sampled_in:
            u[i] = s.at(fine)
    key = (id(dae.f), id(dae.g), tuple(dae.x_nominal()), tuple(dae.z_nominal()), compile)
    if key not in _BDF2_LOOPS or _BDF2_LOOPS[key][0] is not dae.f:
        if len(_BDF2_LOOPS) >= 16:  # the loops of the models simulated last
            del _BDF2_LOOPS[next(iter(_BDF2_LOOPS))]
        _BDF2_LOOPS[key] = (dae.f, Bdf2(dae, compile))
    traj = _BDF2_LOOPS[key][1].run(float(t[0]), h, steps, u, x_init, z0, p_vals, restarts)
    bad = np.flatnonzero(~(traj.correction <= NEWTON_TOL))
    if bad.size:
        i = int(bad[0])
        raise SimulationError(
            f"bdf2: the Newton iteration of the step to t = {traj.t[i + 1]:.6g} s did not "
            f"converge (last correction {traj.correction[i]:.3g} of the nominal values); "
            f"a smaller max_step or method='reference'")
    return traj.x[::k], traj.z[::k]


def _controls(sampled_in: list[tuple[int, Sampled]], grid: np.ndarray) -> np.ndarray:
    """(3·n_sampled, len(grid) − 1): per interval [t_a, t_b] of ``grid`` (columns), for every
    sampled input the rows (value at t_a, slope on [t_a, t_b], t_a)."""
    ta, tb = grid[:-1], grid[1:]
    rows = []
    for _, s in sampled_in:
        va, vb = s.at(ta), s.at(tb)
        rows += [va, (vb - va) / (tb - ta), ta]
    return np.array(rows, dtype=float).reshape(3 * len(sampled_in), ta.size)


OutputFunction = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def _wanted_outputs(dae: Dae, names: Sequence[str] | None) -> list[int]:
    """Indices of the outputs among ``names`` (all outputs for ``None``); a name that is no
    state, algebraic variable, input or output of ``dae`` is refused."""
    if names is None:
        return list(range(len(dae.outputs)))
    idx = set()
    for name in names:
        kind, i = dae.kind_of(name)
        if kind == "output":
            idx.add(i)
        elif kind not in ("state", "algebraic", "input"):
            raise ValueError(f"outputs: '{name}' is a {kind} of {dae.name}, not a signal of "
                             "the result")
    return sorted(idx)


def _along(dae: Dae, expr: ca.SX, p_vals: np.ndarray) -> OutputFunction:
    """``expr`` (of the states, algebraic variables, inputs, parameters and time) as a
    function of the sampled (X, Z, U, T), one row per sample; the parameters are numbers
    along a result: substituted, not mapped as a column per sample."""
    fun = ca.Function("along", [dae.x, dae.z, dae.u, dae.t],
                      [ca.substitute(expr, dae.p, ca.DM(p_vals))])

    def evaluate(X, Z, U, T):
        n = X.shape[0]
        m = fun.map(n)
        y = m(X.T, Z.T if Z.size else np.zeros((0, n)), U.T if U.size else np.zeros((0, n)),
              T[None, :])
        return np.array(y).T
    return evaluate


def _output_function(dae: Dae, p_vals: np.ndarray, idx: list[int]) -> OutputFunction:
    if not idx:
        return lambda X, Z, U, T: np.zeros((X.shape[0], 0))
    return _along(dae, dae.h if len(idx) == dae.h.numel() else dae.h[idx], p_vals)


def value_of(result: SimResult, dae: Dae, name: str) -> np.ndarray:
    """Any named quantity of ``dae`` (e.g. an eliminated port flow) along a result."""
    n = result.t.size

    def stacked(names: list[str]) -> np.ndarray:
        return np.column_stack([result[s] for s in names]) if names else np.zeros((n, 0))

    return np.ravel(_along(dae, dae.expr(name), dae.p_values)(
        stacked(dae.state_names), stacked(dae.algebraic_names), stacked(dae.input_names),
        result.t))
