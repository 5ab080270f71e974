"""Units at the edges: datasheet units in, SI floats out (one pint registry for hydrodesign).

Internal values are SI everywhere (STYLE.md). Model files, CLI arguments and campaign files give
quantities as text with a unit — ``"12 mm"``, ``"200 bar"``, ``"150 L/min"``, ``"32 cSt"``,
``"1.4 GPa"``, ``"5 %"`` — and :func:`to_si` converts them once, against the SI unit the
quantity is declared with (a :class:`~hydrodesign.core.Parameter`'s ``unit``, a state's unit).

Rules (what :func:`to_si` accepts):

- text ``"<number> <unit>"`` whose unit has the dimension of the expected unit; the space is
  optional (``"0.5m"``), pint syntax for compound units (``"m^3/s"``, ``"N/(m/s)"``, ``"1/m"``);
  litre is ``L`` or ``l``, ``L/min``, ``cSt``, ``bar``, ``%`` and ``1`` (dimensionless) work;
- a bare number (TOML number or text such as ``"0.7"``) **only** for a dimensionless quantity
  (expected unit ``"1"``, ``"%"`` or ``"rad"``; an angle given bare is in radians). For a
  dimensional quantity a bare number is refused with a message suggesting the unit: it is the
  classic datasheet error (mm taken as m, bar as Pa), and SI-by-default would hide it;
- refused: a unit of the wrong dimension, an unknown unit, text without a leading number,
  NaN and ±inf, booleans, and a frequency whose angle content differs from the declared unit
  (``"100 rad/s"`` for a quantity in Hz: pint takes a radian as 1 and would give 100 Hz).

Every refusal is an :class:`~hydrodesign.errors.InputError` whose one-line message starts with
``where`` (file and field, e.g. ``models/x.toml: components.actuator.parameters.stroke``).
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

import pint

from .errors import InputError

#: The one unit registry of hydrodesign. pint's defaults already know ``L``/``l`` (litre),
#: ``bar``, ``cSt`` (centistokes), ``%`` (percent), ``Hz`` and the SI prefixes.
ureg = pint.UnitRegistry(autoconvert_offset_to_baseunit=True)
Q_ = ureg.Quantity

_NUMBER = re.compile(r"^\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)\s*(.*?)\s*$")


@lru_cache(maxsize=512)
def _unit(expected_unit: str) -> pint.Quantity:
    """The expected (SI) unit as a pint quantity; a component declaring a unit pint does not
    know is a programming error, so this raises ``ValueError`` (not InputError)."""
    try:
        unit = Q_(expected_unit) if expected_unit not in ("", "1") else Q_(1.0)
    except (pint.errors.UndefinedUnitError, pint.errors.DefinitionSyntaxError, AttributeError,
            ValueError, TypeError, AssertionError) as err:
        raise ValueError(f"declared unit {expected_unit!r} is not a pint unit: {err}") from None
    if not isinstance(unit, pint.Quantity) or unit.magnitude != 1:
        raise ValueError(f"declared unit {expected_unit!r} is not a unit (has a magnitude)")
    return unit


def is_dimensionless(expected_unit: str) -> bool:
    """Whether a quantity declared with ``expected_unit`` is dimensionless (``1``, ``%``, rad)."""
    return _unit(expected_unit).dimensionless


def check_unit(expected_unit: str) -> None:
    """Raise ``ValueError`` if ``expected_unit`` (a declaration in code) is not a pint unit."""
    _unit(expected_unit)


def _radians(quantity: pint.Quantity) -> float:
    """The power of radian in ``quantity``'s base units (degree, revolution, rpm count too)."""
    return float(dict(quantity.to_base_units().unit_items()).get("radian", 0.0))


def _finite(value: float, where: str) -> float:
    if not math.isfinite(value):
        raise InputError(f"{where}: {value} is not a finite number")
    return float(value)


def to_si(value: str | float | int, expected_unit: str, where: str) -> float:
    """Convert ``value`` (text with a unit, or a bare number for dimensionless quantities) to a
    float in the SI unit ``expected_unit``; refuse anything else with an
    :class:`~hydrodesign.errors.InputError` naming ``where`` (see the module docstring)."""
    target = _unit(expected_unit)
    shown = expected_unit or "1"
    if isinstance(value, bool) or not isinstance(value, (str, int, float)):
        raise InputError(f"{where}: expected a number with a unit in {shown}, "
                         f"got {type(value).__name__} {value!r}")
    if isinstance(value, (int, float)):
        _finite(float(value), where)
        if target.dimensionless:  # taken as given in the declared unit (1, rad)
            return float(value)
        raise InputError(f"{where}: bare number {value!r} has no unit; write it with its unit, "
                         f"e.g. \"{value} {shown}\"")
    text = value.strip().strip("\"'").strip()
    match = _NUMBER.match(text)
    if not match:
        example = "a number" if target.dimensionless else f"e.g. \"1.5 {shown}\""
        raise InputError(f"{where}: {value!r} is not a number with a unit (expected {example})")
    number = _finite(float(match.group(1)), where)
    unit_text = match.group(2)
    if not unit_text:
        if target.dimensionless:
            return number
        raise InputError(f"{where}: bare number {text!r} has no unit; write it with its unit, "
                         f"e.g. \"{text} {shown}\"")
    try:
        unit = Q_(unit_text)
    except pint.errors.UndefinedUnitError as err:
        raise InputError(f"{where}: unknown unit in {value!r} ({err}); expected a unit of "
                         f"{shown}") from None
    except Exception as err:  # noqa: BLE001 - pint raises many kinds on malformed text
        raise InputError(f"{where}: cannot read the unit {unit_text!r} in {value!r} "
                         f"({type(err).__name__}); expected a unit of {shown}") from None
    if not isinstance(unit, pint.Quantity):  # e.g. "2 * 3": pint returns a plain number
        unit = Q_(float(unit))
    quantity = number * unit
    if _radians(quantity) != _radians(target) and "[time]" in str(target.dimensionality):
        raise InputError(f"{where}: {value!r} mixes angle and frequency units: pint takes a "
                         f"radian as 1, so rad/s and Hz would be confused (1 Hz = 2π rad/s); "
                         f"give it in {shown}")
    try:
        si = quantity.to(target.units).magnitude
    except pint.errors.DimensionalityError:
        raise InputError(f"{where}: {value!r} has dimension {quantity.dimensionality} but a "
                         f"unit of {shown} ({target.dimensionality}) is expected") from None
    return _finite(float(si), where)


def format_quantity(value: float, unit: str) -> str:
    """``value`` in SI ``unit`` as text that :func:`to_si` reads back (``"0.012 m"``)."""
    return f"{value:.6g}" if unit in ("", "1") else f"{value:.6g} {unit}"
