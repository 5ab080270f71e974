"""Cushion design files (TOML with units): write and read a PIH or CDH geometry.

```toml
[cushion]
type = "pih"            # or "cdh"
end = 2
length = "200 mm"
bore = "30 mm"                                # PIH
peg_diameters = ["29.3 mm", ...]              # PIH, at equally spaced knots over the length
hole_positions = ["12 mm", ...]               # CDH, centres along the penetration
hole_diameters = ["6 mm", ...]                # CDH
throttle_area = "0.5 mm^2"                    # CDH
port_diameter = "20 mm"                       # CDH main port, covered just before the holes
```
Values are parsed with :func:`hydrodesign.units.to_si`; bad input raises InputError naming the
file and field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from hydrodesign.components.cushion import HoleGeometry, PegGeometry
from hydrodesign.errors import InputError
from hydrodesign.io import atomic_write
from hydrodesign.units import to_si


def write_design(path: str | Path, geometry: PegGeometry | HoleGeometry, end: int) -> None:
    lines = ["# hydrodesign cushion design (PHYSICS.md §7)", "[cushion]",
             f'type = "{geometry.kind}"', f"end = {end}",
             f'length = "{geometry.length * 1e3:.6g} mm"']

    def mm_list(values) -> str:
        return "[" + ", ".join(f'"{v * 1e3:.6g} mm"' for v in values) + "]"

    if isinstance(geometry, PegGeometry):
        lines += [f'bore = "{geometry.bore * 1e3:.6g} mm"',
                  f"peg_diameters = {mm_list(geometry.diameters)}",
                  f'chamfer = "{geometry.chamfer * 1e3:.6g} mm"',
                  f'land = "{geometry.land * 1e3:.6g} mm"',
                  f"eccentricity = {geometry.eccentricity:.6g}"]
    else:
        lines += [f"hole_positions = {mm_list(geometry.positions)}",
                  f"hole_diameters = {mm_list(geometry.diameters)}",
                  f'throttle_area = "{geometry.throttle * 1e6:.6g} mm^2"',
                  f'port_diameter = "{geometry.port * 1e3:.6g} mm"']
    with atomic_write(path) as fh:
        fh.write("\n".join(lines) + "\n")


def read_design(path: str | Path) -> tuple[PegGeometry | HoleGeometry, int]:
    """(geometry, end) from a design file."""
    where = str(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{where}: design file not found") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as err:
        raise InputError(f"{where}: cannot read the design file ({err})") from None
    c = data.get("cushion")
    if not isinstance(c, dict):
        raise InputError(f"{where}: no [cushion] table")

    def get(key: str, unit: str):
        if key not in c:
            raise InputError(f"{where}: [cushion] {key} missing")
        return to_si(c[key], unit, f"{where}: [cushion] {key}")

    def get_list(key: str, unit: str) -> tuple[float, ...]:
        raw = c.get(key)
        if not isinstance(raw, list) or not raw:
            raise InputError(f"{where}: [cushion] {key} must be a non-empty list")
        return tuple(to_si(v, unit, f"{where}: [cushion] {key}[{k}]")
                     for k, v in enumerate(raw))

    kind = c.get("type")
    end = c.get("end", 2)
    if end not in (1, 2):
        raise InputError(f"{where}: [cushion] end must be 1 or 2, got {end!r}")
    length = get("length", "m")
    if kind == "pih":
        d = get_list("peg_diameters", "m")
        bore = get("bore", "m")
        if any(b < a for a, b in zip(d, d[1:], strict=False)) or max(d) >= bore:
            raise InputError(f"{where}: [cushion] peg_diameters must rise and stay below the "
                             f"bore")
        g = PegGeometry(length, bore, d,
                        chamfer=get("chamfer", "m") if "chamfer" in c else 5e-3,
                        land=get("land", "m") if "land" in c else 5e-3,
                        eccentricity=float(c.get("eccentricity", 0.0)))
        return g, end
    if kind == "cdh":
        y, d = get_list("hole_positions", "m"), get_list("hole_diameters", "m")
        if len(y) != len(d):
            raise InputError(f"{where}: [cushion] hole_positions and hole_diameters differ "
                             f"in length")
        port = get("port_diameter", "m") if "port_diameter" in c else 0.02
        return HoleGeometry(length, y, d, get("throttle_area", "m^2"), port), end
    raise InputError(f"{where}: [cushion] type must be \"pih\" or \"cdh\", got {kind!r}")
