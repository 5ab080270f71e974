"""A campaign's run files read and checked (``../shared/DATA_FORMAT.md``): one CSV table
(plain or ``.csv.gz``) per run, a header of signal names and a uniform time column.

Hostile input is refused before it is read: a run file outside the campaign folder (an absolute
path, ``..``, or a symbolic link leading out) or not a regular file (:func:`run_path`), a run
file that unpacks to more than :func:`run_file_limit` characters (the sample rate ×
:data:`~.campaign_format.MAX_RUN_SECONDS` rows of the ``[signals]`` columns, at most
:data:`~.campaign_format.MAX_RUN_CHARS`). Bad cells (empty, not a number, NaN, infinite) and a
time column that is not strictly increasing on the sample grid are refused by line and column.
"""

from __future__ import annotations

import gzip
import io
import math
from pathlib import Path

import numpy as np

from ..errors import InputError
from .campaign_format import MAX_CELL_CHARS, MAX_RUN_CHARS, MAX_RUN_SECONDS


def run_file_limit(sample_rate: float, columns: int) -> int:
    """The most characters a run file may unpack to: ``sample_rate`` × :data:`MAX_RUN_SECONDS`
    rows (and the header) of ``columns`` cells of :data:`MAX_CELL_CHARS`, at most
    :data:`MAX_RUN_CHARS`."""
    rows = sample_rate * MAX_RUN_SECONDS + 2.0
    return int(min(MAX_RUN_CHARS, rows * max(columns, 1) * MAX_CELL_CHARS))


def run_path(folder: Path, file: str, where: str) -> Path:
    """The run file ``file`` of the campaign ``folder``: a relative path that stays inside the
    folder once symbolic links are resolved, naming a regular file (a FIFO or a device would
    block or never end). Refused naming ``where`` before anything is read."""
    if any(ord(ch) < 32 for ch in file):
        raise InputError(f"{where}: {file!r} holds a control character; give a file name")
    rel = Path(file)
    if not file.strip() or rel.is_absolute() or ".." in rel.parts:
        raise InputError(f"{where}: {file!r} must be a path inside the campaign folder "
                         f"(relative, without ..)")
    path = folder / rel
    real, root = path.resolve(), folder.resolve()
    if not real.is_relative_to(root):
        raise InputError(f"{where}: {file!r} is a symbolic link leading outside the campaign "
                         f"folder")
    if path.exists() and not path.is_file():
        kind = "a folder" if path.is_dir() else "not a regular file"
        raise InputError(f"{where}: {file!r} is {kind}, not a run file")
    return path


def _read_text(path: Path, shown: str, where: str, limit: int = MAX_RUN_CHARS) -> str:
    """The text of a run file, refused past ``limit`` characters (read no further)."""
    too_big = InputError(f"{shown}: the run file holds more than {limit} characters, the "
                         f"limit of {MAX_RUN_SECONDS:g} s at the sample rate with the columns of "
                         f"[signals] (at most {MAX_RUN_CHARS} in any case)")
    try:
        if path.name.endswith(".gz"):
            with gzip.open(path, "rt", encoding="utf-8", newline="") as fh:
                text = fh.read(limit + 1)
        else:
            if path.stat().st_size > limit:
                raise too_big
            text = path.read_text(encoding="utf-8")
        if len(text) > limit:
            raise too_big
        return text
    except FileNotFoundError:
        raise InputError(f"{shown}: run file not found ({where})") from None
    except IsADirectoryError:
        raise InputError(f"{shown}: is a directory, not a run file ({where})") from None
    except (OSError, EOFError, UnicodeDecodeError, gzip.BadGzipFile) as err:
        raise InputError(f"{shown}: cannot read the run file ({err})") from None


def _bad_cell(lines: list[str], header: list[str], shown: str) -> InputError:
    """The first bad line of a CSV body (called when the fast parse failed)."""
    for lineno, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            return InputError(f"{shown}: line {lineno}: {len(cells)} cells, the header has "
                              f"{len(header)}")
        for name, cell in zip(header, cells, strict=True):
            if not cell.strip():
                return InputError(f"{shown}: line {lineno}, column {name}: empty cell")
            try:
                value = float(cell)
            except ValueError:
                return InputError(f"{shown}: line {lineno}, column {name}: {cell.strip()!r} is "
                                  f"not a number")
            if not math.isfinite(value):
                return InputError(f"{shown}: line {lineno}, column {name}: {cell.strip()} is "
                                  f"not a finite number")
    return InputError(f"{shown}: cannot read the numbers")


def read_table(path: Path, shown: str, where: str,
                limit: int = MAX_RUN_CHARS) -> tuple[list[str], np.ndarray]:
    """Header and samples (rows × columns) of a run file; refuses bad cells by line."""
    text = _read_text(path, shown, where, limit)
    lines = text.splitlines()
    while lines and not lines[-1].strip():
        lines.pop()
    if not lines:
        raise InputError(f"{shown}: empty run file (expected a header row)")
    header = [h.strip() for h in lines[0].split(",")]
    if len(lines) < 2:
        raise InputError(f"{shown}: no samples below the header")
    try:
        values = np.loadtxt(io.StringIO("\n".join(lines[1:])), delimiter=",", ndmin=2,
                            dtype=float)
    except ValueError:
        raise _bad_cell(lines, header, shown) from None
    if values.shape[1] != len(header):
        raise _bad_cell(lines, header, shown)
    bad = ~np.isfinite(values)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise InputError(f"{shown}: line {row + 2}, column {header[col]}: {values[row, col]} is "
                         f"not a finite number")
    return header, values


def check_time(t: np.ndarray, sample_rate: float, shown: str) -> None:
    """``t`` strictly increasing and on the grid t₀ + k/f_s (within a quarter sample)."""
    dt = 1.0 / sample_rate
    steps = np.diff(t)
    back = np.flatnonzero(steps <= 0.0)
    if back.size:
        k = back[0] + 1
        raise InputError(f"{shown}: line {k + 2}, column t: t = {t[k]!r} s does not increase "
                         f"(previous {t[k - 1]!r} s)")
    off = np.abs(t - (t[0] + dt * np.arange(t.size)))
    bad = np.flatnonzero(off > 0.25 * dt)
    if bad.size:
        k = bad[0]
        raise InputError(f"{shown}: line {k + 2}, column t: t = {t[k]!r} s is not uniform in "
                         f"steps of 1/sample_rate = {dt!r} s (expected {t[0] + k * dt!r} s)")
