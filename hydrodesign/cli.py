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
(:mod:`hydrodesign.io`). Long work shows a tqdm progress bar on stderr (when it is a terminal).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import tempfile
import threading
from collections.abc import Iterator, Sequence
from pathlib import Path

from .errors import InputError

PROG = "hydrodesign"


# ---- argument parsing ------------------------------------------------------------------------
class _Parser(argparse.ArgumentParser):
    """argparse that raises InputError (one line) instead of printing usage and exiting."""

    def error(self, message: str):  # type: ignore[override]
        command = self.prog.removeprefix(PROG).strip()
        raise InputError(f"{command + ': ' if command else ''}{message} "
                         f"(see `{self.prog} --help`)")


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

    parents = {"common": common, "model": model, "at": at, "lines": lines}
    for module in _command_modules():
        module.register(sub, parents)
    return parser


#: The commands listed first in ``--help``, in this order; the others follow by name.
_FIRST = ("info", "trim", "linearize", "bode", "simulate", "report")


def _command_modules() -> list:
    """The sub-commands: every module in ``hydrodesign/commands/`` with
    ``register(subparsers, parents)``, where ``parents`` holds the shared argument groups
    ``common`` (--debug), ``model`` (MODEL), ``at`` (--at) and ``lines`` (--lines). Each sets
    ``func`` on its parser; :mod:`hydrodesign.commands.shared` holds the steps they share."""
    import importlib
    import pkgutil

    from . import commands

    names = sorted((m.name for m in pkgutil.iter_modules(commands.__path__)),
                   key=lambda n: (_FIRST.index(n) if n in _FIRST else len(_FIRST), n))
    modules = [importlib.import_module(f"{commands.__name__}.{n}") for n in names]
    return [m for m in modules if hasattr(m, "register")]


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
    status as the exit status. A run that a signal ended ignores further SIGINT, SIGTERM and
    SIGHUP while it exits: CPython runs a signal's Python handler at the next bytecode, so a
    late KeyboardInterrupt (a solver's pending report of the interrupt) could otherwise replace
    the SystemExit while it unwinds through ``runpy`` and end the process by the signal itself
    (status −2) instead of 130; one that surfaces after main's boundary also exits 130."""
    try:
        status = main()
        if status >= 128:
            _ignore_signals()
    except KeyboardInterrupt:
        status = 128 + signal.SIGINT
        _ignore_signals()
    raise SystemExit(status)


def _ignore_signals() -> None:
    """SIGINT, SIGTERM and SIGHUP ignored from here on (a process that is already ending)."""
    if threading.current_thread() is threading.main_thread():
        for name in ("SIGINT", "SIGTERM", "SIGHUP"):
            if hasattr(signal, name):
                signal.signal(getattr(signal, name), signal.SIG_IGN)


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
