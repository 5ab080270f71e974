"""The strategies of PHYSICS.md §6 on one plant, as plain data for ``hydrodesign control
compare`` / ``dp-loop`` (JSON): controllers as state space in s with named inputs and output,
per piston position the margins of each loop and the bandwidths of position and specific force,
and the tracking errors on the task's references from non-linear simulation."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import control
import numpy as np

from hydrodesign.core import System

from .dp_loop import DpLoopDesign, best_proportional_gain, proportional
from .estimation import velocity_observer
from .plant import NAMES, PlantNames, plant_cases, stroke_positions
from .strategies import (
    Strategy,
    analyse,
    cascade,
    design_model,
    lmi_gains,
    lqr_gains,
    outer_loop_gains,
    position_servo,
    state_feedback,
    track,
    valve_compensated,
    velocity_gain,
    with_estimated_velocity,
)
from .task import Loaded, MinimumJerkStep, Sine


def controller_json(ctrl: control.StateSpace, inputs: Sequence[str],
                    output: str = "valve.u") -> dict:
    """State space in s: A, B, C, D (SI), input and output names."""
    n = ctrl.nstates
    return {"form": "state-space (continuous time, SI)", "inputs": list(inputs),
            "outputs": [output],
            "A": np.asarray(ctrl.A).reshape(n, n).tolist(), "B": np.asarray(ctrl.B).tolist(),
            "C": np.asarray(ctrl.C).tolist(), "D": np.asarray(ctrl.D).tolist()}


#: modulus margin of the proportional ΔP loops of the compared strategies: |S| ≤ MAX_S and
#: |T| ≤ MAX_T on every design plant (the margins of the robust ΔP loop, dp_loop.py)
MAX_S = MAX_T = 2.0
#: outer-loop corner of the cascades [Hz]: K_p = ω₀², K_v = 1.4·ω₀ (a damping ratio of 0.7)
OUTER_HZ = 2.0
#: position-loop gain of the position servo [1/m]: full valve command at 5 cm error
POSITION_GAIN = 1.0 / 0.05


def dp_gain(cases: Sequence, max_S: float = MAX_S, max_T: float = MAX_T,
            names: PlantNames = NAMES) -> float:
    """The proportional ΔP gain of the compared strategies [1/Pa]: the largest with the stated
    margins |S| ≤ ``max_S``, |T| ≤ ``max_T`` on every plant of ``cases``
    (:func:`~hydrodesign.control.dp_loop.best_proportional_gain`)."""
    return best_proportional_gain(cases, max_S, max_T, names=names)


def strategies(system: System, names: PlantNames = NAMES,
               observer_hz: float = 30.0) -> tuple[list[Strategy], list]:
    """The compared strategies, designed on the plant at mid-stroke (LMI: over the stroke and
    ±30 % load; the proportional ΔP gain over the stroke at the margins :data:`MAX_S`,
    :data:`MAX_T`, :func:`dp_gain`). Returns (strategies, design cases).

    (a) position servo with static ΔP feedback (that ΔP gain); (b) LQR state feedback with
    the velocity observer; (c) LMI state feedback with the observer; (d) cascade ΔP control
    without velocity compensation, with velocity feedforward, with positive velocity feedback;
    (e) the cascade with velocity feedforward and valve load-pressure compensation."""
    dae = system.flatten()
    pos = stroke_positions(dae, 5)
    nominal = plant_cases(dae, pos, names=names)
    mid = nominal[2]
    M = dae.parameter_value(f"{names.actuator}.M")
    A = dae.parameter_value(f"{names.actuator}.area_1")
    b = dae.parameter_value(f"{names.actuator}.b")
    P_s = supply_pressure(dae)
    g_v = velocity_gain(mid, names)
    k_dp = dp_gain(nominal, names=names)
    Kp, Kv = outer_loop_gains(OUTER_HZ)
    obs = velocity_observer(M, A, b, 2 * np.pi * observer_hz)
    F, G = design_model(mid, names)
    design = plant_cases(dae, pos, masses=[0.7 * M, 1.3 * M], names=names)
    k_lmi = lmi_gains([design_model(c, names) for c in design])

    def casc(**kw) -> Strategy:
        return cascade(proportional(k_dp), M, A, g_v, Kp, Kv, **kw)
    out = [
        position_servo(POSITION_GAIN, k_dp),
        with_estimated_velocity(state_feedback(lqr_gains(F, G), g_v, "lqr"), obs),
        with_estimated_velocity(state_feedback(k_lmi, g_v, "lmi"), obs),
        casc(feedforward=False),
        casc(feedforward=True),
        casc(feedforward=False, positive_velocity=True),
        valve_compensated(casc(feedforward=True), P_s),
    ]
    return out, design


def supply_pressure(dae, supply: str = "supply.p_s", tank: str = "tank.p_t") -> float:
    """P_s − P_T [Pa] of the model (the pressure the valve compensation refers to); 200 bar if
    the model has no such parameters."""
    try:
        return dae.parameter_value(supply) - dae.parameter_value(tank)
    except (KeyError, ValueError):
        return 200e5


def output_stage(st: Strategy) -> dict:
    """The non-linear output stage of a strategy's controller component (JSON): the valve
    compensation u = u_c/√((P_s − sgn(u_c)ΔP)/P_s) if on, and the command limit ±1."""
    out: dict = {"saturation": "u = u_max·sat(u/u_max), u_max = 1 (smooth)"}
    if st.effects.get("valve_compensation"):
        out["valve_compensation"] = {"law": "u = u_c / sqrt((P_s - sgn(u_c)*dp)/P_s)",
                                     "P_s": st.params.get("P_s")}
    return out


def compare(system: System, names: PlantNames = NAMES, n_positions: int = 5,
            references: Sequence | None = None, simulate: bool = True,
            progress: Callable[[str, int, int], None] | None = None,
            responses: list | None = None) -> dict:
    """Every strategy analysed at ``n_positions`` across the stroke, tracking from mid-stroke.

    A model with a static load (``actuator.gravity_force`` F_L ≠ 0, e.g. an upright leg) is
    tracked with the specific-force references a_ref = ẍ_ref + F_L/M
    (:class:`~hydrodesign.control.task.Loaded`): the load is known to the cascades' ΔP
    reference, so what remains of its effect is the valve's load-pressure dependence that
    strategy (e) compensates. ``progress(what, done, total)`` is told each analysis and
    tracking run; ``responses``, a list, receives per tracking run ``strategy``,
    ``reference``, ``t`` [s], ``x`` and ``x_ref`` [m]."""
    dae = system.flatten()
    cases = plant_cases(dae, stroke_positions(dae, n_positions), names=names)
    mid = cases[len(cases) // 2]
    refs = list(references or [Sine(0.1, 0.05), Sine(1.0, 0.05), Sine(10.0, 0.002),
                               MinimumJerkStep(0.1, 0.3)])
    try:
        load = dae.parameter_value(f"{names.actuator}.gravity_force")
    except (KeyError, ValueError):
        load = 0.0
    if load:
        M = dae.parameter_value(f"{names.actuator}.M")
        refs = [Loaded(r, load / M) for r in refs]
    strats, _ = strategies(system, names)
    rows = []
    total = len(strats) * (len(cases) + (len(refs) if simulate else 0))
    done = 0

    def tick(what: str) -> None:
        nonlocal done
        done += 1
        if progress:
            progress(what, done, total)

    for st in strats:
        per = []
        for c in cases:
            per.append({"x": c.x, **analyse(st, c, names=names)})
            tick(f"{st.name}: x = {c.x:.3f} m")
        row = {"name": st.name, "description": st.description,
               "controller": {**controller_json(st.ctrl, st.inputs),
                              "output_stage": output_stage(st)},
               "positions": per}
        if simulate:
            trk = []
            for r in refs:
                dur = (r.settle() + 1.0 / r.f_hz) if isinstance(
                    getattr(r, "reference", r), Sine) else 1.0
                t = np.linspace(0.0, dur, 1501)
                try:
                    out = track(system, st, mid, r, t, names)
                    trk.append({k: v for k, v in out.items() if k not in ("result", "x_ref")})
                    if responses is not None:
                        responses.append({"strategy": st.name, "reference": r.label, "t": t,
                                          "x": out["result"][names.x], "x_ref": out["x_ref"]})
                except Exception as err:  # an unstable loop may stop the integrator
                    trk.append({"reference": r.label, "error": str(err).splitlines()[0][:160]})
                tick(f"{st.name}: tracking {r.label}")
            row["tracking"] = trk
        rows.append(row)
    return {"model": dae.name, "positions": [c.x for c in cases], "load_force_N": load,
            "dp_gain_margins": {"max_S": MAX_S, "max_T": MAX_T}, "strategies": rows}


def dp_loop_json(design: DpLoopDesign) -> dict:
    return {"structure": list(design.structure.blocks), "parameters": design.params,
            "controller": controller_json(design.controller, ["dp_error"]),
            "transfer_function": {"num": np.asarray(control.tf(design.controller).num[0][0]
                                                    ).tolist(),
                                  "den": np.asarray(control.tf(design.controller).den[0][0]
                                                    ).tolist()},
            "bandwidth_hz": design.bandwidth_hz,
            "proportional": {"K": design.K_proportional,
                             "bandwidth_hz": design.bandwidth_proportional_hz},
            "stable": design.stable, "status": design.status, "seconds": design.seconds,
            "cases": design.metrics}


def plot_responses(responses: list[dict]):
    """The tracking runs of :func:`compare` (its ``responses``): one panel per reference, the
    position error x − x_ref [mm] against time per strategy, the legend beside the panels."""
    import matplotlib.pyplot as plt

    refs = list(dict.fromkeys(r["reference"] for r in responses))
    names = list(dict.fromkeys(r["strategy"] for r in responses))
    cols = 2 if len(refs) > 1 else 1
    rows = -(-len(refs) // cols)
    fig, axes = plt.subplots(rows, cols, figsize=(9.0, 2.6 * rows), squeeze=False,
                             layout="constrained")
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, ref in zip(axes.ravel(), refs, strict=False):
        for r in responses:
            if r["reference"] == ref:
                k = names.index(r["strategy"])
                ax.plot(r["t"], (r["x"] - r["x_ref"]) * 1e3, color=colours[k % len(colours)],
                        linewidth=0.9, label=r["strategy"])
        ax.set_title(ref, fontsize=9)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("x − x_ref [mm]")
        ax.grid(True, alpha=0.45)
    for ax in axes.ravel()[len(refs):]:
        ax.set_visible(False)
    handles, labels = axes.ravel()[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside right upper", fontsize=8)
    return fig
