"""Compiled model functions (hydrodesign.core.compile): the compiled library evaluates the
model's equations as CasADi's virtual machine does, to rounding; it is built once and then
found in the cache, also when two processes build it at once; without a compiler, or with
``--no-compile``, the interpreted function is used."""

from __future__ import annotations

import logging
import multiprocessing
import os
import stat
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from hydrodesign.cli import _parser
from hydrodesign.core import compile as cc
from hydrodesign.modelfile import load_model

ROOT = Path(__file__).resolve().parents[1]
PEER = ROOT / "models" / "peer_hopsan.toml"


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    """One cache directory for the module (compiled libraries are not shared with the user's
    cache)."""
    return tmp_path_factory.mktemp("hydrodesign-cache")


def _model_function(dae) -> ca.Function:
    return dae.function([dae.f, dae.g, dae.h], "model")


def _point(dae, seed: int) -> list[np.ndarray]:
    """A state, algebraic, input and parameter point near the model's start values."""
    rng = np.random.default_rng(seed)
    x = dae.x_start() + 0.01 * dae.x_nominal() * rng.standard_normal(dae.x.numel())
    z = dae.z_start() + 0.01 * dae.z_nominal() * rng.standard_normal(dae.z.numel())
    u = dae.u_default() + 0.05 * rng.standard_normal(dae.u.numel())
    return [x, z, u, dae.p_values, np.array(0.37)]


@pytest.mark.parametrize("model", [None, PEER], ids=["default", "peer-lines"])
def test_compiled_equals_interpreted(model, cache):
    """f, g and h of the default model and of a model with lumped lines agree to rounding."""
    _, info = load_model(model, lines="lumped:4" if model else None)
    fun = _model_function(info.dae)
    fast = cc.compiled(fun, compile=True, cache=cache)
    assert fast is not fun and fast.class_name() == "External"
    for seed in range(3):
        args = _point(info.dae, seed)
        for a, b in zip(fun(*args), fast(*args), strict=True):
            a, b = np.array(a), np.array(b)
            assert np.all(np.abs(a - b) <= 1e-12 * np.maximum(np.abs(a), 1e-300))


def _counting_compiler(directory: Path) -> Path:
    """A ``cc`` that logs each compilation (not ``--version``) and runs gcc."""
    log = directory / "invocations.log"
    script = directory / "cc"
    script.write_text(f'#!/bin/sh\ncase "$*" in *--version*) ;; *) echo x >> "{log}";; esac\n'
                      f'exec gcc "$@"\n')
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script


def _square_sum(k: int) -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function(f"sq{k}", [x], [ca.sumsqr(x) * k])


def test_cache_hit_runs_no_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("CC", str(_counting_compiler(tmp_path)))
    fun = _square_sum(7)
    first = cc.library(fun, cache=tmp_path / "cache")
    second = cc.library(fun, cache=tmp_path / "cache")
    assert first == second
    assert (tmp_path / "invocations.log").read_text().count("x") == 1
    assert float(cc.compiled(fun, cache=tmp_path / "cache")([1.0, 2.0, 3.0])) == 7 * 14


def _build_in_child(cache: str, barrier) -> str:
    barrier.wait()
    path = cc.library(_square_sum(3), cache=cache)
    return str(path)


def test_two_processes_compile_at_once(tmp_path):
    """Two processes building the same library at the same moment both get a complete one,
    and no temporary file is left."""
    ctx = multiprocessing.get_context("fork")
    with ctx.Manager() as manager:
        barrier = manager.Barrier(2)
        with ctx.Pool(2) as pool:
            paths = pool.starmap(_build_in_child, [(str(tmp_path), barrier)] * 2)
    assert paths[0] == paths[1]
    assert [p.name for p in tmp_path.iterdir()] == [Path(paths[0]).name]
    assert float(ca.external("sq3", paths[0])([1.0, 1.0, 2.0])) == 18.0


def test_without_compiler_falls_back_with_one_warning(monkeypatch, caplog, tmp_path):
    monkeypatch.setenv("CC", "/nonexistent")
    monkeypatch.setattr(cc, "_warned", set())
    fun = _square_sum(5)
    with caplog.at_level(logging.WARNING, logger="hydrodesign"):
        first = cc.compiled(fun, cache=tmp_path)
        second = cc.compiled(fun, cache=tmp_path)
    assert first is fun and second is fun
    assert len(caplog.records) == 1 and "/nonexistent" in caplog.records[0].getMessage()
    assert "\n" not in caplog.records[0].getMessage()
    assert not list(tmp_path.iterdir())


def test_no_compile_switch(monkeypatch, tmp_path):
    monkeypatch.setenv(cc.NO_COMPILE_ENV, "0")  # restored after the test
    fun = _square_sum(2)
    assert cc.compiled(fun, compile=False, cache=tmp_path) is fun
    _parser().parse_args(["--no-compile", "info"])
    assert os.environ[cc.NO_COMPILE_ENV] == "1" and not cc.enabled()
    assert cc.compiled(fun, cache=tmp_path) is fun
    assert not list(tmp_path.iterdir())


def test_code_too_large_for_the_compiler_runs_interpreted(monkeypatch, caplog, tmp_path):
    """Generated code above MAX_CODE_BYTES is not handed to the compiler: the function runs
    interpreted, with one warning line naming the size, and nothing is left in the cache."""
    fun = _square_sum(4)
    monkeypatch.setattr(cc, "MAX_CODE_BYTES", len(cc.c_code(fun)) - 1)
    monkeypatch.setattr(cc, "_warned", set())
    monkeypatch.setenv("CC", "/nonexistent")  # a compiler run would fail differently
    with caplog.at_level(logging.WARNING, logger="hydrodesign"):
        assert cc.compiled(fun, cache=tmp_path) is fun
    assert len(caplog.records) == 1 and "MB" in caplog.records[0].getMessage()
    assert "MAX_CODE_BYTES" in caplog.records[0].getMessage()
    assert not list(tmp_path.iterdir())


def test_a_compiler_run_past_the_time_limit_runs_interpreted(monkeypatch, caplog, tmp_path):
    """A compiler that does not finish within COMPILE_TIMEOUT_S is stopped: the function runs
    interpreted with one warning line, and no library (nor a half-written one) is cached."""
    slow = tmp_path / "slowcc"
    slow.write_text('#!/bin/sh\n[ "$1" = --version ] && { echo "slowcc 1"; exit 0; }\n'
                    'sleep 30 &\nwait\n')  # a driver whose pass outlives the limit
    slow.chmod(0o755)
    cache = tmp_path / "cache"
    monkeypatch.setenv("CC", str(slow))
    monkeypatch.setattr(cc, "COMPILE_TIMEOUT_S", 0.5)
    monkeypatch.setattr(cc, "_warned", set())
    fun = _square_sum(6)
    with caplog.at_level(logging.WARNING, logger="hydrodesign"):
        assert cc.compiled(fun, cache=cache) is fun
    assert len(caplog.records) == 1 and "COMPILE_TIMEOUT_S" in caplog.records[0].getMessage()
    assert not cache.exists() or not list(cache.iterdir())
