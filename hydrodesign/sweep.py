"""Parameter sweeps and Monte-Carlo runs of pure functions, serially or on dask.distributed.

``sweep(fn, grid)`` evaluates ``fn(point)`` for every parameter point (a ``dict``) of ``grid`` and
returns the results **in the order of the grid**, whichever worker computed them and in
whichever order they finished. Where the points run:

- ``scheduler="local"`` (the default, unless :func:`using` set another): a
  ``distributed.LocalCluster`` of ``workers`` single-threaded worker *processes* (default: as
  many as there are CPUs, at most one per point), started for this sweep and closed after it;
- ``scheduler="tcp://host:port"`` (any dask scheduler address): an existing cluster, through a
  ``distributed.Client`` that is closed after the sweep (the cluster keeps running);
- ``scheduler=<distributed.Client>``: that client, left open;
- ``scheduler="serial"``: a plain loop in this process (no dask at all).

Identical results to a serial run follow from three rules, which :func:`sweep` enforces or
provides: ``fn`` is pure (its result depends on the point only); every random number comes from
a seed carried *in the point* — ``sweep(..., seed=S)`` adds to point ``i`` the key ``"seed"``, the
``i``-th child of ``numpy.random.SeedSequence(S)`` (independent streams, independent of the
scheduler and of the number of workers) —; and expensive set-up shared by the points of one
worker is memoised with :func:`cached`, whose factory must itself be deterministic.

``fn`` is shipped to the workers with cloudpickle (once per sweep, unpickled once per worker); a
function defined in a script the workers cannot import (a study in ``studies/``, loaded by
path, or ``__main__``) is pickled by value. Progress is a
tqdm bar on stderr (shown when stderr is a terminal). A failing point raises :class:`SweepError`
naming the point.
"""

from __future__ import annotations

import contextlib
import importlib.machinery
import logging
import os
import sys
import threading
from collections.abc import Callable, Iterator, Mapping, Sequence
from typing import Any

import numpy as np

from .errors import InputError

Point = dict[str, Any]

#: schedulers that are not addresses
SERIAL, LOCAL = "serial", "local"

_defaults: dict[str, Any] = {"scheduler": None, "workers": None}
_cache: dict[Any, Any] = {}
_cache_lock = threading.Lock()


class SweepError(RuntimeError):
    """A point of a sweep failed; the message names the point and the original error."""


@contextlib.contextmanager
def using(scheduler: Any = None, workers: int | None = None) -> Iterator[None]:
    """Within the block, sweeps called with ``scheduler=None`` / ``workers=None`` use these
    (how ``hydrodesign study --scheduler ADDRESS`` reaches the sweeps inside a study)."""
    saved = dict(_defaults)
    _defaults.update(scheduler=scheduler, workers=workers)
    try:
        yield
    finally:
        _defaults.update(saved)


def cached(key: Any, factory: Callable[[], Any]) -> Any:
    """``factory()`` computed once per process (per dask worker, or once in a serial run) and
    kept under ``key``; for set-up shared by the points (loading a model, flattening a system).
    ``factory`` must be deterministic, or the results would depend on the worker."""
    with _cache_lock:
        if key not in _cache:
            _cache[key] = factory()
        return _cache[key]


def with_seeds(grid: Sequence[Mapping[str, Any]], seed: int) -> list[Point]:
    """``grid`` with a key ``"seed"`` added to each point: the ``i``-th child of
    ``numpy.random.SeedSequence(seed)`` as an integer (use ``numpy.random.default_rng(point
    ["seed"])``). Child streams are statistically independent (NumPy's ``SeedSequence.spawn``)."""
    children = np.random.SeedSequence(seed).spawn(len(grid))
    out = []
    for i, (point, child) in enumerate(zip(grid, children, strict=True)):
        if "seed" in point:
            raise InputError(f"sweep grid point {i} already has a 'seed'; pass seed=None")
        out.append({**point, "seed": int(child.generate_state(2, np.uint64)[0])})
    return out


def grid_product(**axes: Sequence[Any]) -> list[Point]:
    """The full factorial grid of the named axes, the last axis varying fastest
    (``grid_product(a=[1, 2], b=[3, 4])`` → a=1,b=3; a=1,b=4; a=2,b=3; a=2,b=4)."""
    points: list[Point] = [{}]
    for name, values in axes.items():
        values = list(values)
        if not values:
            raise InputError(f"sweep axis {name!r} has no values")
        points = [{**p, name: v} for p in points for v in values]
    return points


def sweep(fn: Callable[[Point], Any], grid: Sequence[Mapping[str, Any]],
          scheduler: Any = None, workers: int | None = None, progress: bool = True,
          seed: int | None = None, desc: str = "sweep") -> list[Any]:
    """``[fn(point) for point in grid]``, computed serially or on dask.distributed (see the
    module docstring for ``scheduler``); the results are in grid order.

    ``workers`` sizes a local cluster (ignored for an address or a client); ``seed`` adds a
    per-point ``"seed"`` (:func:`with_seeds`); ``progress`` shows a tqdm bar titled ``desc``.
    Raises :class:`SweepError` for a failing point and
    :class:`~hydrodesign.errors.InputError` for a bad scheduler or worker count.
    """
    points = [dict(p) for p in grid]
    if seed is not None:
        points = with_seeds(points, seed)
    scheduler = _defaults["scheduler"] if scheduler is None else scheduler
    workers = _defaults["workers"] if workers is None else workers
    scheduler = LOCAL if scheduler is None else scheduler
    if workers is not None and (not isinstance(workers, int) or workers < 1):
        raise InputError(f"sweep: workers must be a positive integer, not {workers!r}")
    if not points:
        return []
    bar = _bar(len(points), desc, progress)
    try:
        if isinstance(scheduler, str) and scheduler == SERIAL:
            return _serial(fn, points, bar)
        with _client(scheduler, workers, len(points)) as client:
            return _distributed(client, fn, points, bar)
    finally:
        bar.close()


class _Quiet:
    """The progress of a sweep that shows none."""

    def step(self, what: str) -> None:
        pass

    def close(self) -> None:
        pass


def _bar(total: int, desc: str, enabled: bool):
    """The sweep's progress over its points (:class:`hydrodesign.progress.Progress`)."""
    from .progress import Progress

    return Progress(total, desc) if enabled else _Quiet()


def _failed(i: int, point: Point, err: BaseException) -> SweepError:
    shown = ", ".join(f"{k}={v!r}" for k, v in point.items())
    return SweepError(f"sweep point {i} ({shown}) failed: {type(err).__name__}: {err}")


def _serial(fn: Callable[[Point], Any], points: list[Point], bar) -> list[Any]:
    out = []
    for i, point in enumerate(points):
        try:
            out.append(fn(point))
        except Exception as err:
            raise _failed(i, point, err) from err
        bar.step(f"point {i + 1} done")
    return out


@contextlib.contextmanager
def _client(scheduler: Any, workers: int | None, n_points: int) -> Iterator[Any]:
    """A dask client for ``scheduler``: a fresh local cluster, an address, or a given client."""
    try:
        import distributed
    except ImportError as err:  # pragma: no cover - a declared dependency
        raise InputError("sweep: dask.distributed is not installed (pip install distributed); "
                         "use scheduler='serial'") from err
    if isinstance(scheduler, distributed.Client):
        yield scheduler
        return
    if not isinstance(scheduler, str) or not scheduler.strip():
        raise InputError(f"sweep: scheduler must be 'serial', 'local', a dask scheduler "
                         f"address or a distributed.Client, not {scheduler!r}")
    if scheduler == LOCAL:
        n = workers or max(1, min(os.cpu_count() or 1, n_points))
        cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                           dashboard_address=None, silence_logs=logging.ERROR)
        try:
            with distributed.Client(cluster) as client:
                yield client
        finally:
            cluster.close()
        return
    try:
        client = distributed.Client(scheduler, timeout="10s")
    except (OSError, TimeoutError, ValueError) as err:
        raise InputError(f"sweep: cannot reach the dask scheduler at {scheduler!r} "
                         f"({type(err).__name__}: {err})") from err
    try:
        yield client
    finally:
        client.close()


def _payload(fn: Callable) -> bytes:
    """``fn`` cloudpickled, its module by value when the workers cannot import it (a script
    loaded from a path, ``__main__``); a search of sys.path, not of sys.modules, decides."""
    import cloudpickle

    name = getattr(fn, "__module__", None) or ""
    module = sys.modules.get(name)
    by_value = (module is not None and name not in ("__main__", "builtins")
                and importlib.machinery.PathFinder.find_spec(name.partition(".")[0]) is None)
    if by_value:
        cloudpickle.register_pickle_by_value(module)
    try:
        return cloudpickle.dumps(fn)
    finally:
        if by_value:
            cloudpickle.unregister_pickle_by_value(module)


def _call(payload: bytes, point: Point) -> Any:
    """Run on a worker: the function of ``payload`` (unpickled once per process) at ``point``."""
    import hashlib
    import pickle

    key = ("sweep-fn", hashlib.sha256(payload).hexdigest())
    return cached(key, lambda: pickle.loads(payload))(point)


#: how long, in seconds, a sweep waits for a result before it asks whether its pool still has
#: workers: a pool whose worker processes are all gone never completes a future
POOL_CHECK_S = 30.0


def _distributed(client, fn: Callable[[Point], Any], points: list[Point], bar) -> list[Any]:
    """The points on ``client``'s workers, in the order they finish. A pool that has lost
    every worker (killed, out of memory) is told on stderr, and the points it has not
    finished are computed here, serially, instead of waiting for ever."""
    import distributed

    payload = _payload(fn)
    tag = os.urandom(4).hex()
    futures = [client.submit(_call, payload, point, key=f"sweep-{tag}-point-{i}", pure=False)
               for i, point in enumerate(points)]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list[Any] = [None] * len(points)
    pending = set(futures)
    try:
        while pending:
            try:
                done, pending = distributed.wait(list(pending), timeout=POOL_CHECK_S,
                                                 return_when="FIRST_COMPLETED")
            except (TimeoutError, distributed.TimeoutError):
                if client.scheduler_info().get("workers"):
                    continue
                left = sorted(index[f.key] for f in pending)
                print(f"sweep: the worker pool has no workers left; computing the {len(left)} "
                      f"remaining points here", file=sys.stderr, flush=True)
                for i, value in zip(left, _serial(fn, [points[i] for i in left], bar),
                                    strict=True):
                    results[i] = value
                break
            for future in done:
                i = index[future.key]
                if future.status == "error":
                    err = future.exception()
                    raise _failed(i, points[i], err) from err
                results[i] = future.result()
                bar.step("a point done")
    finally:
        client.cancel(futures)
    return results
