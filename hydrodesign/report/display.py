"""Engineering display units for the report: SI inside, converted only when typeset.

A quantity declared in an SI unit (pint syntax, as in :class:`~hydrodesign.core.Parameter`) is
shown in the unit a hydraulic engineer reads on a datasheet: bar, L/min, mm, cm³, kg, Hz, cSt,
L/(min·bar) for a laminar leakage coefficient. Each dimension has a short list of candidate units
in order of preference; the first one in whose range the value's magnitude lies is used (so a
bulk modulus of 1.4 GPa is not printed as 14 000 bar, nor a 5 µm clearance as 0.005 mm).
Unknown dimensions stay in their SI unit. The conversion uses the one pint registry of
hydrodesign (:data:`hydrodesign.units.ureg`).
"""

from __future__ import annotations

import math
from functools import lru_cache

from ..units import ureg

#: candidate display units per SI unit: (pint unit, typeset form[, lowest, highest magnitude]);
#: the first candidate in whose range the converted value lies wins (default range 0.1 … 10⁵)
_CANDIDATES: dict[str, tuple[tuple, ...]] = {
    "Pa": (("bar", "bar", 0.1, 1e4), ("GPa", "GPa"), ("Pa", "Pa")),
    "m": (("mm", "mm"), ("µm", "µm"), ("m", "m")),
    "m^2": (("mm^2", "mm²"), ("cm^2", "cm²"), ("m^2", "m²")),
    "m^3": (("L", "L"), ("cm^3", "cm³"), ("mm^3", "mm³"), ("m^3", "m³")),
    "m^3/s": (("L/min", "L/min"), ("cm^3/s", "cm³/s"), ("m^3/s", "m³/s")),
    "m^3/(Pa*s)": (("L/min/bar", "L/(min·bar)", 1e-5, 1e5), ("m^3/(Pa*s)", "m³/(s·Pa)")),
    "m^2/s": (("cSt", "cSt"), ("m^2/s", "m²/s")),
    "m/s": (("m/s", "m/s"), ("mm/s", "mm/s")),
    "m/s^2": (("m/s^2", "m/s²"),),
    "kg": (("kg", "kg"), ("g", "g"), ("t", "t")),
    "kg/m^3": (("kg/m^3", "kg/m³"),),
    "N": (("N", "N"), ("kN", "kN")),
    "N/m": (("N/mm", "N/mm"), ("kN/mm", "kN/mm"), ("N/m", "N/m")),
    "N*s/m": (("N*s/m", "N·s/m"), ("kN*s/m", "kN·s/m")),
    "N*m": (("N*m", "N·m"), ("mN*m", "mN·m")),
    "s": (("s", "s"), ("ms", "ms"), ("µs", "µs")),
    "1/s": (("1/s", "1/s"),),
    "Pa*s": (("mPa*s", "mPa·s"), ("Pa*s", "Pa·s")),
    "A": (("mA", "mA"), ("A", "A")),
    "V": (("V", "V"),),
    "rad": (("deg", "°"), ("rad", "rad")),
}


@lru_cache(maxsize=256)
def _dimension_key(si_unit: str) -> str | None:
    """The key of :data:`_CANDIDATES` whose dimensionality equals that of ``si_unit``."""
    if si_unit in ("", "1"):
        return None
    try:
        dim = ureg.Quantity(1.0, si_unit).dimensionality
    except Exception:  # noqa: BLE001 - an exotic unit string simply stays as it is
        return None
    for key in _CANDIDATES:
        if ureg.Quantity(1.0, key).dimensionality == dim:
            if key == "rad" and si_unit != "rad":
                return None  # dimensionless: do not turn ratios into degrees
            return key
    return None


@lru_cache(maxsize=1024)
def _factor(si_unit: str, target: str) -> float:
    return float(ureg.Quantity(1.0, si_unit).to(target).magnitude)


def display_unit(magnitude: float, si_unit: str) -> tuple[float, str]:
    """The engineering unit for values of about ``magnitude`` (SI): (factor SI → it, text).

    For a table column, pass the largest magnitude of the column so that every row is shown
    in the same unit. An unknown or dimensionless unit is kept (factor 1, ``"1"`` if empty).
    """
    key = _dimension_key(si_unit)
    if key is None:
        return 1.0, si_unit or "1"
    candidates = _CANDIDATES[key]
    if magnitude != 0 and math.isfinite(magnitude):
        for target, shown, *bounds in candidates:
            lo, hi = bounds if bounds else (0.1, 1e5)
            if lo <= abs(magnitude) * _factor(si_unit, target) < hi:
                return _factor(si_unit, target), shown
    target, shown, *_ = candidates[0]
    return _factor(si_unit, target), shown


def display(value: float, si_unit: str) -> tuple[float, str]:
    """``value`` (SI, in ``si_unit``) converted to an engineering unit: ``(value, unit text)``.

    The unit text is plain Unicode (``mm²``, ``L/min``); an unknown or dimensionless unit is
    returned unchanged (``"1"`` for dimensionless).
    """
    factor, shown = display_unit(value, si_unit)
    return float(value) * factor, shown


def preferred_unit(si_unit: str) -> tuple[float, str]:
    """The first-choice engineering unit of ``si_unit``: (factor SI → it, unit text); for a
    scale-free display (the magnitude of a frequency response in dB)."""
    key = _dimension_key(si_unit)
    if key is None:
        return 1.0, si_unit or "1"
    target, shown, *_ = _CANDIDATES[key][0]
    return _factor(si_unit, target), shown
