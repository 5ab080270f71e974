"""``hydrodesign platform [MODEL]``: design figures of a motion platform model
(``hydrodesign/platform``; a model file with a ``[platform]`` table).

Prints the workspace (one-DOF excursions from the neutral pose with the leg at its stroke end,
and the share available in every combination), the hydraulic natural frequencies at the pose of
the model's ``[operating_point]`` (``--at`` overrides it) with the dominant DOF of each mode,
the lowest over the workspace (``--samples`` reachable poses and the DOF extremes, refined)
with its pose, and the leg demands of the standard cue set
(:func:`~hydrodesign.platform.requirements.standard_cues`: worst force and speed). ``--json
FILE`` writes the same, SI.
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from hydrodesign.errors import InputError
from hydrodesign.io import atomic_write


def register(subparsers, parents) -> None:
    p = subparsers.add_parser("platform", parents=[parents["common"], parents["model"],
                                                   parents["at"]],
                              help="workspace, hydraulic natural frequencies and leg demands "
                                   "of a motion platform model")
    p.add_argument("--samples", type=int, default=200, metavar="N",
                   help="reachable poses sampled for the lowest natural frequency "
                        "(default 200)")
    p.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    p.set_defaults(func=cmd_platform)


def cmd_platform(args: argparse.Namespace) -> int:
    from hydrodesign.platform import workspace as ws
    from hydrodesign.platform.frequencies import DOF, HydraulicModes, lowest_over
    from hydrodesign.platform.kinematics import POSE, neutral_pose
    from hydrodesign.platform.motion_system import platform_legs
    from hydrodesign.platform.requirements import cue_demand, standard_cues

    from .shared import load, trim_problem, wrote

    if args.samples < 1:
        raise InputError(f"--samples {args.samples}: must be at least 1")
    system, info, dae = load(args)
    try:
        name, legs = platform_legs(system)
    except ValueError as err:
        raise InputError(f"{info.path}: not a motion platform model ({err})") from None
    platform = system.components[name]
    geo = platform.geometry
    at, _ = trim_problem(args, info, dae)
    q0 = neutral_pose(geo)
    pose = np.array([at.get(f"{name}.{n}", v) for n, v in zip(POSE, q0, strict=True)])
    if ws.margin(geo, pose) < 0:
        raise InputError(f"pose {np.round(pose, 4).tolist()}: a leg is beyond its stroke "
                         f"(margin {ws.margin(geo, pose) * 1e3:.1f} mm)")

    ranges = ws.dof_ranges(geo)
    lam = ws.combined_scale(geo, ranges, samples=500, tol=1e-4)
    print(f"workspace of {info.name} (from the neutral pose, one DOF at a time):")
    for r in ranges:
        rot = r.dof in ("roll", "pitch", "yaw")
        k, unit = (180 / math.pi, "deg") if rot else (1.0, "m")
        print(f"  {r.dof:6s} {r.lower * k:+8.3f} … {r.upper * k:+8.3f} {unit}   "
              f"(legs {r.leg_lower}, {r.leg_upper} at their stroke ends)")
    print(f"  combined: {lam:.1%} of every excursion in any combination")

    modes = HydraulicModes(platform, [system.components[leg] for leg in legs])
    here = modes.at(pose)
    print(f"hydraulic natural frequencies at the pose {np.round(pose - q0, 4).tolist()} "
          f"(offset from neutral, m / rad):")
    print("  " + ", ".join(f"{f:.2f} Hz ({d})" for f, d in zip(here.f_hz, here.dominant,
                                                                strict=True)))
    poses = np.vstack([ws.dof_extremes(geo, ranges),
                       ws.sample_reachable(geo, ranges, args.samples)])
    low = lowest_over(modes, poses)
    print(f"  lowest over the workspace: {low.f_hz:.2f} Hz ({low.modes.dominant[0]}) at "
          f"{np.round(low.pose - q0, 4).tolist()} ({low.evaluated} poses evaluated)")

    demands = [cue_demand(platform, c) for c in standard_cues(ranges)]
    worst_F = max(demands, key=lambda d: max(abs(d.F_min), abs(d.F_max)))
    worst_v = max(demands, key=lambda d: d.v_peak)
    print(f"leg demands of the standard cue set ({len(demands)} cues): force "
          f"{worst_F.F_min / 1e3:.1f} … {worst_F.F_max / 1e3:.1f} kN ({worst_F.label}), speed "
          f"{worst_v.v_peak:.2f} m/s ({worst_v.label})")
    if args.json:
        out = {
            "model": info.name, "pose": pose.tolist(),
            "workspace": {"ranges": [{"dof": r.dof, "lower": r.lower, "upper": r.upper,
                                      "leg_lower": r.leg_lower, "leg_upper": r.leg_upper}
                                     for r in ranges], "combined_share": lam},
            "natural_frequencies_hz": dict(zip((f"mode_{i + 1}" for i in range(6)),
                                               here.f_hz.tolist(), strict=True)),
            "dominant": here.dominant,
            "lowest": {"f_hz": low.f_hz, "pose": low.pose.tolist(),
                       "dominant": low.modes.dominant[0]},
            "cues": [{"label": d.label, "x_min": d.x_min, "x_max": d.x_max,
                      "v_peak": d.v_peak, "a_peak": d.a_peak, "F_min": d.F_min,
                      "F_max": d.F_max} for d in demands],
            "dof": list(DOF),
        }
        with atomic_write(args.json) as fh:
            json.dump(out, fh, indent=2)
        wrote(args.json)
    return 0
