"""The ΔP loop on plants with line dynamics: a loop designed without them against one
designed with them (issue 35; study ``dp_loop_lines``, the report's line-loop section).

The default model's two lines (``[lines]``: 1.6 m to chamber 1, 0.4 m to chamber 2, 12 mm
bore) are scaled together, L the length of line 1 (line 2 = L/4). At each L two plant sets
(:data:`POSITIONS` piston positions × valve bandwidth :data:`VALVE_SCALES`,
:func:`~hydrodesign.control.plant.plant_cases`): the lines as dead volume (``volume``) and as
``modal:N`` (PHYSICS.md §4) with N the line modes (2k − 1)c/(4L) below :data:`F_LINES` (at
least 2; one more than the study ``line_modes_needed`` finds enough for 1 dB and 5° against the
exact line up to 1 kHz). The robust ΔP loop (:func:`~hydrodesign.control.dp_loop.robust_dp_loop`,
as ``control dp-loop``) is designed on each set and both are closed on the set with lines:
stability from the eigenvalues of the exact closed-loop A, the modulus margin
min_ω |1 + L(jω)| = 1/‖S‖∞ on 0.05 Hz … 5 kHz (worst plant).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

#: the highest frequency the modal lines must represent [Hz]
F_LINES = 1000.0
VALVE_SCALES = (0.8, 1.2)
POSITIONS = 3


def line_setup():
    """(model info, the default lines)."""
    from ..modelfile import load_model

    _, info = load_model(None)
    return info, list(info.lines)


def quarter_wave_hz(line, length: float) -> float:
    """First resonance c/(4L) of a line closed at the chamber end, c = √(E/ρ) [Hz]."""
    return math.sqrt(line.E / line.rho) / (4.0 * length)


def modes_for(line, length: float) -> int:
    """N: the line modes (2k − 1)c/(4L) below :data:`F_LINES`, at least 2 (module doc)."""
    f1 = quarter_wave_hz(line, length)
    return max(2, sum(1 for k in range(1, 200) if (2 * k - 1) * f1 < F_LINES))


def plants(length: float, representation: str):
    """The plant set at line-1 length ``length`` with the lines as ``representation``."""
    from ..lines import insert_lines
    from .plant import plant_cases, stroke_positions

    info, lines = line_setup()
    scaled = [replace(ln, length=length * ln.length / lines[0].length) for ln in lines]
    dae = insert_lines(info.base, scaled, representation).flatten()
    return plant_cases(dae, stroke_positions(dae, POSITIONS), valve_scales=VALVE_SCALES)


def closed_on(design, cases) -> tuple[bool, float]:
    """(every loop stable, worst modulus margin min_ω |1 + L|) of ``design`` on ``cases``."""
    import casadi as ca

    from .dp_loop import loop_stable, plant_frfs
    from .loops import freq_grid

    w = freq_grid(0.05, 5000.0, 1500)
    cr, ci = design.structure.frf(design.params, ca.DM(w))
    c_w = np.array(cr).ravel() + 1j * np.array(ci).ravel()
    margin = min(float(np.abs(1.0 + c_w * p).min()) for p in plant_frfs(cases, w))
    return all(loop_stable(c, design.controller) for c in cases), margin


def designs_at(length: float):
    """(volume-designed loop, line-aware loop, the volume plants, the plants with lines) at
    line-1 length ``length`` [m]."""
    from .dp_loop import robust_dp_loop

    _, lines = line_setup()
    with_lines = plants(length, f"modal:{modes_for(lines[0], length)}")
    volume = plants(length, "volume")
    return robust_dp_loop(volume), robust_dp_loop(with_lines), volume, with_lines


def row_of(length: float, volume_design, line_design, with_lines) -> dict:
    """The figures of both designs closed on the plants with lines (module docstring)."""
    _, lines = line_setup()
    v_stable, v_margin = closed_on(volume_design, with_lines)
    l_stable, l_margin = closed_on(line_design, with_lines)
    return {"length_m": length, "modes": modes_for(lines[0], length),
            "f_line_hz": quarter_wave_hz(lines[0], length),
            "volume_bw_hz": volume_design.bandwidth_hz, "volume_stable": v_stable,
            "volume_margin": v_margin, "lines_bw_hz": line_design.bandwidth_hz,
            "lines_stable": l_stable, "lines_margin": l_margin}


def length_point(point: dict) -> dict:
    """One line-1 length ``point["length"]`` [m]: both designs closed on the plants with
    lines (module docstring; a sweep point of the study)."""
    length = float(point["length"])
    volume_design, line_design, _, with_lines = designs_at(length)
    return row_of(length, volume_design, line_design, with_lines)
