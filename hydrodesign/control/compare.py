"""The strategies of PHYSICS.md §6 on one plant, as plain data for ``hydrodesign control
compare`` / ``dp-loop`` (JSON): controllers as state space in s with named inputs and output,
per piston position the margins of each loop and the bandwidths of position and specific force,
and the tracking errors on the task's references from non-linear simulation."""

from __future__ import annotations

from collections.abc import Sequence

import control
import numpy as np

from hydrodesign.core import System

from .dp_loop import DpLoopDesign, critical_gain, proportional
from .estimation import velocity_observer
from .plant import NAMES, PlantNames, plant_cases, stroke_positions
from .strategies import (
    Strategy,
    analyse,
    cascade,
    design_model,
    lmi_gains,
    lqr_gains,
    position_servo,
    state_feedback,
    track,
    velocity_gain,
    with_estimated_velocity,
)
from .task import MinimumJerkStep, Sine


def controller_json(ctrl: control.StateSpace, inputs: Sequence[str],
                    output: str = "valve.u") -> dict:
    """State space in s: A, B, C, D (SI), input and output names."""
    n = ctrl.nstates
    return {"form": "state-space (continuous time, SI)", "inputs": list(inputs),
            "outputs": [output],
            "A": np.asarray(ctrl.A).reshape(n, n).tolist(), "B": np.asarray(ctrl.B).tolist(),
            "C": np.asarray(ctrl.C).tolist(), "D": np.asarray(ctrl.D).tolist()}


def strategies(system: System, names: PlantNames = NAMES,
               observer_hz: float = 30.0) -> tuple[list[Strategy], list]:
    """The compared strategies, designed on the plant at mid-stroke (LMI: over the stroke and
    ±30 % load). Returns (strategies, design cases)."""
    dae = system.flatten()
    pos = stroke_positions(dae, 5)
    mid = plant_cases(dae, [pos[2]], names=names)[0]
    M = dae.parameter_value(f"{names.actuator}.M")
    A = dae.parameter_value(f"{names.actuator}.area_1")
    b = dae.parameter_value(f"{names.actuator}.b")
    g_v = velocity_gain(mid, names)
    kc = critical_gain(mid, names)
    w0 = 2 * np.pi * 2.0
    obs = velocity_observer(M, A, b, 2 * np.pi * observer_hz)
    F, G = design_model(mid, names)
    design = plant_cases(dae, pos, masses=[0.7 * M, 1.3 * M], names=names)
    k_lmi = lmi_gains([design_model(c, names) for c in design])
    out = [
        position_servo(1.0 / 0.05, 0.2 * kc),
        with_estimated_velocity(state_feedback(lqr_gains(F, G), g_v, "lqr"), obs),
        with_estimated_velocity(state_feedback(k_lmi, g_v, "lmi"), obs),
        cascade(proportional(0.4 * kc), M, A, g_v, w0 ** 2, 1.4 * w0, feedforward=False),
        cascade(proportional(0.4 * kc), M, A, g_v, w0 ** 2, 1.4 * w0, feedforward=True),
        cascade(proportional(0.4 * kc), M, A, g_v, w0 ** 2, 1.4 * w0, feedforward=False,
                positive_velocity=True),
    ]
    return out, design


def compare(system: System, names: PlantNames = NAMES, n_positions: int = 5,
            references: Sequence | None = None, simulate: bool = True) -> dict:
    """Every strategy analysed at ``n_positions`` across the stroke, tracking from mid-stroke."""
    dae = system.flatten()
    cases = plant_cases(dae, stroke_positions(dae, n_positions), names=names)
    mid = cases[len(cases) // 2]
    refs = references or [Sine(0.1, 0.05), Sine(1.0, 0.05), Sine(10.0, 0.002),
                          MinimumJerkStep(0.1, 0.3)]
    strats, _ = strategies(system, names)
    rows = []
    for st in strats:
        per = [{"x": c.x, **analyse(st, c, names=names)} for c in cases]
        row = {"name": st.name, "description": st.description,
               "controller": controller_json(st.ctrl, st.inputs),
               "positions": per}
        if simulate:
            trk = []
            for r in refs:
                dur = (r.settle() + 1.0 / r.f_hz) if isinstance(r, Sine) else 1.0
                t = np.linspace(0.0, dur, 1501)
                try:
                    out = track(system, st, mid, r, t, names)
                    trk.append({k: v for k, v in out.items() if k != "result"})
                except Exception as err:  # an unstable loop may stop the integrator
                    trk.append({"reference": r.label, "error": str(err).splitlines()[0][:160]})
            row["tracking"] = trk
        rows.append(row)
    return {"model": dae.name, "positions": [c.x for c in cases], "strategies": rows}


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
