"""What the campaign format defines (``../shared/DATA_FORMAT.md``, format v1): its name, the
SI units, choices and signs of the ``[rig]`` facts, the SI units of the signals whose meaning it
fixes, the keys of a run, and the caps on a campaign's size. Read by :mod:`.campaign`, written
by :mod:`.campaign_write`.
"""

from __future__ import annotations

FORMAT = "hydrodesign-campaign/1"
CAMPAIGN_FILE = "campaign.toml"

#: SI unit of every ``[rig]`` fact that is a quantity (DATA_FORMAT.md); ``None``: a text choice.
RIG_UNITS: dict[str, str | None] = {
    "fluid.density": "kg/m^3",
    "fluid.bulk_modulus": "Pa",
    "fluid.kinematic_viscosity": "m^2/s",
    "supply.pressure": "Pa",
    "supply.return_pressure": "Pa",
    "valve.kind": None,
    "valve.rated_flow": "m^3/s",
    "valve.rated_pressure_drop": "Pa",
    "valve.phase_90_frequency": "Hz",
    "valve.spool_stroke": "m",
    "valve.internal_leakage": "m^3/s",
    "actuator.kind": None,
    "actuator.area_1": "m^2",
    "actuator.area_2": "m^2",
    "actuator.stroke": "m",
    "actuator.dead_volume_1": "m^3",
    "actuator.dead_volume_2": "m^3",
    "actuator.bearing_leakage": "m^3/(s*Pa)",
    "actuator.viscous_friction": "N*s/m",
    "line_1.length": "m",
    "line_1.inner_diameter": "m",
    "line_2.length": "m",
    "line_2.inner_diameter": "m",
    "load.mass": "kg",
    "load.gravity_force": "N",
}

#: The text choices of ``[rig]``.
RIG_CHOICES: dict[str, tuple[str, ...]] = {
    "valve.kind": ("two-stage", "three-stage"),
    "actuator.kind": ("double-concentric", "double-rod", "single-rod"),
}

#: The sign each ``[rig]`` quantity must have: ``">0"`` for masses, areas, lengths, pressures,
#: moduli, rates and flows; ``">=0"`` for what may be absent (dead volume, leakage, friction, a
#: return pressure of 0 Pa gauge). ``load.gravity_force`` has either sign. Checked in the reader,
#: naming the fact, so that a model built from the facts never sees a wrong sign.
RIG_SIGNS: dict[str, str] = {
    "fluid.density": ">0", "fluid.bulk_modulus": ">0", "fluid.kinematic_viscosity": ">0",
    "supply.pressure": ">0", "supply.return_pressure": ">=0",
    "valve.rated_flow": ">0", "valve.rated_pressure_drop": ">0",
    "valve.phase_90_frequency": ">0", "valve.spool_stroke": ">0",
    "valve.internal_leakage": ">0",
    "actuator.area_1": ">0", "actuator.area_2": ">0", "actuator.stroke": ">0",
    "actuator.dead_volume_1": ">=0", "actuator.dead_volume_2": ">=0",
    "actuator.bearing_leakage": ">=0", "actuator.viscous_friction": ">=0",
    "line_1.length": ">0", "line_1.inner_diameter": ">0",
    "line_2.length": ">0", "line_2.inner_diameter": ">0",
    "load.mass": ">0",
}

#: The longest run, s, that bounds a run file's unpacked size together with the sample rate
#: and the columns of ``[signals]`` (a ``.csv.gz`` can unpack to a thousand times its size).
MAX_RUN_SECONDS = 3600.0
#: Characters per cell the bound allows: a float's shortest round-trip text has at most 24
#: (``-1.2345678901234567e-300``), then the comma, and one more for a CR of CRLF line ends.
MAX_CELL_CHARS = 26
#: The cap, in characters (bytes of ASCII), on any run file's unpacked size.
MAX_RUN_CHARS = 256 * 2**20
#: The cap on the size of ``campaign.toml``.
MAX_TOML_BYTES = 16 * 2**20

#: SI unit of the signals whose meaning the format fixes (their columns are scaled to it).
SIGNAL_UNITS: dict[str, str] = {
    "t": "s", "r": "1", "u": "1", "x_m": "1", "p_1": "Pa", "p_2": "Pa", "dp": "Pa",
    "p_s": "Pa", "p_t": "Pa", "x_p": "m", "v_p": "m/s", "a_p": "m/s^2", "F": "N",
}

SETUPS = ("valve", "actuator")
EXCITATIONS = ("stepped-sine", "step", "multisine", "free")
CONTROLLER_KINDS = ("p-position",)
RUN_REQUIRED = ("file", "setup", "input", "outputs")
RUN_KEYS = (*RUN_REQUIRED, "excitation", "amplitude", "offset", "piston_position", "controller",
            "segments", "steps")
SEGMENT_KEYS = ("frequency", "amplitude", "t_start", "t_measure", "t_end")
