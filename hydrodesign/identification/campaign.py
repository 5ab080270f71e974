"""Reading and writing measurement campaigns (``../shared/DATA_FORMAT.md``, format v1).

A campaign is a folder with ``campaign.toml`` and one CSV file (plain or ``.csv.gz``) per run.
:func:`read_campaign` turns it into a :class:`~hydrodesign.identification.data.Campaign` in SI;
:func:`write_campaign` writes one back, atomically (a temporary folder renamed into place) and
exactly (floats as their shortest round-trip text, quantities in the SI unit they are held in).

The format's definitions are in :mod:`.campaign_format`, the readers of the ``campaign.toml``
fields in :mod:`.campaign_fields`, those of the run files in :mod:`.run_file`, the writer in
:mod:`.campaign_write`.

Units are converted once, on reading, with :func:`hydrodesign.units.to_si`:

- ``[rig]`` facts against the SI unit of :data:`RIG_UNITS` (a bare number for a dimensional
  fact is refused: it is the classic mm-for-m error); unknown ``[rig]`` keys are kept as given;
- ``[signals]`` units: for the signals of :data:`SIGNAL_UNITS` the unit must convert to that SI
  unit and the column is scaled to SI; other signals must name a pint unit and are kept as given;
- run quantities: ``piston_position``, controller ``x_ref`` and step ``x_ref`` in m, ``kp`` in
  (input unit)/m, ``amplitude``/``offset`` in the input's unit; segment and step times in s and
  segment frequencies in Hz, where a bare number is taken in that unit (as the format's
  examples write them).

Every refusal that DATA_FORMAT.md lists raises :class:`~hydrodesign.errors.InputError` naming
the file and the field or line: a missing file, a missing or unknown ``format``, a unit that
does not convert, a ``[[runs]]`` entry without ``file``/``setup``/``input``/``outputs``,
non-numeric/NaN/infinite/empty cells, non-uniform or decreasing ``t``, a header lacking a listed
input or output (or a column not in ``[signals]``), segments outside the run or overlapping, and
fewer than two whole periods in a segment's measured part. A refused run is refused whole: the
reader raises, nothing is dropped.

Hostile input is refused the same way, before it is read: a run file outside the campaign folder
(an absolute path, ``..``, or a symbolic link leading out) or not a regular file, a run file
that unpacks to more than :func:`run_file_limit` characters (the sample rate ×
:data:`MAX_RUN_SECONDS` rows of the ``[signals]`` columns, at most :data:`MAX_RUN_CHARS`), a
``campaign.toml`` over :data:`MAX_TOML_BYTES`; a ``[rig]`` quantity of the wrong sign
(:data:`RIG_SIGNS`) and a segment amplitude that is not positive are refused naming the fact.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..units import to_si
from . import campaign_fields as fields
from .campaign_format import (  # noqa: F401  (the format's definitions, read here)
    CAMPAIGN_FILE,
    CONTROLLER_KINDS,
    EXCITATIONS,
    FORMAT,
    MAX_CELL_CHARS,
    MAX_RUN_CHARS,
    MAX_RUN_SECONDS,
    MAX_TOML_BYTES,
    RIG_CHOICES,
    RIG_SIGNS,
    RIG_UNITS,
    RUN_KEYS,
    RUN_REQUIRED,
    SEGMENT_KEYS,
    SETUPS,
    SIGNAL_UNITS,
)
from .campaign_write import write_campaign  # noqa: F401
from .data import Campaign, Run, SignalInfo
from .run_file import check_time, read_table, run_file_limit, run_path


def _run(raw: Any, i: int, folder: Path, sample_rate: float, signals: dict[str, SignalInfo],
         scales: dict[str, float], toml_name: str) -> Run:
    where = f"{toml_name}: runs[{i}]"
    if not isinstance(raw, dict):
        raise InputError(f"{where}: expected a table")
    for key in RUN_REQUIRED:
        if key not in raw:
            raise InputError(f"{where}.{key}: missing (a run needs {', '.join(RUN_REQUIRED)})")
    file = fields.text(raw, "file", where)
    setup = fields.choice(fields.text(raw, "setup", where), SETUPS, f"{where}.setup")
    excitation = fields.choice(fields.text(raw, "excitation", where, "free"), EXCITATIONS,
                               f"{where}.excitation")
    inp = fields.text(raw, "input", where)
    outputs = raw["outputs"]
    if not isinstance(outputs, list) or not outputs or not all(isinstance(o, str)
                                                               for o in outputs):
        raise InputError(f"{where}.outputs: expected a non-empty list of signal names")
    for name, field in ((inp, "input"), *((o, "outputs") for o in outputs)):
        if name not in signals:
            raise InputError(f"{where}.{field}: {name!r} is not in [signals] "
                             f"({', '.join(signals)})")
    input_unit = signals[inp].unit

    path = run_path(folder, file, f"{where}.file")
    shown = str(path)
    header, values = read_table(path, shown, f"{where}.file",
                                run_file_limit(sample_rate, len(signals)))
    if not header or header[0] != "t":
        raise InputError(f"{shown}: line 1: the first column must be t, not {header[:1]}")
    if len(set(header)) != len(header):
        twice = sorted({h for h in header if header.count(h) > 1})
        raise InputError(f"{shown}: line 1: column {twice[0]} appears twice")
    for name in header:
        if name not in signals:
            raise InputError(f"{shown}: line 1: column {name!r} is not in [signals] of "
                             f"{toml_name}")
    for name, field in ((inp, "input"), *((o, "outputs") for o in outputs)):
        if name not in header:
            raise InputError(f"{shown}: line 1: the header lacks {name!r}, listed in "
                             f"{where}.{field}")
    data = {name: values[:, k] * scales[name] if scales[name] != 1.0 else values[:, k].copy()
            for k, name in enumerate(header)}
    t = data["t"]
    check_time(t, sample_rate, shown)

    amplitude = (None if "amplitude" not in raw else
                 fields.quantity(raw["amplitude"], input_unit, f"{where}.amplitude", True))
    offset = (0.0 if "offset" not in raw else
              fields.quantity(raw["offset"], input_unit, f"{where}.offset", True))
    piston = (None if "piston_position" not in raw else
              to_si(raw["piston_position"], "m", f"{where}.piston_position"))
    controller = (None if "controller" not in raw else
                  fields.controller(raw["controller"], input_unit, f"{where}.controller"))
    segments = (fields.segments(raw["segments"], amplitude, input_unit, sample_rate, t, where,
                                shown) if "segments" in raw else [])
    if excitation == "stepped-sine" and not segments:
        raise InputError(f"{where}.segments: a stepped-sine run needs its segments")
    steps = fields.steps(raw["steps"], t, f"{where}.steps") if "steps" in raw else []
    if steps and controller is None:
        raise InputError(f"{where}.steps: steps of the position reference need a controller")
    extra = {k: v for k, v in raw.items() if k not in RUN_KEYS}
    return Run(file=file, setup=setup, excitation=excitation, input=inp, outputs=list(outputs),
               data=data, amplitude=amplitude, offset=offset, piston_position=piston,
               controller=controller, segments=segments, steps=steps, extra=extra)


def read_campaign(path: str | os.PathLike[str]) -> Campaign:
    """Read a campaign folder (or its ``campaign.toml``) into a :class:`Campaign` in SI.

    Raises :class:`~hydrodesign.errors.InputError` on everything DATA_FORMAT.md refuses, with
    the file and the field or line (see the module docstring).
    """
    p = Path(path)
    if not p.exists():
        raise InputError(f"{p}: campaign not found (expected a folder with {CAMPAIGN_FILE})")
    toml_path = p / CAMPAIGN_FILE if p.is_dir() else p
    folder = toml_path.parent
    shown = str(toml_path)
    doc = _document(toml_path, shown)
    if "format" not in doc:
        raise InputError(f"{shown}: format: missing; the first line should be "
                         f"format = \"{FORMAT}\"")
    if doc["format"] != FORMAT:
        raise InputError(f"{shown}: format: {doc['format']!r} is not a known campaign format "
                         f"(known: {FORMAT})")
    name = fields.text(doc, "name", shown, toml_path.parent.name)
    description = fields.text(doc, "description", shown, "")
    if "sample_rate" not in doc:
        raise InputError(f"{shown}: sample_rate: missing (e.g. sample_rate = \"2000 Hz\")")
    sample_rate = to_si(doc["sample_rate"], "Hz", f"{shown}: sample_rate")
    if sample_rate <= 0.0:
        raise InputError(f"{shown}: sample_rate: must be positive")
    rig = _rig(doc, shown)
    signals, scales = _signals(doc, shown)
    runs_raw = doc.get("runs", [])
    if not isinstance(runs_raw, list):
        raise InputError(f"{shown}: runs: expected [[runs]] tables")
    runs = [_run(r, i, folder, sample_rate, signals, scales, shown)
            for i, r in enumerate(runs_raw)]
    files = [r.file for r in runs]
    for f in files:
        if files.count(f) > 1:
            raise InputError(f"{shown}: runs: the file {f} is listed twice")
    return Campaign(name=name, sample_rate=sample_rate, rig=rig, signals=signals, runs=runs,
                    description=description, path=str(folder))


def _document(toml_path: Path, shown: str) -> dict[str, Any]:
    """The parsed ``campaign.toml``: refused over :data:`MAX_TOML_BYTES`, when it is not a
    regular file, cannot be read or is not TOML."""
    try:
        if toml_path.is_file() and toml_path.stat().st_size > MAX_TOML_BYTES:
            raise InputError(f"{shown}: larger than {MAX_TOML_BYTES} bytes; the campaign file "
                             f"describes the runs, the samples go in the run files")
        if toml_path.exists() and not toml_path.is_file():
            raise InputError(f"{shown}: not a regular file")
        text = toml_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{shown}: campaign file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{shown}: cannot read the campaign file ({err})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{shown}: TOML syntax error: {err}") from None
    except RecursionError:
        raise InputError(f"{shown}: nested too deeply to read") from None


def _rig(doc: dict[str, Any], shown: str) -> dict[str, float | str]:
    """The ``[rig]`` facts by dotted name: quantities in SI with their signs checked, text
    choices among the format's, other keys kept as given."""
    rig_raw = doc.get("rig", {})
    if not isinstance(rig_raw, dict):
        raise InputError(f"{shown}: rig: expected a table [rig]")
    rig: dict[str, float | str] = {}
    for key, value in fields.flatten(rig_raw).items():
        where = f"{shown}: rig.{key}"
        if key in RIG_UNITS and RIG_UNITS[key] is None:
            if not isinstance(value, str):
                raise InputError(f"{where}: expected text, got {value!r}")
            rig[key] = fields.choice(value, RIG_CHOICES[key], where)
        elif key in RIG_UNITS:
            rig[key] = fields.rig_quantity(key, value, where)
        else:
            rig[key] = value  # a note the format does not define: kept as given
    return rig


def _signals(doc: dict[str, Any], shown: str
             ) -> tuple[dict[str, SignalInfo], dict[str, float]]:
    """The ``[signals]`` (SI unit and quantity of each column) and each column's factor to
    SI."""
    sig_raw = doc.get("signals")
    if not isinstance(sig_raw, dict) or "t" not in sig_raw:
        raise InputError(f"{shown}: signals: missing or without t; every CSV column needs "
                         f"{{ unit = ..., quantity = ... }}")
    signals: dict[str, SignalInfo] = {}
    scales: dict[str, float] = {}
    for sname, spec in sig_raw.items():
        where = f"{shown}: signals.{sname}"
        if not isinstance(spec, dict) or "unit" not in spec:
            raise InputError(f"{where}: expected {{ unit = ..., quantity = ... }}")
        unit, scale = fields.signal_scale(sname, spec["unit"], f"{where}.unit")
        signals[sname] = SignalInfo(unit=unit, quantity=fields.text(spec, "quantity", where, ""))
        scales[sname] = scale
    return signals, scales
