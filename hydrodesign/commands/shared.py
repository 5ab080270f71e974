"""What the commands share: argument types, loading the model with ``--lines``, the trim
problem of ``--at``/``--free``, names checked against the model, a progress bar, writing.

Every command module in this package uses these; none of them parses or prints for the
library.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import InputError
from ..io import atomic_path
from ..progress import Progress  # noqa: F401 - the commands' progress, one helper
from ..units import format_quantity, to_si


def count(lo: int, hi: int) -> Callable[[str], int]:
    """An argparse ``type``: a whole number from ``lo`` to ``hi`` (the bound is in the
    one-line refusal), so that no count the user gives makes the work unbounded."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
        if not lo <= value <= hi:
            raise argparse.ArgumentTypeError(f"{value} is outside {lo}..{hi}")
        return value
    return parse


def finite(text: str) -> float:
    """An argparse ``type``: a finite number (``float`` alone reads NaN and ±inf)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not np.isfinite(value):
        raise argparse.ArgumentTypeError(f"{text} is not a finite number")
    return value



def load(args: argparse.Namespace):
    """The model of ``args.model``, with ``--lines`` (if the command has it) applied."""
    from ..modelfile import load_model

    system, info = load_model(args.model)
    spec = getattr(args, "lines", None)
    if spec is not None:
        from ..lines import parse_representation

        rep = parse_representation(spec, "--lines")
        if not rep.time_domain:
            raise InputError(f"--lines {spec}: the exact line model is frequency-domain only; "
                             f"use it with `hydrodesign bode`, or give modal:N, lumped:N or "
                             f"volume")
        if not info.lines:
            raise InputError(f"--lines {spec}: {info.path} states no [lines] to represent")
        system, info = load_model(args.model, lines=spec)
    return system, info, info.dae


def parse_at(dae, items: Sequence[str], option: str = "--at") -> dict[str, Any]:
    raw: dict[str, str] = {}
    for item in items:
        name, eq, value = item.partition("=")
        name = name.strip()
        if not eq or not name or not value.strip():
            hint = (f" (a model file goes before {option}: `hydrodesign COMMAND MODEL "
                    f"{option} ...`)" if item.endswith(".toml") else "")
            raise InputError(f"{option} {item!r}: expected NAME=VALUE, e.g. x=0.5m{hint}")
        raw[name] = value
    return raw


def trim_problem(args: argparse.Namespace, info, dae) -> tuple[dict[str, float],
                                                                  list[str] | None]:
    """(at, free) of the trim: the model's [operating_point] overridden by ``--at``, ``--free``."""
    from ..modelfile import resolve_values

    at = dict(info.operating_point)
    given = resolve_values(dae, parse_at(dae, args.at), lambda n: f"--at {n}")
    at.update(given)
    check_in_stroke(dae, at, lambda n: f"--at {n}" if n in given else
                     f"{info.path}: [operating_point] {n}")
    free = None
    if getattr(args, "free", None) is not None:
        free = [name_of_kind(dae, n, ("input",), "--free") for n in args.free]
    return at, free


def check_in_stroke(dae, at: dict[str, float], where: Callable[[str], str]) -> None:
    """Refuse, before any solve, a piston position ``C.x`` fixed outside the stroke
    [0, ``C.stroke``] of its component (PHYSICS.md §3: x runs from 0 to the stroke); the
    stroke is the one of ``at`` where the trim overrides it."""
    for cname, comp in dae.describe()["components"].items():
        stroke = comp["parameters"].get("stroke")
        name = f"{cname}.x"
        if stroke is None or name not in at or stroke["unit"] != "m":
            continue
        s = at.get(f"{cname}.stroke", stroke["value"])
        if not 0.0 <= at[name] <= s:
            raise InputError(f"{where(name)}: {format_quantity(at[name], 'm')} is outside the "
                             f"stroke of {cname}, 0 to {format_quantity(s, 'm')}")


def operating_point(args: argparse.Namespace, info, dae, progress: Progress | None = None):
    """Trim at the model's [operating_point] overridden by ``--at``."""
    from ..core.trim import trim

    at, free = trim_problem(args, info, dae)
    op = trim(dae, at=at, free=free)
    if progress:
        progress.step("trimmed")
    return op


def name_of_kind(dae, name: str, kinds: Sequence[str] | None, option: str) -> str:
    """The qualified name of ``name``; InputError naming ``option`` if unknown or wrong kind."""
    from ..core import ModelError

    try:
        kind, _ = dae.kind_of(name)
    except ModelError:
        raise InputError(f"{option} {name}: no such variable in {dae.name}; see "
                         f"`hydrodesign info`") from None
    if kinds is not None and kind not in kinds:
        raise InputError(f"{option} {name}: is a {kind}, not an {' or '.join(kinds)} of "
                         f"{dae.name}")
    return dae.canonical(name)


def cli_quantity(text: str, unit: str, option: str) -> float:
    """A CLI value in a fixed unit: text with a unit, or a bare number taken in ``unit``;
    NaN and ±inf are refused (``float`` reads them)."""
    try:
        value = float(text)
    except ValueError:
        return to_si(text, unit, option)
    if not np.isfinite(value):
        raise InputError(f"{option}: {text.strip()} is not a finite number")
    return value


def wrote(path: str | None) -> None:
    """Say that ``path`` was written (nothing for None)."""
    if path:
        print(f"wrote {path}")



def save_png(make_figure: Callable[[], Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = make_figure()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=150, bbox_inches="tight")
    finally:
        plt.close(fig)
    wrote(path)
