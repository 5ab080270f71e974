"""The designed controller and velocity estimator as embedded C code (issue 6, item 7).

Steps:

1. :func:`controller_with_estimator` — one linear system from the strategy's inputs (references,
   x, ΔP) to the outputs (u, v̂): the strategy with its velocity input fed by the observer
   (:func:`~hydrodesign.control.strategies.with_estimated_velocity`), plus the observer's v̂ as a
   second output;
2. :func:`discretise` — Tustin (bilinear) transform at a stated sample rate f_s = 1/T
   (:func:`scipy.signal.cont2discrete`, ``method="bilinear"``; Franklin, Powell & Workman,
   *Digital Control of Dynamic Systems*, §6.3.2): s ← (2/T)(z − 1)/(z + 1), so
   H_d(e^{jωT}) = H_c(j(2/T)·tan(ωT/2)) exactly (frequency warping, no aliasing);
3. :func:`step_function` — the difference equations x_c[k+1] = A_d x_c[k] + B_d w[k],
   y[k] = C_d x_c[k] + D_d w[k] written once as a CasADi Function (state, inputs) →
   (state', outputs), exported by :meth:`casadi.Function.generate` as C;
4. :func:`build` — that C file plus a small driver (:data:`DRIVER`) compiled with gcc into an
   executable that reads one input row per sample from stdin and prints the outputs
   (``%.17g``, round-trip exact), so :func:`run_compiled` can play a recorded input sequence
   through it. :func:`simulate_python` is the independent reference: :func:`scipy.signal.dlsim`
   on the same discrete matrices.

The export is the linear controller: the smooth valve-command limit and the valve-compensation
effect of :class:`~hydrodesign.components.controllers.LinearController` are not part of it.
"""

from __future__ import annotations

import shutil
import subprocess
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import control
import numpy as np
import scipy.signal

from hydrodesign.io import atomic_write

from .strategies import Strategy, with_estimated_velocity

DEFAULT_RATE_HZ = 10_000.0  # sample rate of the exported controller [Hz]


@dataclass
class DiscreteController:
    """x_c[k+1] = A x_c[k] + B w[k], y[k] = C x_c[k] + D w[k] at sample time ``dt`` [s];
    ``inputs``/``outputs`` name the columns of B, D and the rows of C, D (SI units)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    inputs: list[str]
    outputs: list[str]
    method: str = "tustin"
    meta: dict = field(default_factory=dict)

    @property
    def nstates(self) -> int:
        return self.A.shape[0]

    def frf(self, w: np.ndarray) -> np.ndarray:
        """H(e^{jωT}) for ω = ``w`` [rad/s]; shape (len(w), outputs, inputs)."""
        out = np.empty((len(w), self.C.shape[0], self.B.shape[1]), dtype=complex)
        n = self.nstates
        for k, wk in enumerate(np.asarray(w, float)):
            z = np.exp(1j * wk * self.dt)
            out[k] = self.D + (self.C @ np.linalg.solve(z * np.eye(n) - self.A, self.B)
                               if n else 0.0)
        return out


def controller_with_estimator(strategy: Strategy, observer: control.StateSpace
                              ) -> tuple[control.StateSpace, list[str], list[str]]:
    """(system, input names, output names ``["u", "v_hat"]``) of ``strategy`` (which reads a
    measured ``v``) with the velocity taken from ``observer`` (inputs x, ΔP; output v̂)."""
    est = with_estimated_velocity(strategy, observer)
    c = est.ctrl
    n = c.nstates
    no = observer.nstates
    A = np.asarray(c.A).reshape(n, n)
    B, C, D = np.asarray(c.B), np.asarray(c.C), np.asarray(c.D)
    Co, Do = np.asarray(observer.C), np.asarray(observer.D)
    c_v = np.hstack([np.zeros((1, n - no)), Co])      # observer states are the last ``no``
    d_v = np.zeros((1, len(est.inputs)))
    d_v[0, est.inputs.index("x")] = Do[0, 0]
    d_v[0, est.inputs.index("dp")] = Do[0, 1]
    sys = control.ss(A, B, np.vstack([C, c_v]), np.vstack([D, d_v]))
    return sys, list(est.inputs), ["u", "v_hat"]


def discretise(sys: control.StateSpace, rate_hz: float = DEFAULT_RATE_HZ,
               inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None
               ) -> DiscreteController:
    """Tustin discretisation at ``rate_hz`` (module docstring, step 2)."""
    if not rate_hz > 0:
        raise ValueError(f"sample rate {rate_hz} Hz: give a positive number")
    dt = 1.0 / rate_hz
    n = sys.nstates
    A = np.asarray(sys.A).reshape(n, n)
    B, C, D = np.asarray(sys.B, float), np.asarray(sys.C, float), np.asarray(sys.D, float)
    if n:
        Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), dt, method="bilinear")
    else:
        Ad, Bd, Cd, Dd = A, B.reshape(0, D.shape[1]), C.reshape(D.shape[0], 0), D
    ins = list(inputs) if inputs is not None else [f"w{i}" for i in range(D.shape[1])]
    outs = list(outputs) if outputs is not None else [f"y{i}" for i in range(D.shape[0])]
    return DiscreteController(np.asarray(Ad), np.asarray(Bd), np.asarray(Cd), np.asarray(Dd),
                              dt, ins, outs)


def step_function(dc: DiscreteController, name: str = "ctrl_step") -> ca.Function:
    """The CasADi Function (x_c[k], w[k]) → (x_c[k+1], y[k]) (module docstring, step 3)."""
    xc = ca.SX.sym("xc", dc.nstates)
    w = ca.SX.sym("w", len(dc.inputs))
    x_next = ca.mtimes(ca.DM(dc.A), xc) + ca.mtimes(ca.DM(dc.B), w) if dc.nstates \
        else ca.SX(0, 1)
    y = (ca.mtimes(ca.DM(dc.C), xc) if dc.nstates else 0) + ca.mtimes(ca.DM(dc.D), w)
    return ca.Function(name, [xc, w], [x_next, y], ["xc", "w"], ["xc_next", "y"])


DRIVER = r"""/* Driver for the generated controller step {name}: reads rows of {m} inputs (SI) from
   stdin, one row per sample, starting from x_c = 0; prints the {p} outputs of each sample. */
#include <stdio.h>
#include "{name}.h"

int main(void) {{
  casadi_real xc[{nbuf}] = {{0}}, xn[{nbuf}], w[{m}], y[{p}];
  casadi_real work[{nwork}];
  casadi_int iwork[{niwork}];
  const casadi_real *arg[{narg}];
  casadi_real *res[{nres}];
  int i;
  for (;;) {{
    for (i = 0; i < {m}; ++i) if (scanf("%lf", &w[i]) != 1) return 0;
    arg[0] = xc; arg[1] = w; res[0] = xn; res[1] = y;
    if ({name}(arg, res, iwork, work, 0)) return 2;
    for (i = 0; i < {p}; ++i) printf(i ? " %.17g" : "%.17g", y[i]);
    printf("\n");
    for (i = 0; i < {n}; ++i) xc[i] = xn[i];
  }}
}}
"""


@dataclass
class CompiledController:
    """The generated C source, header, driver and executable of one exported controller."""

    name: str
    directory: Path
    source: Path
    header: Path
    driver: Path
    executable: Path | None


def gcc() -> str | None:
    """Path of gcc, None if it is not installed."""
    return shutil.which("gcc")


def build(dc: DiscreteController, out_dir: str | Path, name: str = "ctrl_step",
          compile: bool = True) -> CompiledController:
    """Write ``name.c``/``name.h`` (CasADi code generation), ``name_driver.c`` and, with
    ``compile``, the executable ``name`` built with ``gcc -O2 -std=c99``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    f = step_function(dc, name)
    cg = ca.CodeGenerator(f"{name}.c", {"with_header": True})
    cg.add(f)
    # generate into a scratch folder, then move source and header atomically into place
    tmp = out / f".{name}_gen"
    tmp.mkdir(exist_ok=True)
    cg.generate(str(tmp) + "/")
    for suffix in (".c", ".h"):
        data = (tmp / f"{name}{suffix}").read_text()
        with atomic_write(out / f"{name}{suffix}") as fh:
            fh.write(data)
        (tmp / f"{name}{suffix}").unlink()
    tmp.rmdir()
    sz_arg, sz_res, sz_iw, sz_w = f.sz_arg(), f.sz_res(), f.sz_iw(), f.sz_w()
    driver = DRIVER.format(name=name, m=len(dc.inputs), p=len(dc.outputs), n=dc.nstates,
                           nbuf=max(dc.nstates, 1), nwork=max(sz_w, 1),
                           niwork=max(sz_iw, 1), narg=max(sz_arg, 2), nres=max(sz_res, 2))
    with atomic_write(out / f"{name}_driver.c") as fh:
        fh.write(driver)
    exe = None
    if compile:
        cc = gcc()
        if cc is None:
            raise RuntimeError("gcc is not installed: cannot compile the generated controller")
        exe = out / name
        proc = subprocess.run([cc, "-O2", "-std=c99", "-o", str(exe), f"{name}.c",
                               f"{name}_driver.c", "-lm"], cwd=out, capture_output=True,
                              text=True)
        if proc.returncode:
            raise RuntimeError(f"gcc failed on {out / name}.c:\n{proc.stderr}")
    return CompiledController(name, out, out / f"{name}.c", out / f"{name}.h",
                              out / f"{name}_driver.c", exe)


def run_compiled(compiled: CompiledController, inputs: np.ndarray) -> np.ndarray:
    """Outputs (samples × outputs) of the compiled controller on the input rows ``inputs``
    (samples × inputs), started from x_c = 0."""
    if compiled.executable is None:
        raise RuntimeError(f"{compiled.name} was not compiled")
    U = np.atleast_2d(np.asarray(inputs, float))
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in U) + "\n"
    proc = subprocess.run([str(compiled.executable)], input=text, capture_output=True,
                          text=True, check=True)
    return np.loadtxt(proc.stdout.splitlines(), ndmin=2)


def simulate_python(dc: DiscreteController, inputs: np.ndarray) -> np.ndarray:
    """The same difference equations by :func:`scipy.signal.dlsim` from x_c = 0 (the
    independent reference of :func:`run_compiled`)."""
    U = np.atleast_2d(np.asarray(inputs, float))
    if dc.nstates == 0:
        return U @ dc.D.T
    _, y, _ = scipy.signal.dlsim((dc.A, dc.B, dc.C, dc.D, dc.dt), U,
                                 x0=np.zeros(dc.nstates))
    return np.asarray(y)


def design_export(system, rate_hz: float = DEFAULT_RATE_HZ, n_positions: int = 3,
                  observer_hz: float = 30.0, outer_hz: float = 2.0, names=None
                  ) -> DiscreteController:
    """The controller exported by ``hydrodesign control codegen``: cascade ΔP control with
    velocity feedforward (:func:`~hydrodesign.control.strategies.cascade`) around the robust ΔP
    loop over ``n_positions`` across the stroke (:func:`~hydrodesign.control.dp_loop.\
robust_dp_loop`), outer-loop gains K_p = ω₀², K_v = 1.4 ω₀ with ω₀ = 2π·``outer_hz``, the
    velocity from the observer of :func:`~hydrodesign.control.estimation.velocity_observer`
    (double pole at 2π·``observer_hz``), discretised at ``rate_hz``."""
    from .dp_loop import robust_dp_loop
    from .estimation import velocity_observer
    from .plant import NAMES, as_dae, plant_cases, stroke_positions
    from .strategies import cascade, outer_loop_gains, velocity_gain

    names = names or NAMES
    dae = as_dae(system)
    pos = stroke_positions(dae, n_positions)
    cases = plant_cases(dae, pos, names=names)
    mid = cases[len(cases) // 2]
    M, A, b = (dae.parameter_value(f"{names.actuator}.{p}") for p in ("M", "area_1", "b"))
    design = robust_dp_loop(cases, names=names)
    strat = cascade(design.controller, M, A, velocity_gain(mid, names),
                    *outer_loop_gains(outer_hz), feedforward=True)
    obs = velocity_observer(M, A, b, 2 * np.pi * observer_hz)
    sys, ins, outs = controller_with_estimator(strat, obs)
    dc = discretise(sys, rate_hz, ins, outs)
    dc.meta = {"model": dae.name, "strategy": strat.name, "dp_loop": design.params,
               "dp_loop_bandwidth_hz": design.bandwidth_hz, "dp_loop_stable": design.stable,
               "observer_hz": observer_hz, "outer_hz": outer_hz, "rate_hz": rate_hz,
               "continuous": {"A": np.asarray(sys.A).tolist(), "B": np.asarray(sys.B).tolist(),
                              "C": np.asarray(sys.C).tolist(), "D": np.asarray(sys.D).tolist()}}
    return dc


def as_json(dc: DiscreteController) -> dict:
    """The discrete controller as plain data (matrices SI, names, sample time, design)."""
    return {"form": "discrete state space x[k+1] = A x[k] + B w[k], y[k] = C x[k] + D w[k]",
            "method": dc.method, "dt": dc.dt, "inputs": dc.inputs, "outputs": dc.outputs,
            "A": dc.A.tolist(), "B": dc.B.tolist(), "C": dc.C.tolist(), "D": dc.D.tolist(),
            "design": dc.meta}


def recorded_inputs(dc: DiscreteController, n: int = 2000, seed: int = 0,
                    x0: float = 0.5) -> np.ndarray:
    """A test input record for the controller's named inputs: a 2 Hz, 20 mm sine reference
    with consistent velocity and acceleration, the measured position lagging it by 2 ms plus
    20 µm noise, ΔP a 1 Hz, 20 bar sine plus 0.5 bar noise (SI; unknown names get noise)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dc.dt
    w, a = 2 * np.pi * 2.0, 0.02
    sig = {"x_ref": x0 + a * np.sin(w * t), "v_ref": a * w * np.cos(w * t),
           "a_ref": -a * w * w * np.sin(w * t),
           "x": x0 + a * np.sin(w * (t - 2e-3)) + 20e-6 * rng.standard_normal(n),
           "v": a * w * np.cos(w * (t - 2e-3)) + 1e-3 * rng.standard_normal(n),
           "dp": 20e5 * np.sin(2 * np.pi * t) + 0.5e5 * rng.standard_normal(n)}
    return np.column_stack([sig.get(k, rng.standard_normal(n)) for k in dc.inputs])
