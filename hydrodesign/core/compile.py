"""CasADi functions compiled to machine code, cached on disk.

:func:`compiled` takes a :class:`casadi.Function`, writes its C code (CasADi's
``CodeGenerator``), compiles that with the system C compiler into a shared library and loads it
with :func:`casadi.external`: the same function, evaluated by machine code instead of CasADi's
virtual machine, to rounding.

- Compiler: ``$CC`` (default ``cc``), flags :data:`FLAGS` (``-O1``: of -O1, -O2 and -O3 the one
  with the least compile time at equal run time on the project's models, see
  ``benchmarks/README.md``) plus ``-fPIC -shared``.
- Cache: ``$HYDRODESIGN_CACHE``, else ``$XDG_CACHE_HOME/hydrodesign``, else
  ``~/.cache/hydrodesign`` (or the ``cache`` argument); one library per SHA-256 of the generated
  code, the compiler's identity and the flags, so a model is compiled once per machine. The
  library is written under a temporary name in the cache directory and renamed into place
  (:func:`os.replace`, atomic), so processes compiling the same function at once never load a
  half-written file.
- Interpreted on purpose: ``compile=False``, or the environment variable
  ``HYDRODESIGN_NO_COMPILE=1`` (set by ``hydrodesign --no-compile``, inherited by worker
  processes). Without a working compiler the function is returned as it is, with one warning
  line (logger ``hydrodesign``) per process.
"""

from __future__ import annotations

import functools
import hashlib
import logging
import os
import shlex
import shutil
import signal
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

from ..io import atomic_path

#: optimisation flags of the generated code (see the module docstring)
FLAGS: tuple[str, ...] = ("-O1",)
#: environment variable that switches compilation off (``1``) for this and child processes
NO_COMPILE_ENV = "HYDRODESIGN_NO_COMPILE"
#: environment variable naming the cache directory
CACHE_ENV = "HYDRODESIGN_CACHE"
#: generated C above this size [bytes] is not compiled (the function runs interpreted, with the
#: warning line): the C compiler's time and memory grow faster than the code, and the BDF2
#: stretch of a model with hundreds of states (six legs with modal lines) is tens of megabytes
MAX_CODE_BYTES = 8_000_000
#: a compiler run longer than this [s] is stopped and the function runs interpreted
COMPILE_TIMEOUT_S = 300.0

_LOG = logging.getLogger("hydrodesign")
_loaded: dict[Path, ca.Function] = {}
_warned: set[str] = set()


class CompileError(RuntimeError):
    """The C compiler is missing or failed on the generated code."""


def enabled() -> bool:
    """Whether functions are compiled by default (``HYDRODESIGN_NO_COMPILE`` not set)."""
    return os.environ.get(NO_COMPILE_ENV, "") in ("", "0")


def disable() -> None:
    """Evaluate interpreted from now on, in this process and the processes it starts."""
    os.environ[NO_COMPILE_ENV] = "1"


def cache_dir(cache: str | os.PathLike[str] | None = None) -> Path:
    """The directory of the compiled libraries (see the module docstring)."""
    if cache is not None:
        return Path(cache)
    if os.environ.get(CACHE_ENV):
        return Path(os.environ[CACHE_ENV])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "hydrodesign"


def compiler() -> list[str]:
    """The compiler command: ``$CC`` split as a shell would, default ``cc``."""
    return shlex.split(os.environ.get("CC") or "cc")


@functools.lru_cache(maxsize=8)
def _identity(command: tuple[str, ...]) -> str:
    """The compiler's resolved path and first ``--version`` line (part of the cache key);
    raises :class:`CompileError` if it does not run."""
    path = shutil.which(command[0])
    if path is None:
        raise CompileError(f"C compiler '{command[0]}' not found")
    try:
        proc = subprocess.run([path, *command[1:], "--version"], capture_output=True,
                              text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as err:
        raise CompileError(f"C compiler '{path}' does not run: {err}") from None
    if proc.returncode != 0:
        raise CompileError(f"C compiler '{path}' does not run: {proc.stderr.strip()[:200]}")
    return f"{path} {' '.join(command[1:])} {proc.stdout.splitlines()[0] if proc.stdout else ''}"


def c_code(fun: ca.Function) -> str:
    """The C source of ``fun`` (CasADi ``CodeGenerator``, no header), independent of where it
    is written."""
    gen = ca.CodeGenerator("hydrodesign_model.c", {"with_header": False})
    gen.add(fun)
    return gen.dump()


def library(fun: ca.Function, cache: str | os.PathLike[str] | None = None,
            flags: tuple[str, ...] = FLAGS) -> Path:
    """The shared library of ``fun`` in the cache, compiled if it is not there yet; raises
    :class:`CompileError` without a working compiler."""
    code = c_code(fun)
    if len(code) > MAX_CODE_BYTES:
        raise CompileError(f"the generated code of {fun.name()} is {len(code) / 1e6:.1f} MB, "
                           f"above the {MAX_CODE_BYTES / 1e6:g} MB the compiler is given "
                           f"(hydrodesign.core.compile.MAX_CODE_BYTES)")
    command = compiler()
    key = hashlib.sha256("\0".join([code, _identity(tuple(command)), *flags]).encode())
    directory = cache_dir(cache)
    target = directory / f"{fun.name()}_{key.hexdigest()[:32]}.so"
    if target.exists():
        return target
    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="hydrodesign-cc-") as work:
        source = Path(work) / "hydrodesign_model.c"
        source.write_text(code, encoding="utf-8")
        with atomic_path(target) as tmp:
            returncode, stderr = _run_compiler(
                [*command, *flags, "-fPIC", "-shared", "-o", str(tmp), str(source), "-lm"],
                fun.name())
            if returncode != 0:
                raise CompileError(f"{' '.join(command)} failed on the code of "
                                   f"{fun.name()}: {stderr.strip()[:300]}")
    return target


def _run_compiler(argv: list[str], name: str) -> tuple[int, str]:
    """(exit status, stderr) of the compiler ``argv``, run in its own process group so that a
    run past :data:`COMPILE_TIMEOUT_S` is stopped with the passes it started (the driver's
    ``cc1``, ``as``, ``ld``), which would otherwise keep running and hold its output open."""
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        _, stderr = proc.communicate(timeout=COMPILE_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise CompileError(f"{argv[0]} ran longer than {COMPILE_TIMEOUT_S:g} s on the code of "
                           f"{name} (hydrodesign.core.compile.COMPILE_TIMEOUT_S)") from None
    except BaseException:  # an interrupt: the compiler's passes stop with the run
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        raise
    return proc.returncode, stderr


def compiled(fun: ca.Function, compile: bool | None = None,
             cache: str | os.PathLike[str] | None = None,
             flags: tuple[str, ...] = FLAGS) -> ca.Function:
    """``fun`` as compiled machine code (:func:`casadi.external` on the cached library);
    ``fun`` itself when ``compile`` is False (default: :func:`enabled`) or when no compiler
    works (one warning line)."""
    if not (enabled() if compile is None else compile):
        return fun
    try:
        path = library(fun, cache, flags)
    except CompileError as err:
        if str(err) not in _warned:
            _warned.add(str(err))
            _LOG.warning("hydrodesign: warning: %s; evaluating interpreted", err)
        return fun
    if path not in _loaded:
        _loaded[path] = ca.external(fun.name(), str(path))
    return _loaded[path]
