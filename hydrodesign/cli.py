"""The ``hydrodesign`` command line: inspect, trim, linearise, Bode, simulate and report a model.

``hydrodesign [--debug] [--no-compile] COMMAND [MODEL] [options]``; MODEL is a TOML model file
(:mod:`hydrodesign.modelfile`), by default the embedded SIMONA-like actuator. Commands:

- ``info [MODEL] [--json]`` — components, states, inputs, outputs, parameters (SI, with sources);
- ``trim [MODEL] --at NAME=VALUE ... [--free INPUT ...] [--json FILE]`` — the steady state;
- ``linearize [MODEL] --at ... [--output Y ...] [--json FILE] [--mat FILE]`` — A, B, C, D;
- ``bode [MODEL] --input U --output Y [--at ...] [--fmin F] [--fmax F] [--points N]
  [--csv FILE] [--png FILE]`` — CSV columns ``f_hz,mag_db,phase_deg``;
- ``simulate [MODEL] --input "u=sine(10 Hz, 0.05)" ... --duration "1 s" [--at ...]
  [--points N] [--output Y ...] [--csv FILE] [--png FILE]``;
- ``report [MODEL] [--out FILE.pdf]`` — the design report (:mod:`hydrodesign.report`).

``--lines REPR`` (linearize, bode, simulate, report) represents every ``[lines]`` entry of the
model as ``volume``, ``lumped:N`` or ``modal:N`` (:mod:`hydrodesign.lines`); ``bode`` also takes
``exact`` (``exact:lossless``, ``exact:linear``, ``exact:dissipative``; plain ``exact`` is
dissipative): the FRF of the system with the exact four-pole lines, composed in the frequency
domain. The other commands refuse ``exact`` with a one-line message.

Values: ``--at NAME=VALUE`` (repeatable, several per flag) takes the model's
``[operating_point]`` as its default and overrides it; VALUE carries a unit converted against the
variable's declared unit (``x=0.5m``, ``actuator.x="575 mm"``, ``actuator.F_ext=2kN``); a bare
number only for dimensionless variables (``valve.u=0.1``), as in model files. Options whose unit is
fixed by their meaning (``--fmin``/``--fmax`` in Hz, ``--duration`` in s, the frequency and time
arguments of ``sine`` and ``step``) also take a bare number in that unit.

Input specs for ``simulate``: ``NAME=sine(F, A[, offset])``, ``NAME=step(T, V)``,
``NAME=constant(V)``, ``NAME=csv(FILE, column)`` (the file's ``t`` column in s, or its first
column, and ``column`` in SI), or ``NAME=V``. Amplitudes and values are in the input's unit.
The sine's offset defaults to, and the step starts from, the input's trimmed value, so the test
signal starts from the operating point; inputs not given are held there.

Errors (:func:`main` is the one boundary): bad input (model file, argument, unit), an
uncomposable model, a failed trim, linearisation, simulation or typesetting, an output path
that is a folder or cannot be written, a number or nesting too large print one line
``hydrodesign: error: ...`` on stderr and exit with status 2; an internal error exits with 1
(the line says so), Ctrl-C with 130, SIGTERM with 143 and SIGHUP with 129, after temporary files
are removed; ``--debug`` shows the traceback instead. Output files are written atomically
(:mod:`hydrodesign.io`). Long work shows its progress on stderr (:mod:`hydrodesign.progress`: a
bar on a terminal, one-line updates otherwise).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import os
import re
import signal
import sys
import tempfile
import threading
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .io import atomic_path, atomic_write
from .progress import Progress
from .units import format_quantity, is_dimensionless, to_si

PROG = "hydrodesign"


# ---- argument parsing ------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse that raises InputError (one line) instead of printing usage and exiting."""

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.removeprefix(PROG).strip()
        raise InputError(f"{command + ': ' if command else ''}{message} "
                         f"(see `{self.prog} --help`)")


#: The frequencies ``bode`` evaluates, Hz: a megahertz is far above every dynamics the models
#: hold (PHYSICS.md §2 drops even the main-spool pressure dynamics, above 2.5 kHz); far beyond
#: it s·I − A overflows and the response is NaN.
FREQUENCY_RANGE_HZ = (1e-6, 1e6)
#: The most frequencies of ``bode --points`` and output samples of ``simulate --points``.
MAX_BODE_POINTS = 100_000
MAX_SIMULATE_POINTS = 1_000_000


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


class _NoCompile(argparse.Action):
    """``--no-compile``: model functions are evaluated interpreted, in this process and the
    worker processes it starts (:func:`hydrodesign.core.compile.disable`)."""

    def __call__(self, parser, namespace, values, option_string=None):
        from .core.compile import disable

        disable()


def _parser() -> argparse.ArgumentParser:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                        help="show tracebacks instead of one-line errors")
    model = argparse.ArgumentParser(add_help=False)
    model.add_argument("model", nargs="?", metavar="MODEL", default=None,
                       help="TOML model file (default: the embedded SIMONA-like actuator)")
    at = argparse.ArgumentParser(add_help=False)
    at.add_argument("--at", nargs="+", action="extend", default=[], metavar="NAME=VALUE",
                    help="fix a state, input or parameter (with its unit), e.g. x=0.5m; "
                         "overrides the model's [operating_point]")

    lines = argparse.ArgumentParser(add_help=False)
    lines.add_argument("--lines", default=None, metavar="REPR",
                       help="represent every [lines] entry of the model as volume, lumped:N "
                            "or modal:N (bode also: exact[:lossless|linear|dissipative], the "
                            "exact four-pole in the frequency domain)")

    parser = _Parser(prog=PROG, description="Model-based design of long-stroke "
                     "electro-hydraulic servo-systems (after van Schothorst, TU Delft 1997).",
                     parents=[common])
    parser.add_argument("--no-compile", action=_NoCompile, nargs=0, default=argparse.SUPPRESS,
                        help="evaluate model functions interpreted, without compiling them to "
                             "C (hydrodesign.core.compile); before COMMAND")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    sub.required = True

    p = sub.add_parser("info", parents=[common, model], help="components, states, inputs, "
                       "outputs and parameters of a model")
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.set_defaults(func=cmd_info)

    p = sub.add_parser("trim", parents=[common, model, at], help="steady state at an "
                       "operating point")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--json", metavar="FILE", help="write the operating point as JSON")
    p.set_defaults(func=cmd_trim)

    p = sub.add_parser("linearize", aliases=["linearise"], parents=[common, model, at, lines],
                       help="linear model A, B, C, D at an operating point")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--output", nargs="+", action="extend", default=None, metavar="Y",
                   help="outputs of the linear model (default: all outputs)")
    p.add_argument("--json", metavar="FILE", help="write A, B, C, D, names and operating "
                   "point as JSON")
    p.add_argument("--mat", metavar="FILE", help="write the same as a MATLAB .mat file")
    p.add_argument("--modes", metavar="FILE.csv", help="write the modal table (frequency, "
                   "damping, eigenvalue, participating states) as CSV")
    p.add_argument("--png", metavar="FILE", help="write the pole map")
    p.set_defaults(func=cmd_linearize)

    p = sub.add_parser("bode", parents=[common, model, at, lines], help="frequency response of one "
                       "input-output pair")
    p.add_argument("--input", required=True, metavar="U", help="input name (alias ok)")
    p.add_argument("--output", required=True, metavar="Y", help="output or any named "
                   "variable (alias ok)")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--fmin", default="0.1 Hz", help="lowest frequency (Hz; default 0.1)")
    p.add_argument("--fmax", default="1000 Hz", help="highest frequency (Hz; default 1000)")
    p.add_argument("--points", type=count(2, MAX_BODE_POINTS), default=500,
                   help=f"number of frequencies (log-spaced; 2..{MAX_BODE_POINTS}, default 500)")
    p.add_argument("--csv", metavar="FILE", help="write f_hz,mag_db,phase_deg")
    p.add_argument("--png", metavar="FILE", help="write a Bode plot")
    p.set_defaults(func=cmd_bode)

    p = sub.add_parser("simulate", parents=[common, model, at, lines], help="non-linear time "
                       "simulation from the trimmed operating point")
    p.add_argument("--input", nargs="+", action="extend", default=[], metavar="SPEC",
                   help="NAME=sine(F, A[, offset]) | step(T, V) | constant(V) | "
                        "csv(FILE, column) | V")
    p.add_argument("--duration", required=True, help="simulated time (s), e.g. \"1 s\"")
    p.add_argument("--points", type=count(2, MAX_SIMULATE_POINTS), default=1001,
                   help=f"number of output samples (2..{MAX_SIMULATE_POINTS}, default 1001)")
    p.add_argument("--free", nargs="+", action="extend", default=None, metavar="INPUT",
                   help="inputs the trim adjusts (default: the model's [trim] free)")
    p.add_argument("--output", nargs="+", action="extend", default=None, metavar="Y",
                   help="signals to write and plot (default: all in CSV; in the plot, the "
                        "driven inputs and the model's [signals])")
    p.add_argument("--x0", nargs="+", action="extend", default=[], metavar="NAME=VALUE",
                   help="initial values of states (units ok), over the trimmed operating "
                        "point or the --from-rest state")
    p.add_argument("--from-rest", action="store_true",
                   help="start at rest instead of the trim: every pressure state at "
                        "--pressures, every other state zero, then the states of the model's "
                        "[operating_point], --at and --x0")
    p.add_argument("--pressures", default=None, metavar="P",
                   help="with --from-rest: the pressure of every pressure state (default "
                        "1 bar, oil at atmospheric pressure)")
    p.add_argument("--csv", metavar="FILE", help="write t and the signals (SI)")
    p.add_argument("--png", metavar="FILE", help="write a plot")
    p.set_defaults(func=cmd_simulate)

    p = sub.add_parser("report", parents=[common, model, lines],
                       help="the design report as PDF")
    p.add_argument("--campaign", metavar="DIR", default=None,
                   help="a measurement campaign: adds the identification chapter")
    p.add_argument("--out", metavar="FILE.pdf", default=None,
                   help="output PDF (default: <model>_report.pdf)")
    p.set_defaults(func=cmd_report)

    parents = {"common": common, "model": model, "at": at, "lines": lines}
    for module in _command_modules():
        module.register(sub, parents)
    return parser


def _command_modules() -> list:
    """Further sub-commands: every module in ``hydrodesign/commands/`` with
    ``register(subparsers, parents)``, where ``parents`` holds the shared argument groups
    ``common`` (--debug), ``model`` (MODEL), ``at`` (--at) and ``lines`` (--lines). Each sets
    ``func`` on its parser; the helpers of this module (``_load``, ``_operating_point``,
    ``_Progress``, ``_wrote``) are theirs to use."""
    import importlib
    import pkgutil

    from . import commands

    return [importlib.import_module(f"{commands.__name__}.{m.name}")
            for m in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name)]


def _expected_errors() -> tuple[type[BaseException], ...]:
    """The failures that are the user's to fix and get a one-line message."""
    from .core import ModelError
    from .core.linearise import LinearisationError
    from .core.simulate import SimulationError
    from .core.trim import TrimError

    errors: list[type[BaseException]] = [InputError, ModelError, TrimError, LinearisationError,
                                         SimulationError]
    from .report.document import ReportError
    from .study import StudyError
    from .sweep import SweepError

    errors += [ReportError, StudyError, SweepError]
    return tuple(errors)


class Terminated(BaseException):
    """SIGTERM or SIGHUP (``args[0]``, the signal number), raised in the main thread so that every
    ``finally`` (temporary folders, atomic outputs) runs before the process ends; a
    BaseException like KeyboardInterrupt, so that no ``except Exception`` swallows it."""

    @property
    def signum(self) -> int:
        return int(self.args[0])


#: Exit statuses: 0 success, 2 a refusal the user can act on, 1 an internal error,
#: 128 + signal number for an interrupt (130 Ctrl-C, 143 SIGTERM, 129 SIGHUP) or a closed output
#: pipe (141, SIGPIPE, without a message), as a shell reports them.
EXIT_INPUT, EXIT_INTERNAL, EXIT_BROKEN_PIPE = 2, 1, 141

#: Failures of the environment or of the input's size that are the user's to fix: a path that
#: cannot be written or read, a number or nesting too large for Python.
_RESOURCE_ERRORS = (OSError, OverflowError, RecursionError, MemoryError)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``hydrodesign`` (and ``python -m hydrodesign``); returns the exit status.

    The one error boundary of the command line: every failure ends as one line
    ``hydrodesign: error: ...`` on stderr — exit 2 for what the user can fix (bad input, an
    unwritable path, a number or nesting too large), 1 for an internal error (with the hint to
    run with ``--debug``), 130 for Ctrl-C, 143 for SIGTERM and 129 for SIGHUP (after the cleanup
    of temporary files). ``--debug`` re-raises instead, with the traceback.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    with _signals_as_exceptions() as received:
        try:
            parser = _parser()
            args = parser.parse_args(argv)
            _check_outputs(parser, args)
            status = int(args.func(args) or 0)
            # a signal a solver swallowed (CasADi turns the interrupt into its stop status and
            # the command went on): the run was still interrupted
            return _stopped(received[0]) if received else status
        except SystemExit as exc:  # --help
            return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_INPUT
        except KeyboardInterrupt:
            if debug:
                raise
            return _stopped(signal.SIGINT)
        except Terminated as stop:
            if debug:
                raise
            return _stopped(stop.signum)
        except BrokenPipeError:  # `hydrodesign info | head`: the reader left; end quietly
            with contextlib.suppress(OSError, ValueError, AttributeError):
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
            return EXIT_BROKEN_PIPE
        except Exception as err:  # noqa: BLE001 - the boundary: every failure is one line
            if debug:
                raise
            if received:  # a signal inside a solver's callback, reported as its failure
                return _stopped(received[0])
            if isinstance(err, _expected_errors()):
                return _fail(_one_line(err), EXIT_INPUT)
            if isinstance(err, _RESOURCE_ERRORS):
                return _fail(_resource_message(err), EXIT_INPUT)
            return _fail(f"internal error: {type(err).__name__}: {_one_line(err)} (run with "
                         f"--debug for the traceback)", EXIT_INTERNAL)


def run() -> None:
    """The console entry point (``hydrodesign``, ``python -m hydrodesign``): :func:`main`'s
    status as the exit status; a KeyboardInterrupt that surfaces only after main's own
    boundary (a solver's late report of the interrupt) still exits 130, not by the signal."""
    try:
        status = main()
    except KeyboardInterrupt:
        status = 128 + signal.SIGINT
    raise SystemExit(status)


def _fail(message: str, status: int) -> int:
    print(f"{PROG}: error: {message}", file=sys.stderr)
    return status


def _stopped(signum: int) -> int:
    """The line and exit status (128 + signal number) of a run ended by a signal."""
    if signum == signal.SIGINT:
        return _fail("interrupted", 128 + signum)
    return _fail(f"terminated ({signal.Signals(signum).name})", 128 + signum)


def _resource_message(err: BaseException) -> str:
    """One line for an OSError (naming its path), an overflow, a too deep nesting or no memory."""
    if isinstance(err, OSError):
        path = err.filename2 if err.filename2 is not None else err.filename
        what = err.strerror or _one_line(err)
        return f"{path}: {what}" if path is not None else what
    if isinstance(err, RecursionError):
        return "the input is nested too deeply to read"
    if isinstance(err, MemoryError):
        return "out of memory (the input asks for more than this machine has)"
    return f"a number is too large ({_one_line(err)})"


@contextlib.contextmanager
def _signals_as_exceptions() -> Iterator[list[int]]:
    """While ``main`` runs in the main thread, SIGINT raises KeyboardInterrupt and SIGTERM and
    SIGHUP raise :class:`Terminated` (their default action ends the process at once and leaves
    temporary files behind); yields the signals received, so that an interrupt a solver reports
    as its own failure (CasADi's callbacks do) still ends as an interrupt. A signal the process
    ignores (``nohup``, a background job's SIGINT) stays ignored."""
    received: list[int] = []
    if threading.current_thread() is not threading.main_thread():
        yield received
        return

    def handler(signum, frame):
        received.append(signum)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Terminated(signum)

    wanted = [signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)]
    previous = {s: signal.getsignal(s) for s in wanted if s is not None}
    previous = {s: old for s, old in previous.items() if old is not signal.SIG_IGN}
    for s in previous:
        signal.signal(s, handler)
    try:
        yield received
    finally:
        for s, old in previous.items():
            signal.signal(s, signal.SIG_DFL if old is None else old)


#: The options that name an output file (of any command that has them).
_OUTPUT_OPTIONS = ("--json", "--csv", "--png", "--mat", "--out", "--report")


def _output_options(parser: argparse.ArgumentParser,
                    args: argparse.Namespace) -> list[tuple[str, str]]:
    """(option, path) of the output files the chosen command writes: its ``--json``, ``--csv``,
    ``--png``, ``--mat``, ``--out`` and ``--report`` given as a file name (a folder or prefix
    option, metavar ``DIR``/``PREFIX``, is not a file)."""
    out = []
    for action in _chosen_parser(parser, args)._actions:
        option = next((o for o in action.option_strings if o in _OUTPUT_OPTIONS), None)
        value = getattr(args, action.dest, None)
        if option and isinstance(value, str) and action.metavar not in ("DIR", "PREFIX"):
            out.append((option, value))
    return out


def _chosen_parser(parser: argparse.ArgumentParser,
                   args: argparse.Namespace) -> argparse.ArgumentParser:
    """The (sub-)sub-command parser that parsed ``args``."""
    while True:
        sub = next((a for a in parser._actions if isinstance(a, argparse._SubParsersAction)),
                   None)
        chosen = getattr(args, sub.dest, None) if sub is not None else None
        if chosen is None or chosen not in sub.choices:
            return parser
        parser = sub.choices[chosen]


def _check_outputs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse, before any work, an output file that is an existing folder or lies in a folder
    that cannot be written (the atomic writers would fail only at the end)."""
    for option, value in _output_options(parser, args):
        target = Path(value)
        if target.is_dir():
            raise InputError(f"{option} {value}: is a folder; give a file name")
        folder = target.parent
        while not folder.exists() and folder != folder.parent:
            folder = folder.parent
        if not folder.is_dir():
            raise InputError(f"{option} {value}: {folder} is not a folder")
        try:  # a nameless file (O_TMPFILE), removed on close: the folder takes new files
            with tempfile.TemporaryFile(dir=folder):
                pass
        except OSError as err:
            raise InputError(f"{option} {value}: cannot write in {folder} "
                             f"({err.strerror or err})") from None


def _one_line(err: BaseException) -> str:
    text = str(err.args[0]) if isinstance(err, KeyError) and err.args else str(err)
    return " ".join(text.split()) or type(err).__name__


# ---- shared steps ----------------------------------------------------------------------------
#: the shared progress of long commands (hydrodesign.progress)
_Progress = Progress


def _load(args: argparse.Namespace):
    """The model of ``args.model``, with ``--lines`` (if the command has it) applied."""
    from .modelfile import load_model

    system, info = load_model(args.model)
    spec = getattr(args, "lines", None)
    if spec is not None:
        from .lines import parse_representation

        rep = parse_representation(spec, "--lines")
        if not rep.time_domain:
            raise InputError(f"--lines {spec}: the exact line model is frequency-domain only; "
                             f"use it with `hydrodesign bode`, or give modal:N, lumped:N or "
                             f"volume")
        if not info.lines:
            raise InputError(f"--lines {spec}: {info.path} states no [lines] to represent")
        system, info = load_model(args.model, lines=spec)
    return system, info, info.dae


def _parse_at(dae, items: Sequence[str], option: str = "--at") -> dict[str, Any]:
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


def _trim_problem(args: argparse.Namespace, info, dae) -> tuple[dict[str, float],
                                                                  list[str] | None]:
    """(at, free) of the trim: the model's [operating_point] overridden by ``--at``, ``--free``."""
    from .modelfile import resolve_values

    at = dict(info.operating_point)
    given = resolve_values(dae, _parse_at(dae, args.at), lambda n: f"--at {n}")
    at.update(given)
    _check_in_stroke(dae, at, lambda n: f"--at {n}" if n in given else
                     f"{info.path}: [operating_point] {n}")
    free = None
    if getattr(args, "free", None) is not None:
        free = [_name_of_kind(dae, n, ("input",), "--free") for n in args.free]
    return at, free


def _check_in_stroke(dae, at: dict[str, float], where: Callable[[str], str]) -> None:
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


def _operating_point(args: argparse.Namespace, info, dae, progress: _Progress | None = None):
    """Trim at the model's [operating_point] overridden by ``--at``."""
    from .core.trim import trim

    at, free = _trim_problem(args, info, dae)
    op = trim(dae, at=at, free=free)
    if progress:
        progress.step("trimmed")
    return op


def _name_of_kind(dae, name: str, kinds: Sequence[str] | None, option: str) -> str:
    """The qualified name of ``name``; InputError naming ``option`` if unknown or wrong kind."""
    from .core import ModelError

    try:
        kind, _ = dae.kind_of(name)
    except ModelError:
        raise InputError(f"{option} {name}: no such variable in {dae.name}; see "
                         f"`hydrodesign info`") from None
    if kinds is not None and kind not in kinds:
        raise InputError(f"{option} {name}: is a {kind}, not an {' or '.join(kinds)} of "
                         f"{dae.name}")
    return dae.canonical(name)


def _cli_quantity(text: str, unit: str, option: str) -> float:
    """A CLI value in a fixed unit: text with a unit, or a bare number taken in ``unit``;
    NaN and ±inf are refused (``float`` reads them)."""
    try:
        value = float(text)
    except ValueError:
        return to_si(text, unit, option)
    if not np.isfinite(value):
        raise InputError(f"{option}: {text.strip()} is not a finite number")
    return value


def _wrote(path: str | None) -> None:
    if path:
        print(f"wrote {path}")


# ---- commands --------------------------------------------------------------------------------
def cmd_info(args: argparse.Namespace) -> int:
    """``hydrodesign info``."""
    _, info, dae = _load(args)
    d = dae.describe()
    d["model"] = {"name": info.name, "path": info.path, "sha256": info.sha256,
                  "description": info.description}
    d["operating_point"] = dict(info.operating_point)
    d["trim_free"] = list(dae.trim_free)
    if args.json:
        print(json.dumps(d, indent=2, ensure_ascii=False))
        return 0
    out = [f"model {info.name} ({info.path}, sha256 {info.sha256[:12]})"]
    if info.description:
        out.append(f"  {info.description}")
    out.append(f"{d['kind']}: {len(d['states'])} states, {len(d['algebraics'])} algebraic, "
               f"{len(d['inputs'])} inputs, {len(d['outputs'])} outputs, "
               f"{len(d['parameters'])} parameters")
    out.append("\ncomponents:")
    for cname, c in d["components"].items():
        on = [k for k, v in c["effects"].items() if v]
        out.append(f"  {cname}: {c['kind']}" + (f"  (effects on: {', '.join(on)})" if on else ""))
    for title, key in (("states", "states"), ("algebraic variables", "algebraics"),
                       ("inputs", "inputs"), ("outputs", "outputs")):
        if d[key]:
            out.append(f"\n{title}:")
            out += [f"  {r['name']:<28} [{r['unit']}]  {r['meaning']}" for r in d[key]]
    if d["aliases"]:
        out.append("\nsignals: " + ", ".join(f"{a} = {t}" for a, t in d["aliases"].items()))
    if dae.trim_free:
        out.append("trim free: " + ", ".join(dae.trim_free))
    if info.operating_point:
        out.append("operating point: " + ", ".join(
            f"{n} = {format_quantity(v, dae.signal(n).unit)}"
            for n, v in info.operating_point.items()))
    out.append("\nparameters (SI):")
    for cname, c in d["components"].items():
        for pname, p in c["parameters"].items():
            out.append(f"  {cname + '.' + pname:<28} {format_quantity(p['value'], p['unit']):<22}"
                       f" {p['meaning']}  [{p['source']}]")
    print("\n".join(out))
    return 0


def _op_table(dae, op) -> list[str]:
    values = op.as_dict()
    lines = []
    for title, table in (("states", dae.states), ("algebraic", dae.algebraics),
                         ("inputs", dae.inputs), ("outputs", dae.outputs)):
        if table:
            lines.append(f"{title}:")
            lines += [f"  {s.name:<28} {format_quantity(values[s.name], s.unit)}" for s in table]
    return lines


def cmd_trim(args: argparse.Namespace) -> int:
    """``hydrodesign trim``."""
    progress = _Progress(2, "trim")
    try:
        _, info, dae = _load(args)
        progress.step("loaded")
        op = _operating_point(args, info, dae, progress)
    finally:
        progress.close()
    print(f"operating point of {info.name} (residual {op.residual:.3g}):")
    print("\n".join(_op_table(dae, op)))
    if args.json:
        with atomic_write(args.json) as fh:
            json.dump({"model": info.name, "sha256": info.sha256,
                       "operating_point": op.as_dict()}, fh, indent=2)
        _wrote(args.json)
    return 0


def cmd_linearize(args: argparse.Namespace) -> int:
    """``hydrodesign linearize``."""
    from .core.linearise import linearise

    progress = _Progress(3, "linearize")
    try:
        _, info, dae = _load(args)
        progress.step("loaded")
        outputs = None if args.output is None else [
            _name_of_kind(dae, n, None, "--output") for n in args.output]
        op = _operating_point(args, info, dae, progress)
        ss = linearise(dae, op, outputs=outputs)
        progress.step("linearised")
    finally:
        progress.close()
    from .core.frequency import modal_table

    A = np.asarray(ss.A, dtype=float)
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0)
    print(f"linear model of {info.name}: {ss.nstates} states, {ss.ninputs} inputs, "
          f"{ss.noutputs} outputs")
    if eig.size:
        fastest = np.max(np.abs(eig)) / (2 * np.pi)
        print(f"  eigenvalues: {eig.size}, max |λ|/2π = {fastest:.4g} Hz, "
              f"max Re λ = {np.max(eig.real):.4g} 1/s")
        table = modal_table(ss)
        print("modes (slowest first):")
        print(table.to_text())
        if args.modes:
            table.to_csv(args.modes)
    elif args.modes or args.png:
        raise InputError(f"--modes/--png: {info.name} has no states")
    write_linear(ss, op, info, args.json, args.mat)
    _wrote(args.modes)
    if args.png:
        _save_png(lambda: _pole_map(table, info.name), args.png)
    return 0


def _pole_map(table, title: str):
    """The poles in the s-plane (symlog axes: they span 1e-8 … 1e5 1/s), labelled by the
    leading state of each mode."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for k, m in enumerate(table.modes):
        lam = m.eigenvalue
        ys = [lam.imag, -lam.imag] if m.is_oscillatory else [0.0]
        ax.plot([lam.real] * len(ys), ys, "x", markersize=8)
        below = not m.is_oscillatory and k % 2  # real poles' labels alternate above/below
        ax.annotate(f"{m.states[0][0]} ({m.freq_hz:.3g} Hz)", (lam.real, abs(lam.imag)),
                    fontsize=7, xytext=(4, -12 if below else 4), textcoords="offset points")
    ax.set_xscale("symlog", linthresh=1.0)
    ax.set_yscale("symlog", linthresh=1.0)
    ax.axvline(0.0, color="0.5", linewidth=0.8)
    ax.set_xlabel("Re λ [1/s]")
    ax.set_ylabel("Im λ [rad/s]")
    ax.set_title(f"poles of {title}")
    ax.grid(True, alpha=0.3)
    return fig


def write_linear(ss, op, info, json_path: str | None, mat_path: str | None,
                 extra: dict | None = None) -> None:
    """Write a linear model (A, B, C, D, names, operating point, model) as JSON and/or .mat;
    ``extra`` adds entries (e.g. a reduction's error) to both."""
    from .core.linearise import dotted

    A, B, C, D = (np.asarray(m, dtype=float) for m in (ss.A, ss.B, ss.C, ss.D))
    states, inputs, outputs = ([dotted(n) for n in labels] for labels in
                               (ss.state_labels, ss.input_labels, ss.output_labels))
    point = op.as_dict()
    if json_path:
        data = {"A": A.tolist(), "B": B.tolist(), "C": C.tolist(), "D": D.tolist(),
                "states": states, "inputs": inputs, "outputs": outputs,
                "operating_point": point,
                "model": {"name": info.name, "path": info.path, "sha256": info.sha256},
                **(extra or {})}
        with atomic_write(json_path) as fh:
            json.dump(data, fh, indent=1)
        _wrote(json_path)
    if mat_path:
        import scipy.io

        names = list(point)
        mat = {"A": A, "B": B, "C": C, "D": D,
               "states": np.array(states, dtype=object),
               "inputs": np.array(inputs, dtype=object),
               "outputs": np.array(outputs, dtype=object),
               # MATLAB field names cannot hold dots: "actuator.x" -> "actuator__x"
               "operating_point": {n.replace(".", "__"): point[n] for n in names},
               "operating_point_names": np.array(names, dtype=object),
               "operating_point_values": np.array([point[n] for n in names]),
               "model": info.name, "sha256": info.sha256, **(extra or {})}
        with atomic_path(mat_path) as tmp:
            scipy.io.savemat(tmp, mat, appendmat=False, long_field_names=True)
        _wrote(mat_path)


def cmd_bode(args: argparse.Namespace) -> int:
    """``hydrodesign bode``."""
    from .core.frequency import bode
    from .core.linearise import linearise

    fmin = _cli_quantity(args.fmin, "Hz", "--fmin")
    fmax = _cli_quantity(args.fmax, "Hz", "--fmax")
    if not 0 < fmin < fmax:
        raise InputError(f"--fmin {args.fmin} / --fmax {args.fmax}: need 0 < fmin < fmax")
    if not FREQUENCY_RANGE_HZ[0] <= fmin < fmax <= FREQUENCY_RANGE_HZ[1]:
        lo, hi = FREQUENCY_RANGE_HZ
        raise InputError(f"--fmin {args.fmin} / --fmax {args.fmax}: outside {lo:g} Hz to "
                         f"{hi:g} Hz")
    exact = None
    if args.lines is not None:
        from .lines import parse_representation

        rep = parse_representation(args.lines, "--lines")
        exact = None if rep.time_domain else rep
    f_hz = np.logspace(np.log10(fmin), np.log10(fmax), args.points)
    progress = _Progress(4, "bode")
    try:
        if exact is None:
            _, info, dae = _load(args)
        else:  # the file's own representations give the names; the cut is built from base
            from .modelfile import load_model

            _, info = load_model(args.model)
            dae = info.dae
            if not info.lines:
                raise InputError(f"--lines {args.lines}: {info.path} states no [lines] to "
                                 f"represent")
        progress.step("loaded")
        u = _name_of_kind(dae, args.input, ("input",), "--input")
        y = _name_of_kind(dae, args.output, None, "--output")
        if exact is None:
            op = _operating_point(args, info, dae, progress)
            ss = linearise(dae, op, inputs=[u], outputs=[y])
            progress.step("linearised")
            fr = bode(ss, u, y, f_hz=f_hz, label=info.name)
        else:
            from .lines import exact_frequency_response

            line_names = {line.name for line in info.lines}
            if y.partition(".")[0] in line_names:
                raise InputError(f"--output {args.output}: a variable of a line model; with "
                                 f"--lines exact name a valve or actuator variable")
            at, free = _trim_problem(args, info, dae)
            progress.step("trim problem")
            fr = exact_frequency_response(info.base, info.lines, u, y, f_hz, at=at, free=free,
                                          friction=exact.friction,
                                          label=f"{info.name}, lines {exact}").response
            progress.step("linearised, lines closed")
        progress.step("response")
    finally:
        progress.close()
    bad = np.flatnonzero(~np.isfinite(fr.h))
    if bad.size:
        raise InputError(f"--fmin {args.fmin} / --fmax {args.fmax}: the response is not "
                         f"finite from {fr.f_hz[bad[0]]:.4g} Hz on; give a narrower range")
    k = int(np.argmax(fr.mag_db))
    y_unit, u_unit = dae.signal(y).unit, dae.signal(u).unit
    ref = (f"1 {y_unit}" if y_unit != "1" else "1") + (
        f" per 1 {u_unit}" if u_unit != "1" else " per unit input")
    print(f"{info.name}: {y} / {u} at {fr.f_hz.size} frequencies, {fmin:g}–{fmax:g} Hz "
          f"(dB re {ref}, SI): "
          f"{fr.mag_db[0]:.4g} dB, {fr.phase_deg[0]:.4g}° at {fr.f_hz[0]:g} Hz; "
          f"peak {fr.mag_db[k]:.4g} dB at {fr.f_hz[k]:.4g} Hz")
    if args.csv:
        fr.to_csv(args.csv)
        _wrote(args.csv)
    if args.png:
        _save_png(lambda: fr.plot(), args.png)
    return 0


def _save_png(make_figure: Callable[[], Any], path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig = make_figure()
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=150, bbox_inches="tight")
    finally:
        plt.close(fig)
    _wrote(path)


_SPEC = re.compile(r"^\s*([A-Za-z_]\w*)\s*\((.*)\)\s*$")


def parse_input_spec(dae, spec: str, held: dict[str, float] | None = None) -> tuple[str, Any]:
    """``NAME=FUNC(args)`` -> (qualified input name, simulate input); see the module docstring.

    ``held`` gives the operating-point value of each input: the default offset of ``sine`` and
    the initial value of ``step``, so that a test signal starts from the trimmed state.
    """
    from .core.simulate import constant, sampled, sine, step

    name, eq, body = spec.partition("=")
    name = name.strip()
    where = f"--input {spec!r}"
    if not eq or not name or not body.strip():
        raise InputError(f"{where}: expected NAME=sine(F, A[, offset]) | step(T, V) | "
                         f"constant(V) | csv(FILE, column) | V")
    qualified = _name_of_kind(dae, name, ("input",), "--input")
    unit = dae.signal(qualified).unit
    base = (held or {}).get(qualified, 0.0)
    m = _SPEC.match(body)
    if not m:
        return qualified, constant(to_si(body, unit, where))
    func, arglist = m.group(1), [a.strip() for a in m.group(2).split(",")]

    def nargs(lo: int, hi: int) -> None:
        if not lo <= len(arglist) <= hi or not all(arglist):
            count = f"{lo}" if lo == hi else f"{lo} or {hi}"
            raise InputError(f"{where}: {func}() takes {count} arguments, got "
                             f"{len(arglist)}")
    value_hint = "" if is_dimensionless(unit) else f" (in {unit})"
    if func == "sine":
        nargs(2, 3)
        f = _cli_quantity(arglist[0], "Hz", f"{where}: frequency")
        a = to_si(arglist[1], unit, f"{where}: amplitude{value_hint}")
        off = to_si(arglist[2], unit, f"{where}: offset") if len(arglist) == 3 else base
        if not f > 0:
            raise InputError(f"{where}: the frequency must be positive")
        if a == 0.0:
            raise InputError(f"{where}: the amplitude is 0; give a non-zero amplitude, or "
                             f"constant(V) for a held value")
        return qualified, sine(f, a, off)
    if func == "step":
        nargs(2, 2)
        t = _cli_quantity(arglist[0], "s", f"{where}: step time")
        v = to_si(arglist[1], unit, f"{where}: value{value_hint}")
        return qualified, step(t, v, initial=base)
    if func == "constant":
        nargs(1, 1)
        return qualified, constant(to_si(arglist[0], unit, f"{where}: value{value_hint}"))
    if func == "csv":
        nargs(2, 2)
        t, values = _read_csv_column(arglist[0].strip("\"'"), arglist[1].strip("\"'"), where)
        try:
            return qualified, sampled(t, values)
        except ValueError as err:
            raise InputError(f"{where}: {err}") from None
    raise InputError(f"{where}: unknown function {func}(); use sine, step, constant or csv")


def _read_csv_column(path: str, column: str, where: str) -> tuple[np.ndarray, np.ndarray]:
    try:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    except OSError as err:
        raise InputError(f"{where}: cannot read {path} ({err.strerror})") from None
    if len(rows) < 3:
        raise InputError(f"{where}: {path} needs a header and at least two rows")
    # a header may carry its unit, ``name [unit]`` (as simulate --csv writes it)
    header = [re.sub(r"\s*\[[^\]]*\]$", "", h.strip()) for h in rows[0]]
    if column not in header:
        raise InputError(f"{where}: {path} has no column {column!r} (columns: "
                         f"{', '.join(header)})")
    ti = header.index("t") if "t" in header else 0
    ci = header.index(column)
    try:
        data = np.array([[float(r[ti]), float(r[ci])] for r in rows[1:] if r], dtype=float)
    except (ValueError, IndexError):
        raise InputError(f"{where}: {path}: non-numeric or missing values") from None
    if data.size and not np.isfinite(data).all():
        row = int(np.argwhere(~np.isfinite(data))[0][0])
        raise InputError(f"{where}: {path}: line {row + 2}: not a finite number")
    return data[:, 0], data[:, 1]


def cmd_simulate(args: argparse.Namespace) -> int:
    """``hydrodesign simulate``."""
    from .core.simulate import simulate

    duration = _cli_quantity(args.duration, "s", "--duration")
    if not duration > 0:
        raise InputError(f"--duration {args.duration}: must be positive")
    progress = _Progress(12, "simulate")
    try:
        _, info, dae = _load(args)
        progress.step("loaded")
        names = None if args.output is None else [
            _name_of_kind(dae, n, None, "--output") for n in args.output]
        for s in args.input:  # refuse a bad spec before the trim
            parse_input_spec(dae, s)
        dae, x0, held = _initial_state(args, info, dae, progress)
        inputs = {**held, **dict(parse_input_spec(dae, s, held) for s in args.input)}
        t = np.linspace(0.0, duration, args.points)
        res = simulate(dae, t, inputs=inputs, x0=x0, progress=progress.fraction(2, 10),
                       chunks=10)
    finally:
        progress.close()
    if names is not None:
        missing = [n for n in names if n not in res]
        if missing:
            raise InputError(f"--output {missing[0]}: not a simulated signal (states, "
                             f"algebraic variables, inputs and outputs are)")
    shown = args.output or list(dict.fromkeys(
        [*inputs, *(v for v in dae.aliases.values() if v in res)]))[:6] or None
    print(f"{info.name}: simulated {duration:g} s ({args.points} samples)")
    for n in shown or list(res.signals)[:6]:
        unit = res.units.get(dae.canonical(n), "")
        print(f"  {n:<28} final {format_quantity(float(res[n][-1]), unit)}")
    if args.csv:
        res.to_csv(args.csv, args.output)  # the names as the user wrote them (aliases)
        _wrote(args.csv)
    if args.png:
        _save_png(lambda: res.plot(shown), args.png)
    return 0


def _initial_state(args: argparse.Namespace, info, dae, progress: _Progress):
    """(dae, x0, held inputs) of ``simulate``: the trimmed operating point, or with
    ``--from-rest`` every pressure state (unit Pa) at ``--pressures`` and every other state zero,
    overridden by the states of the model's [operating_point] and ``--at`` (its inputs held, its
    parameters set); ``--x0`` overrides states of either."""
    from .modelfile import resolve_values

    x0_given = resolve_values(dae, _parse_at(dae, args.x0, "--x0"), lambda n: f"--x0 {n}",
                              kinds=("state",))
    if args.pressures is not None and not args.from_rest:
        raise InputError(f"--pressures {args.pressures}: only with --from-rest (the trim "
                         f"sets the pressures otherwise)")
    if not args.from_rest:
        op = _operating_point(args, info, dae, progress)
        held = {n: float(v) for n, v in zip(dae.input_names, op.u, strict=True)}
        if not x0_given:
            return dae, op, held
        dae = dae.with_parameters(**{s.name: float(v) for s, v in
                                     zip(dae.parameters, op.p, strict=True)})
        return dae, {**dict(zip(dae.state_names, map(float, op.x), strict=True)),
                     **x0_given}, held
    at, _ = _trim_problem(args, info, dae)
    kinds = {n: dae.kind_of(n)[0] for n in at}
    dae = dae.with_parameters(**{n: v for n, v in at.items() if kinds[n] == "parameter"})
    pressure = _cli_quantity(args.pressures or "1 bar", "Pa", "--pressures")
    x0 = {s.name: pressure if s.unit == "Pa" else 0.0 for s in dae.states}
    x0.update({n: v for n, v in at.items() if kinds[n] == "state"})
    x0.update(x0_given)
    held = {n: float(v) for n, v in zip(dae.input_names, dae.u_default(), strict=True)}
    held.update({n: v for n, v in at.items() if kinds[n] == "input"})
    progress.step("initial state")
    return dae, x0, held


def cmd_report(args: argparse.Namespace) -> int:
    """``hydrodesign report``."""
    try:
        from .report import build_report
    except ImportError as err:
        raise InputError(f"report: the report module is not available ({err})") from None
    out = args.out or f"{Path(args.model).stem if args.model else 'default'}_report.pdf"
    if not out.lower().endswith(".pdf"):
        raise InputError(f"--out {out}: the report is a PDF; give a file name ending in .pdf")
    bar = Progress(1, "report")

    def progress(message: str, done: int, total: int) -> None:
        bar.update(done, message[:60], total=total)

    cache = {}
    if args.campaign:
        from .identification.campaign import read_campaign

        cache["campaign"] = read_campaign(args.campaign)
    try:
        if args.lines is None:
            path = build_report(args.model, out, progress=progress, cache=cache)
        else:
            from .report.document import render_report

            system, info, _ = _load(args)
            path = render_report(system, info, out, progress=progress, cache=cache)
    finally:
        bar.close()
    _wrote(str(path))
    return 0
