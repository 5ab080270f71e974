"""The fields of ``campaign.toml`` read and checked in SI (``../shared/DATA_FORMAT.md``).

Each reader converts once, with :func:`hydrodesign.units.to_si`, and refuses a bad field with an
:class:`~hydrodesign.errors.InputError` naming it (``where``): a unit that does not convert, a
bare number for a dimensional ``[rig]`` fact, a ``[rig]`` quantity of the wrong sign
(:data:`~.campaign_format.RIG_SIGNS`), a text choice not among the format's, and the segments,
controller and steps of a run that do not fit it (segments outside the run or overlapping, a
segment amplitude that is not positive, fewer than two whole periods in a segment's measured
part, a step outside the run).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..errors import InputError
from ..units import to_si
from .campaign_format import CONTROLLER_KINDS, RIG_SIGNS, RIG_UNITS, SIGNAL_UNITS
from .data import Controller, Segment, Step


def quantity(value: Any, unit: str, where: str, bare_in_unit: bool = False) -> float:
    """``value`` in SI ``unit``; with ``bare_in_unit`` a bare number is taken in ``unit``."""
    if bare_in_unit and isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise InputError(f"{where}: {value} is not a finite number")
        return float(value)
    return to_si(value, unit, where)


def text(table: Mapping[str, Any], key: str, where: str, default: str | None = None) -> str:
    value = table.get(key, default)
    if value is None:
        raise InputError(f"{where}.{key}: missing")
    if not isinstance(value, str):
        raise InputError(f"{where}.{key}: expected text, got {value!r}")
    return value


def choice(value: str, choices: tuple[str, ...], where: str) -> str:
    if value not in choices:
        raise InputError(f"{where}: {value!r} is not one of {', '.join(choices)}")
    return value


def flatten(table: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(flatten(value, f"{name}."))
        else:
            out[name] = value
    return out


def rig_quantity(key: str, value: Any, where: str) -> float:
    """A ``[rig]`` quantity in SI, with the sign :data:`RIG_SIGNS` gives it."""
    si = to_si(value, RIG_UNITS[key], where)  # type: ignore[arg-type]
    sign = RIG_SIGNS.get(key)
    if (sign == ">0" and not si > 0.0) or (sign == ">=0" and not si >= 0.0):
        what = "positive" if sign == ">0" else "zero or positive"
        raise InputError(f"{where}: {value!r} must be {what}")
    return si


def _check_pint_unit(unit: str, where: str) -> None:
    to_si(f"1 {unit}" if unit not in ("", "1") else 1.0, unit if unit else "1", where)


def signal_scale(name: str, unit: str, where: str) -> tuple[str, float]:
    """(SI unit, factor to SI) of a ``[signals]`` entry."""
    if not isinstance(unit, str):
        raise InputError(f"{where}: expected a unit as text, got {unit!r}")
    expected = SIGNAL_UNITS.get(name)
    if expected is None:
        try:
            _check_pint_unit(unit, where)
        except ValueError as err:
            raise InputError(f"{where}: {unit!r} is not a unit ({err})") from None
        return unit, 1.0
    if unit.strip() in ("", "1"):
        if expected == "1":
            return "1", 1.0
        raise InputError(f"{where}: {unit!r} is dimensionless but {name} is in {expected}")
    return expected, to_si(f"1 {unit}", expected, where)

def segments(raw: Any, run_amplitude: float | None, input_unit: str, sample_rate: float,
              t: np.ndarray, where: str, shown: str) -> list[Segment]:
    if not isinstance(raw, list):
        raise InputError(f"{where}.segments: expected a list of tables")
    dt = 1.0 / sample_rate
    segs: list[Segment] = []
    for i, s in enumerate(raw):
        w = f"{where}.segments[{i}]"
        if not isinstance(s, dict):
            raise InputError(f"{w}: expected a table {{ frequency = ..., t_start = ... }}")
        for key in ("frequency", "t_start", "t_measure", "t_end"):
            if key not in s:
                raise InputError(f"{w}.{key}: missing")
        f = quantity(s["frequency"], "Hz", f"{w}.frequency", bare_in_unit=True)
        if f <= 0.0:
            raise InputError(f"{w}.frequency: {f} Hz must be positive")
        if "amplitude" in s:
            amp = quantity(s["amplitude"], input_unit, f"{w}.amplitude", bare_in_unit=True)
        elif run_amplitude is not None:
            amp = run_amplitude
        else:
            raise InputError(f"{w}.amplitude: missing, and the run gives no amplitude")
        if not amp > 0.0:
            raise InputError(f"{w}.amplitude: {amp:g} must be positive (a sine of amplitude "
                             f"zero has no response to describe)")
        t0, tm, t1 = (quantity(s[k], "s", f"{w}.{k}", bare_in_unit=True)
                      for k in ("t_start", "t_measure", "t_end"))
        if not t0 <= tm < t1:
            raise InputError(f"{w}: expected t_start <= t_measure < t_end, got {t0}, {tm}, {t1}")
        # t_end may lie up to two samples past the last one: segment times are written
        # rounded (6 digits) and [t_measure, t_end) ends one sample before t_end
        if t0 < t[0] - 0.5 * dt or t1 > t[-1] + 2.0 * dt + 1e-9:
            raise InputError(f"{w}: [{t0}, {t1}) s is outside the run {shown} "
                             f"([{t[0]}, {t[-1] + dt}) s)")
        periods = (t1 - tm) * f
        if periods < 2.0 - 1e-9:
            raise InputError(f"{w}: the measured part [{tm}, {t1}) s holds {periods:.3g} periods "
                             f"of {f} Hz; at least two are needed")
        segs.append(Segment(frequency=f, amplitude=amp, t_start=t0, t_measure=tm, t_end=t1))
    order = sorted(range(len(segs)), key=lambda k: segs[k].t_start)
    for a, b in zip(order, order[1:], strict=False):
        if segs[b].t_start < segs[a].t_end - 0.5 * dt:
            raise InputError(f"{where}.segments[{b}]: starts at {segs[b].t_start} s, inside "
                             f"segments[{a}] [{segs[a].t_start}, {segs[a].t_end}) s (overlap)")
    return segs


def controller(raw: Any, input_unit: str, where: str) -> Controller:
    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected a table {{ kind = \"p-position\", kp = ..., "
                         f"x_ref = ... }}")
    kind = choice(text(raw, "kind", where), CONTROLLER_KINDS, f"{where}.kind")
    for key in ("kp", "x_ref"):
        if key not in raw:
            raise InputError(f"{where}.{key}: missing")
    kp_unit = "1/m" if input_unit in ("", "1") else f"({input_unit})/m"
    return Controller(kind=kind, kp=to_si(raw["kp"], kp_unit, f"{where}.kp"),
                      x_ref=to_si(raw["x_ref"], "m", f"{where}.x_ref"))


def steps(raw: Any, t: np.ndarray, where: str) -> list[Step]:
    if not isinstance(raw, list):
        raise InputError(f"{where}: expected a list of tables {{ t = ..., x_ref = ... }}")
    steps = []
    for i, s in enumerate(raw):
        w = f"{where}[{i}]"
        if not isinstance(s, dict) or "t" not in s or "x_ref" not in s:
            raise InputError(f"{w}: expected a table {{ t = ..., x_ref = ... }}")
        ts = quantity(s["t"], "s", f"{w}.t", bare_in_unit=True)
        if not t[0] <= ts <= t[-1]:
            raise InputError(f"{w}.t: {ts} s is outside the run ([{t[0]}, {t[-1]}] s)")
        steps.append(Step(t=ts, x_ref=to_si(s["x_ref"], "m", f"{w}.x_ref")))
    return steps
