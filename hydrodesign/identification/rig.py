"""Virtual test rig: any hydrodesign model measured like a lab measures a servo-system.

The rig simulates a model for the excitation of a :class:`~hydrodesign.identification.data.Run`
(stepped sine, steps of the position reference, or a recorded ``r``), with the run's position
controller closed around the model (``../shared/DATA_FORMAT.md``):

    u = r + k_p (x_ref(t) − x_p),

records the columns of the campaign format through a sensor model (additive white Gaussian noise
of a stated standard deviation per column, optional quantisation step) and returns ``Run``
objects / a :class:`~hydrodesign.identification.data.Campaign` that
``identification.campaign.write_campaign`` writes in the same format as a lab's campaign.

Setups: ``"actuator"`` simulates the whole model; ``"valve"`` ("valve alone, ports blocked")
simulates only the valve's states, which is exact for a valve whose spool dynamics do not depend
on the port pressures (the reduced three-stage valve of seed Section 2.5: pilot sections and
main-spool integrator; its flow-force gain ``K_ff`` is set to 0 there, since no flow passes
blocked ports). A valve whose states depend on other states is refused.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Mapping, Sequence

import casadi as ca
import numpy as np

from hydrodesign.core.simulate import TimeFunction, simulate, spline
from hydrodesign.core.system import Dae, Signal
from hydrodesign.core.trim import OperatingPoint, trim

from .data import Campaign, Controller, Run, Segment, SignalInfo, Step

#: campaign column → model quantity (qualified names of the nominal model of ``rig_model``)
COLUMNS: dict[str, str] = {
    "u": "valve.u",
    "x_m": "valve.spool",
    "p_1": "actuator.p_1",
    "p_2": "actuator.p_2",
    "dp": "actuator.dp",
    "x_p": "actuator.x",
    "a_p": "actuator.a",
}

#: standard deviations of the default sensor noise per column (SI): a ±1 spool sensor at
#: 0.1 %, pressure transducers at 2 bar / 0.5 bar·√2 class, a position encoder at 5 µm and
#: an accelerometer at 0.05 m/s² (assumed, order of a lab rig; example campaigns are similar)
DEFAULT_NOISE: dict[str, float] = {"x_m": 1e-3, "p_1": 5e4, "p_2": 5e4, "dp": 7e4,
                                   "x_p": 5e-6, "a_p": 0.05}

SIGNALS: dict[str, SignalInfo] = {
    "t": SignalInfo("s", "time"),
    "r": SignalInfo("1", "excitation added to the command"),
    "u": SignalInfo("1", "valve command, +-1 full scale"),
    "x_m": SignalInfo("1", "main spool position, +-1 full stroke"),
    "p_1": SignalInfo("Pa", "chamber 1 pressure"),
    "p_2": SignalInfo("Pa", "chamber 2 pressure"),
    "dp": SignalInfo("Pa", "p_1 - p_2, chamber side"),
    "x_p": SignalInfo("m", "piston position, 0 at the chamber-1 end"),
    "a_p": SignalInfo("m/s^2", "piston acceleration"),
}

R_NAME, XREF_NAME, U_NAME = "rig.r", "rig.x_ref", "rig.u"


@dataclasses.dataclass
class Sensors:
    """Sensor model: white Gaussian noise ``noise[column]`` (standard deviation, SI) and an
    optional quantisation step ``quantum[column]``; ``seed`` makes the noise repeatable."""

    noise: Mapping[str, float] = dataclasses.field(default_factory=lambda: dict(DEFAULT_NOISE))
    quantum: Mapping[str, float] = dataclasses.field(default_factory=dict)
    seed: int | None = 0

    def measure(self, data: dict[str, np.ndarray], rng: np.random.Generator) -> None:
        for k, y in data.items():
            if k in ("t", "r", "u"):
                continue
            y = y + rng.normal(0.0, self.noise.get(k, 0.0), y.shape) if self.noise.get(k) \
                else y
            q = self.quantum.get(k)
            data[k] = np.round(y / q) * q if q else y


def closed_loop(dae: Dae, kp: float, u_name: str = "valve.u", x_name: str = "actuator.x") -> Dae:
    """``dae`` with its input ``u_name`` replaced by the run's position loop
    u = r + k_p (x_ref − x_p) (DATA_FORMAT.md ``controller``); new inputs ``rig.r`` and
    ``rig.x_ref``, new output ``rig.u`` (the command the valve gets)."""
    kind, iu = dae.kind_of(u_name)
    if kind != "input":
        raise ValueError(f"'{u_name}' is not an input of {dae.name}")
    r = ca.SX.sym("rig_r")
    xr = ca.SX.sym("rig_x_ref")
    u_expr = r + kp * (xr - dae.expr(x_name))
    keep = [i for i in range(dae.u.numel()) if i != iu]
    old_u = dae.u[iu]

    def sub(e: ca.SX) -> ca.SX:
        return ca.substitute(e, old_u, u_expr)

    u_new = ca.vertcat(r, xr, *[dae.u[i] for i in keep])
    inputs = [Signal(R_NAME, "1", "excitation added to the command", 0.1, 0.0),
              Signal(XREF_NAME, "m", "position reference of the loop", 1.0, 0.0),
              *[dae.inputs[i] for i in keep]]
    return dataclasses.replace(
        dae, name=f"{dae.name}_p_loop", u=u_new, f=sub(dae.f), g=sub(dae.g),
        h=ca.vertcat(sub(dae.h), u_expr), inputs=inputs,
        outputs=[*dae.outputs, Signal(U_NAME, "1", "valve command of the loop", 1.0, 0.0)],
        explicit={k: sub(v) for k, v in dae.explicit.items()}, trim_free=[])


def valve_alone(dae: Dae, valve: str = "valve", outputs: Sequence[str] = ("valve.spool",)) -> Dae:
    """The valve's own states as a DAE (setup ``"valve"``: ports blocked). Exact when the
    valve's state equations depend on nothing but its states and input ``valve.u``."""
    idx = [i for i, s in enumerate(dae.states) if s.name.startswith(valve + ".")]
    if not idx:
        raise ValueError(f"{dae.name} has no states of a component '{valve}'")
    others = ca.vertcat(*[dae.x[i] for i in range(dae.x.numel()) if i not in idx], dae.z)
    fv = ca.vertcat(*[dae.f[i] for i in idx])
    hv = ca.vertcat(*[dae.expr(o) for o in outputs])
    if f"{valve}.K_ff" in dae.parameter_names:  # ports blocked: no flow, no flow force
        k_ff = dae.p[dae.kind_of(f"{valve}.K_ff")[1]]
        fv, hv = (ca.substitute(e, k_ff, ca.SX(0.0)) for e in (fv, hv))
    for e, what in ((fv, "state equations"), (hv, "outputs")):
        if others.numel() and ca.depends_on(e, others):
            raise ValueError(f"the {what} of '{valve}' depend on the rest of {dae.name}: "
                             f"the valve cannot be simulated alone")
    ku, iu = dae.kind_of(f"{valve}.u")
    return dataclasses.replace(
        dae, name=f"{dae.name}_{valve}", x=ca.vertcat(*[dae.x[i] for i in idx]),
        z=ca.SX(0, 1), u=dae.u[iu], f=fv, g=ca.SX(0, 1), h=hv,
        states=[dae.states[i] for i in idx], algebraics=[], inputs=[dae.inputs[iu]],
        outputs=[Signal(o, "", o, 1.0, 0.0) for o in outputs],
        explicit={}, trim_free=[])


def excitation(run: Run) -> TimeFunction:
    """r(t) of a run from its description, plus ``offset``: stepped-sine segments with a
    continuous phase from one segment to the next and the amplitude ramped linearly from the
    previous segment's (0 before the first) over the first half of the settling part
    [t_start, t_measure), constant over the measured part [t_measure, t_end); zero outside
    the segments. The lightly damped hydraulic resonance (ζ ≈ 0.05) would otherwise ring
    from each amplitude step into the next measured part and bias the SIDF there. A step run
    has r = offset."""
    segs = sorted(run.segments, key=lambda s: s.t_start)
    off = float(run.offset or 0.0)
    phases, a_prev, ph = [], [], 0.0
    prev = 0.0
    for s in segs:
        phases.append(ph)
        a_prev.append(prev)
        ph += 2 * math.pi * s.frequency * (s.t_end - s.t_start)
        prev = s.amplitude

    def fn(t):
        r = ca.SX(0.0) if isinstance(t, ca.SX) else 0.0
        for s, ph0, a0 in zip(segs, phases, a_prev, strict=True):
            inside = ca.logic_and(t >= s.t_start, t < s.t_end)
            tau = max(0.5 * (s.t_measure - s.t_start), 1e-9)
            amp = a0 + (s.amplitude - a0) * ca.fmin(1.0, (t - s.t_start) / tau)
            r = r + ca.if_else(inside, amp * ca.sin(ph0 + 2 * ca.pi * s.frequency
                                                    * (t - s.t_start)), 0.0)
        return off + r
    bps = tuple(sorted({s.t_start for s in segs} | {s.t_end for s in segs}))
    return TimeFunction(fn, bps, f"excitation of {run.file}")


def reference(run: Run) -> TimeFunction:
    """x_ref(t) of the run's controller with its steps."""
    assert run.controller is not None
    steps = sorted(run.steps, key=lambda s: s.t)
    x0 = run.controller.x_ref

    def fn(t):
        ref = ca.SX(x0)
        for s in steps:
            ref = ca.if_else(t >= s.t, s.x_ref, ref)
        return ref
    return TimeFunction(fn, tuple(s.t for s in steps), f"reference of {run.file}")


def _duration(run: Run) -> float:
    if "t" in run.data and len(run.data["t"]):
        return float(run.data["t"][-1])
    if run.segments:
        return max(s.t_end for s in run.segments)
    if run.steps:
        return max(s.t for s in run.steps) + 1.5
    raise ValueError(f"run {run.file}: no samples, segments or steps: duration unknown")


#: the recorded-reference splines built so far, by run file and the bytes of its t and r: a
#: diagnosis simulates every run once per candidate model, and the interpolant's
#: construction is the same each time; at most ``_SPLINES_MAX`` kept, the
#: oldest dropped first (a spline holds its record: 0.6 MB for a 20 s run at 2 kHz)
_SPLINES: dict[tuple[str, str], TimeFunction] = {}
_SPLINES_MAX = 64


def _recorded_r(file: str, t: np.ndarray, r: np.ndarray) -> TimeFunction:
    """:func:`~hydrodesign.core.simulate.spline` of a run's recorded r, built once per
    distinct record (the key is a digest of the samples, so an edited record is rebuilt)."""
    digest = hashlib.sha1(np.ascontiguousarray(t, dtype=float).tobytes()
                          + np.ascontiguousarray(r, dtype=float).tobytes()).hexdigest()
    key = (file, digest)
    if key not in _SPLINES:
        if len(_SPLINES) >= _SPLINES_MAX:
            _SPLINES.pop(next(iter(_SPLINES)))
        _SPLINES[key] = spline(t, r, f"recorded r of {file}")
    return _SPLINES[key]


def simulate_run(dae: Dae, run: Run, sample_rate: float = 2000.0,
                 sensors: Sensors | None = None, use_recorded_r: bool = False,
                 columns: Mapping[str, str] | None = None,
                 rng: np.random.Generator | None = None,
                 op: OperatingPoint | None = None) -> Run:
    """Simulate ``dae`` for ``run`` (its setup, excitation, controller and outputs) and return
    a new Run with the recorded columns (``t, r, u`` and the run's outputs).

    ``use_recorded_r``: drive with the run's measured ``r`` column (its interpolating cubic
    spline, :func:`~hydrodesign.core.simulate.spline`) instead of the excitation described by
    its segments (cross-validation with the measured excitation). ``sensors=None``:
    noise-free. Time grid: the run's ``t`` if it has samples, else uniform at
    ``sample_rate`` over the described duration. The start is the steady state
    at the run's operating point (r = 0), so the record has no start-up transient.
    """
    cols = dict(COLUMNS if columns is None else columns)
    t = run.data["t"] if "t" in run.data else \
        np.arange(0.0, _duration(run) + 0.5 / sample_rate, 1.0 / sample_rate)
    r_in: object = (_recorded_r(run.file, t, run.data["r"])
                    if use_recorded_r and "r" in run.data else excitation(run))
    out_cols = [c for c in run.outputs if c not in ("t", "r", "u")]
    # one sample at most per step: from a steady state CVODES would otherwise take steps so
    # long that it steps over a reference step and back (seen: a step run that never moved)
    h_max = float(t[1] - t[0])
    if run.setup == "valve":
        vname = cols["u"].split(".")[0]
        wanted = [cols[c] for c in out_cols]
        sub = valve_alone(dae, vname, wanted)
        x0 = np.zeros(sub.x.numel())  # valve at rest, centred (r = 0 before the run)
        res = simulate(sub, t, inputs={cols["u"]: r_in}, x0=x0, max_step=h_max,
                       outputs=wanted)
        data = {"t": t.copy(), "r": res[cols["u"]].copy(), "u": res[cols["u"]].copy()}
        for c in out_cols:
            data[c] = res[cols[c]].copy()
    elif run.setup == "actuator":
        if run.controller is None:
            raise ValueError(f"run {run.file}: an actuator run needs its controller")
        cl = closed_loop(dae, run.controller.kp, cols["u"], cols["x_p"])
        if op is None:
            op = loop_rest(dae, cl, run, cols)
        res = simulate(cl, t, inputs={R_NAME: r_in, XREF_NAME: reference(run)}, x0=op,
                       max_step=h_max, outputs=[U_NAME, *(cols[c] for c in out_cols)])
        data = {"t": t.copy(), "r": res[R_NAME].copy(), "u": res[U_NAME].copy()}
        for c in out_cols:
            data[c] = res[cols[c]].copy()
    else:
        raise ValueError(f"run {run.file}: unknown setup '{run.setup}'")
    if sensors is not None:
        rng = rng or np.random.default_rng(sensors.seed)
        sensors.measure(data, rng)
    return dataclasses.replace(run, data=data)


def loop_rest(dae: Dae, cl: Dae, run: Run, columns: Mapping[str, str] | None = None
              ) -> OperatingPoint:
    """The rest state of the closed loop ``cl`` (:func:`closed_loop` of ``dae``) at the run's
    reference with r = 0: the open-loop trim that holds the piston there (the valve command
    free), then the loop's own trim from it."""
    cols = dict(COLUMNS if columns is None else columns)
    assert run.controller is not None
    x_ref0 = run.controller.x_ref
    op_open = trim(dae, at={cols["x_p"]: x_ref0, **_fixed_inputs(dae, cols["u"])},
                   free=[cols["u"]])
    return trim(cl, at={R_NAME: 0.0, XREF_NAME: x_ref0, **_fixed_inputs(cl, None)},
                free=[], guess=OperatingPoint(cl, op_open.x, op_open.z,
                                              np.concatenate([[0.0, x_ref0],
                                                              _others(dae, op_open,
                                                                      cols["u"])]),
                                              op_open.p))


def _fixed_inputs(dae: Dae, exclude: str | None) -> dict[str, float]:
    """Every input except ``exclude`` and the loop's own at its default (e.g. F_ext = 0)."""
    out = {}
    for s, v in zip(dae.inputs, dae.u_default(), strict=True):
        if s.name not in (exclude, R_NAME, XREF_NAME):
            out[s.name] = float(v)
    return out


def _others(dae: Dae, op: OperatingPoint, u_name: str) -> list[float]:
    return [float(v) for s, v in zip(dae.inputs, op.u, strict=True) if s.name != u_name]


def stepped_sine_run(file: str, setup: str, frequencies: Sequence[float],
                     amplitude: float | Sequence[float], outputs: Sequence[str],
                     piston_position: float | None = None, kp: float = 2.0,
                     periods_settle: int = 4, periods_measure: int = 8,
                     t_min_measure: float = 0.2, t_min_settle: float = 0.6,
                     t_rest: float = 0.0) -> Run:
    """A stepped-sine Run description (no samples) in the campaign's conventions: per
    frequency a settling part and a measured part of whole periods. The settling part is at
    least ``t_min_settle``: the hydraulic resonance is lightly damped (ζ ≈ 0.1, transient
    decay ~ e^(−ζω_h t)), and a transient left in the measured part biases the SIDF there.
    ``t_rest`` [s]: the rig at rest (no excitation) before the first segment, whose means
    are the run's rest values (:func:`~hydrodesign.identification.points.static_points`)."""
    if not (math.isfinite(t_rest) and t_rest >= 0.0):
        raise ValueError(f"stepped_sine_run {file}: t_rest must be >= 0, got {t_rest}")
    amps = np.broadcast_to(np.asarray(amplitude, dtype=float), (len(frequencies),))
    segs, t0 = [], float(t_rest)
    for f, a in zip(frequencies, amps, strict=True):
        per = 1.0 / f
        settle = max(periods_settle * per, np.ceil(t_min_settle / per) * per)
        meas = max(periods_measure * per, np.ceil(t_min_measure / per) * per)
        segs.append(Segment(float(f), float(a), t0, t0 + settle, t0 + settle + meas))
        t0 += settle + meas
    ctrl = None
    if setup == "actuator":
        assert piston_position is not None
        ctrl = Controller("p-position", kp, piston_position)
    return Run(file=file, setup=setup, excitation="stepped-sine", input="u",
               outputs=list(outputs), amplitude=float(amps[0]), offset=0.0,
               piston_position=piston_position, controller=ctrl, segments=segs)


def shaped_amplitudes(dae: Dae, position: float, frequencies: Sequence[float],
                      dp_target: float, a_max: float = 0.3, a_min: float = 1e-4,
                      columns: Mapping[str, str] | None = None) -> np.ndarray:
    """Command amplitudes per frequency that keep the ΔP amplitude near ``dp_target`` [Pa]
    on the linearised model at ``position`` (as the example campaigns do: the hydraulic
    resonance would otherwise drive ΔP far into the non-linear range), clipped to
    [a_min, a_max]."""
    from hydrodesign.core.frequency import bode
    from hydrodesign.core.linearise import linearise

    cols = dict(COLUMNS if columns is None else columns)
    op = trim(dae, at={cols["x_p"]: position, **_fixed_inputs(dae, cols["u"])},
              free=[cols["u"]])
    ss = linearise(dae, op, inputs=[cols["u"]], outputs=[cols["dp"]])
    g = np.abs(bode(ss, cols["u"], cols["dp"], np.asarray(frequencies, dtype=float)).h)
    return np.clip(dp_target / g, a_min, a_max)


def step_run(file: str, piston_position: float, steps: Sequence[tuple[float, float]],
             outputs: Sequence[str], kp: float = 5.0) -> Run:
    """A step Run description: steps ``(t, x_ref)`` of the loop's reference."""
    return Run(file=file, setup="actuator", excitation="step", input="u", outputs=list(outputs),
               piston_position=piston_position,
               controller=Controller("p-position", kp, piston_position),
               steps=[Step(float(t), float(x)) for t, x in steps])


def virtual_campaign(dae: Dae, runs: Sequence[Run], rig: Mapping[str, float | str],
                     name: str = "virtual rig campaign", sample_rate: float = 2000.0,
                     sensors: Sensors | None = None, description: str = "") -> Campaign:
    """Measure every run on the model: a Campaign in the format of a lab's (the ``rig`` facts
    are what the lab would list, e.g. the nominal values, not the simulated truth)."""
    sensors = sensors if sensors is not None else Sensors()
    rng = np.random.default_rng(sensors.seed)
    measured = [simulate_run(dae, r, sample_rate, sensors, rng=rng) for r in runs]
    return Campaign(name=name, sample_rate=sample_rate, rig=dict(rig), signals=dict(SIGNALS),
                    runs=measured,
                    description=description or f"virtual rig: model {dae.name}")


def identification_runs(nominal: Dae, positions: Sequence[float] = (0.575, 0.3)) -> list[Run]:
    """A compact identification campaign: a valve stepped sine (5–450 Hz, 5 % command) and
    actuator stepped sines (2–120 Hz, amplitudes shaped for ≈ 10 bar of ΔP) at ``positions``;
    the one the virtual-rig recovery test and its benchmark share."""
    runs = [stepped_sine_run("runs/valve.csv", "valve", np.geomspace(5, 450, 12), 0.05,
                             ["x_m"], t_min_settle=0.05, t_min_measure=0.1)]
    fa = np.geomspace(2, 120, 8)
    for x in positions:
        a = shaped_amplitudes(nominal, x, fa, 10e5, a_max=0.05)
        runs.append(stepped_sine_run(f"runs/act_x{x}.csv", "actuator", fa, a,
                                     ["x_m", "dp", "a_p"], x, t_min_settle=0.5,
                                     t_min_measure=0.2))
    return runs
