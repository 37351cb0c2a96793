"""Population evaluators: map a fitness function over items, serially, on a process pool, or on Ray.

Every evaluator has ``map(fn, items) -> list`` returning ``[fn(x) for x in items]`` in the
order of ``items``, and ``submit(fn, item) -> Future`` for work that runs while the caller goes
on (the ecosystem's school during gestation). ``fn`` must be a module-level (importable) function and the items plain
values, because the process pool and Ray ship them to other processes; results therefore do
not depend on the evaluator (each call gets its own inputs, nothing is shared), which the
tests check.

Choices: the process pool uses the ``spawn`` start method (safe with torch, pybullet and
threads; ``fork`` after torch has started threads can deadlock) and is created lazily and
kept until :meth:`close` (or the ``with`` block ends), so a generational loop pays the
start-up once. Ray is imported only when a :class:`RayEvaluator` is built; ``ray.init`` is
called only if Ray is not already initialised (a local one gets this process's ``sys.path``
as its workers' ``PYTHONPATH``, as spawned pool workers do), and ``close`` shuts down only a
Ray that this evaluator started.
"""

from __future__ import annotations

import multiprocessing as mp
from abc import ABC, abstractmethod
import os
import sys
from concurrent.futures import Future, ProcessPoolExecutor
from typing import Any, Callable, Iterable, Sequence

__all__ = ["Evaluator", "SerialEvaluator", "ProcessPoolEvaluator", "RayEvaluator",
           "make_evaluator", "BACKENDS"]

BACKENDS = ("local", "ray")


class Evaluator(ABC):
    """Base class: ``map(fn, items)`` in order; usable as a context manager."""

    @abstractmethod
    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list:
        """``[fn(x) for x in items]``, in the order of ``items``."""

    def submit(self, fn: Callable[[Any], Any], item: Any) -> Future:
        """Start ``fn(item)`` and return a :class:`concurrent.futures.Future` of its result
        (this base runs it now, in this process; pools run it on a worker)."""
        fut: Future = Future()
        try:
            fut.set_result(fn(item))
        except BaseException as e:  # noqa: BLE001 - handed to the caller through the future
            fut.set_exception(e)
        return fut

    def close(self) -> None:
        """Release worker processes (no-op for the serial evaluator)."""

    def __enter__(self) -> "Evaluator":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SerialEvaluator(Evaluator):
    """Evaluate in this process, one item after another."""

    workers = 1

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list:
        return [fn(x) for x in items]

    def __repr__(self) -> str:
        return "SerialEvaluator()"


class ProcessPoolEvaluator(Evaluator):
    """Evaluate on ``workers`` local processes (``concurrent.futures``, spawn context)."""

    def __init__(self, workers: int) -> None:
        if isinstance(workers, bool) or not isinstance(workers, int):
            raise TypeError(f"workers must be an int >= 1, got {workers!r}")
        if workers < 1:
            raise ValueError(f"workers must be >= 1, got {workers}")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def _executor(self) -> ProcessPoolExecutor:
        if self._pool is None:
            self._pool = ProcessPoolExecutor(max_workers=self.workers,
                                             mp_context=mp.get_context("spawn"))
        return self._pool

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list:
        items = list(items)
        if not items:
            return []
        chunk = max(1, len(items) // (4 * self.workers))
        return list(self._executor().map(fn, items, chunksize=chunk))

    def submit(self, fn: Callable[[Any], Any], item: Any) -> Future:
        return self._executor().submit(fn, item)

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def __del__(self) -> None:  # best effort; explicit close() is preferred
        try:
            self.close()
        except Exception:  # pragma: no cover
            pass

    def __repr__(self) -> str:
        return f"ProcessPoolEvaluator(workers={self.workers})"


def _import_ray() -> Any:
    try:
        import ray  # noqa: PLC0415
    except ImportError as e:
        raise ImportError(
            "the 'ray' backend needs the ray package, which is not importable here "
            f"({e}); install it with `pip install 'robosphere[ray]'` or use backend='local'"
        ) from e
    return ray


class RayEvaluator(Evaluator):
    """Evaluate as Ray tasks, on a local Ray (``num_cpus``) or a cluster (``address``)."""

    def __init__(self, num_cpus: int | None = None, address: str | None = None) -> None:
        if num_cpus is not None and (isinstance(num_cpus, bool) or not isinstance(num_cpus, int)
                                     or num_cpus < 1):
            raise ValueError(f"num_cpus must be None or an int >= 1, got {num_cpus!r}")
        self._ray = _import_ray()
        self.workers = num_cpus
        self.address = address
        self._started = False
        if not self._ray.is_initialized():
            kw: dict[str, Any] = {"ignore_reinit_error": True, "log_to_driver": False,
                                  "include_dashboard": False}
            if address is not None:
                kw["address"] = address
            else:
                if num_cpus is not None:
                    kw["num_cpus"] = num_cpus
                # Like the spawn pool, local workers see this process's import path, so
                # functions from modules found through sys.path (scripts, tests) resolve.
                path = os.pathsep.join(p for p in sys.path if p)
                kw["runtime_env"] = {"env_vars": {"PYTHONPATH": path}}
            self._ray.init(**kw)
            self._started = True
        self._remote_cache: dict[Callable, Any] = {}

    def _remote(self, fn: Callable) -> Any:
        r = self._remote_cache.get(fn)
        if r is None:
            r = self._ray.remote(_call)
            self._remote_cache[fn] = r
        return r

    def map(self, fn: Callable[[Any], Any], items: Iterable[Any]) -> list:
        items = list(items)
        if not items:
            return []
        remote = self._remote(fn)
        fn_ref = self._ray.put(fn)
        return self._ray.get([remote.remote(fn_ref, x) for x in items])

    def submit(self, fn: Callable[[Any], Any], item: Any) -> Future:
        return self._remote(fn).remote(self._ray.put(fn), item).future()

    def close(self) -> None:
        if self._started and self._ray.is_initialized():
            self._ray.shutdown()
        self._started = False

    def __repr__(self) -> str:
        return f"RayEvaluator(num_cpus={self.workers}, address={self.address!r})"


def _call(fn: Callable[[Any], Any], x: Any) -> Any:
    return fn(x)


def make_evaluator(backend: str = "local", workers: int = 1,
                   address: str | None = None) -> Evaluator:
    """An evaluator for ``backend`` ("local" or "ray") with ``workers`` processes.

    ``local`` with ``workers == 1`` is :class:`SerialEvaluator`, with ``workers > 1`` a
    :class:`ProcessPoolEvaluator`; ``ray`` is a :class:`RayEvaluator` with ``num_cpus=workers``
    (ignored when ``address`` names a running cluster). Raises ``ValueError`` for an unknown
    backend or ``workers < 1`` and ``ImportError`` when ray is asked for but not importable.
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if isinstance(workers, bool) or not isinstance(workers, int):
        raise TypeError(f"workers must be an int >= 1, got {workers!r}")
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if backend == "ray":
        return RayEvaluator(num_cpus=workers, address=address)
    if workers == 1:
        return SerialEvaluator()
    return ProcessPoolEvaluator(workers)

