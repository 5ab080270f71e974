"""Writing a measurement campaign (``../shared/DATA_FORMAT.md``, format v1), atomically (a
temporary folder renamed into place) and exactly (floats as their shortest round-trip text,
quantities in the SI unit they are held in), so that :func:`~.campaign.read_campaign` gives
back the same numbers.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from .campaign_format import CAMPAIGN_FILE, FORMAT, RIG_UNITS
from .data import Campaign, Run

_BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE_KEY.match(k) else json.dumps(k)


def _toml(value: Any) -> str:
    """A TOML value (inline) that tomllib reads back exactly."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value} to a campaign")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} {value!r} to a campaign")


def _q(value: float, unit: str) -> str:
    """A quantity as text that :func:`to_si` reads back to the same float."""
    return repr(float(value)) if unit in ("", "1") else json.dumps(f"{float(value)!r} {unit}")


def _campaign_text(c: Campaign) -> str:
    out = [f"format = {_toml(FORMAT)}", f"name = {_toml(c.name)}",
           f"description = {_toml(c.description)}", f"sample_rate = {_q(c.sample_rate, 'Hz')}",
           "", "[rig]"]
    for key, value in c.rig.items():
        unit = RIG_UNITS.get(key)
        dotted = ".".join(_key(k) for k in key.split("."))
        out.append(f"{dotted} = {_q(value, unit) if unit else _toml(value)}")  # type: ignore[arg-type]
    out += ["", "[signals]"]
    for name, info in c.signals.items():
        out.append(f"{_key(name)} = {_toml({'unit': info.unit, 'quantity': info.quantity})}")
    for run in c.runs:
        unit = c.signals[run.input].unit if run.input in c.signals else "1"
        out += ["", "[[runs]]", f"file = {_toml(run.file)}", f"setup = {_toml(run.setup)}",
                f"excitation = {_toml(run.excitation)}", f"input = {_toml(run.input)}",
                f"outputs = {_toml(list(run.outputs))}"]
        if run.amplitude is not None:
            out.append(f"amplitude = {_q(run.amplitude, unit)}")
        out.append(f"offset = {_q(run.offset, unit)}")
        if run.piston_position is not None:
            out.append(f"piston_position = {_q(run.piston_position, 'm')}")
        if run.controller is not None:
            kp_unit = "1/m" if unit in ("", "1") else f"({unit})/m"
            ctrl = run.controller
            out.append(f"controller = {{ kind = {_toml(ctrl.kind)}, kp = {_q(ctrl.kp, kp_unit)}, "
                       f"x_ref = {_q(ctrl.x_ref, 'm')} }}")
        if run.segments:
            out.append("segments = [")
            for s in run.segments:
                out.append(f"  {{ frequency = {_q(s.frequency, 'Hz')}, amplitude = "
                           f"{_q(s.amplitude, unit)}, t_start = {_q(s.t_start, 's')}, t_measure = "
                           f"{_q(s.t_measure, 's')}, t_end = {_q(s.t_end, 's')} }},")
            out.append("]")
        if run.steps:
            out.append("steps = [" + ", ".join(
                f"{{ t = {_q(s.t, 's')}, x_ref = {_q(s.x_ref, 'm')} }}" for s in run.steps) + "]")
        for key, value in run.extra.items():
            out.append(f"{_key(key)} = {_toml(value)}")
    return "\n".join(out) + "\n"


def _run_csv(run: Run) -> str:
    names = ["t", *[n for n in run.data if n != "t"]]
    columns = [np.asarray(run.data[n], dtype=float) for n in names]
    rows = np.column_stack(columns).tolist()  # Python floats: repr is the shortest exact text
    return ",".join(names) + "\n" + "".join(",".join(map(repr, row)) + "\n" for row in rows)


def _write_run(run: Run, target: Path) -> None:
    target.parent.mkdir(parents=True, exist_ok=True)
    text = _run_csv(run)
    if target.name.endswith(".gz"):
        with open(target, "wb") as raw, gzip.GzipFile(fileobj=raw, mode="wb", mtime=0,
                                                      filename="", compresslevel=6) as gz:
            gz.write(text.encode("utf-8"))
    else:
        target.write_text(text, encoding="utf-8", newline="")


def write_campaign(campaign: Campaign, path: str | os.PathLike[str]) -> Path:
    """Write ``campaign`` as the folder ``path`` (``campaign.toml`` + run files), atomically.

    Everything is written into a temporary folder next to ``path``, which then replaces
    ``path`` (an existing folder is moved aside and removed only after the new one is in
    place), so ``path`` never holds a half-written campaign. Floats are written as their
    shortest exact text in the SI unit they are held in, so :func:`read_campaign` gives back
    the same numbers. Returns the folder.
    """
    target = Path(path)
    for run in campaign.runs:
        rel = Path(run.file)
        if rel.is_absolute() or ".." in rel.parts:
            raise ValueError(f"run file {run.file!r} must be a path inside the campaign folder")
        if "t" not in run.data:
            raise ValueError(f"run {run.file} has no t column")
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent))
    try:
        (tmp / CAMPAIGN_FILE).write_text(_campaign_text(campaign), encoding="utf-8")
        for run in campaign.runs:
            _write_run(run, tmp / run.file)
        os.chmod(tmp, 0o777 & ~_umask())
        old = None
        if target.exists():
            old = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".old",
                                        dir=target.parent))
            os.rmdir(old)
            os.rename(target, old)
        os.rename(tmp, target)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(tmp)
        raise
    return target


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
