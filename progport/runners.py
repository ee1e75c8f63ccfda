"""Where units of work run (work pools): in this process, in a local process pool, or on a Ray cluster.

A *unit* is one self-contained piece of work with its own seed (an oracle attempt, an evaluation
episode, later a whole training of ``progport experiment``): ``fn(unit)`` depends on nothing but
``unit``, so the results are the same wherever and in whatever order the units run. Callers merge
them in unit order (demos by seed, scores by seed), which makes every pool's output
byte-identical.

``WorkPool.map(fn, units)`` keeps a bounded number of units in flight, pulls the next unit from the
(lazy) iterable only when a slot frees up, and yields ``(unit, result)`` as each one finishes, so a
caller can stream results to disk and stop early (``break``, or closing the generator, cancels what
is still in flight). Results come back to this process: workers write nothing into output folders,
so a worker that dies leaves no partial file, and whoever consumes the stream writes atomically.

- ``local`` with one worker runs the units in this process, one by one (no pool).
- ``local`` with N workers: a ``concurrent.futures.ProcessPoolExecutor`` (spawned processes); a
  worker that dies (killed, out of memory) breaks the pool, which is rebuilt; the units that were
  in flight then rerun one at a time, and one that kills its worker alone is retried ``retries`` times.
  Workers end themselves within a second of the parent's death, even by kill -9 (no orphans).
- ``ray``: Ray tasks (``pip install 'progport[ray]'``), joining ``address`` (or ``$RAY_ADDRESS``),
  else a local Ray instance of ``workers`` CPUs; Ray re-runs a task whose worker died
  (``max_retries``). An exception raised by ``fn`` itself is never retried: it reaches the caller
  as raised. Ray is imported only here, only when this pool is opened.

This module imports no progport layer (it sits beside ``progport.errors`` and ``progport.io``). It was
``progport.executors`` (``Executor``, ``PoolExecutor``, ``RayExecutor``, ``ExecutorConfig``,
``open_executor``), which stays as a deprecated alias: "executor" is the program executor's name
(``progport.dsl.executor.ProgramExecutor``). The CLI keeps its ``--executor local|ray`` flag.
"""

from __future__ import annotations

import collections
import concurrent.futures as cf
import contextlib
import importlib.util
import itertools
import logging
import multiprocessing
import os
import re
import signal
import socket
from collections.abc import Callable, Generator, Iterable
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, replace
from types import TracebackType
from typing import Any, Generic, TypeVar

from progport.errors import ConfigError, ProgportError
from progport.signals import kept_handlers

KINDS = ("local", "ray")
ADDRESS_ENV = "RAY_ADDRESS"
RAY_RANGE = (2, 9), (3, 0)  # pyproject.toml's extra: ray>=2.9,<3
INSTALL_HINT = "pip install 'progport[ray]'"

U = TypeVar("U")
R = TypeVar("R")


class WorkerLost(ProgportError):
    """A unit's worker process died more often than the pool retries."""


@dataclass(frozen=True)
class Resources:
    """What one unit needs on a Ray node (ignored by the local pools): CPUs and GPUs."""

    cpus: float = 1.0
    gpus: float = 0.0


# processes of one pool (progport.core.limits.MAX_WORKERS; a helper imports no layer)
MAX_WORKERS = 256


@dataclass(frozen=True)
class PoolConfig:
    """Which pool (``--executor``) and how wide: ``workers`` units at a time (None: 1 locally, every CPU of a joined cluster)."""

    kind: str = "local"
    workers: int | None = None
    address: str | None = None  # a Ray cluster (None: $RAY_ADDRESS, else a local instance)
    retries: int = 3  # runs of a unit again after its worker died

    def check(self) -> None:
        """Refuse bad values before any work: unknown kind, no workers, ray missing, an address without ray or unreachable."""
        if self.kind not in KINDS:
            raise ConfigError(f"unknown executor {self.kind!r} (valid: {', '.join(KINDS)})")
        if self.workers is not None and self.workers < 1:
            raise ConfigError(f"--workers must be at least 1, got {self.workers}")
        if self.workers is not None and self.workers > MAX_WORKERS:
            raise ConfigError(f"--workers must be at most {MAX_WORKERS}, got {self.workers}")
        if self.retries < 0:
            raise ConfigError(f"retries must be at least 0, got {self.retries}")
        if self.kind == "local" and self.address is not None:
            raise ConfigError("--ray-address needs --executor ray")
        if self.kind == "ray":
            check_ray()
            if self.ray_address is not None:
                check_reachable(self.ray_address)

    @property
    def ray_address(self) -> str | None:
        """The cluster to join: ``address``, else ``$RAY_ADDRESS``, else None (a local instance)."""
        return self.address or os.environ.get(ADDRESS_ENV) or None


def check_ray() -> None:
    """ConfigError (one line, with the install command) unless a supported Ray is importable."""
    from importlib import metadata

    if importlib.util.find_spec("ray") is None:
        raise ConfigError(f"--executor ray needs Ray, which is not installed: {INSTALL_HINT}")
    try:
        version = metadata.version("ray")
    except metadata.PackageNotFoundError:  # importable without metadata (a source checkout): trust it
        return
    from packaging.version import InvalidVersion, Version

    try:
        parsed = Version(version)
    except InvalidVersion:
        return
    low, high = RAY_RANGE
    if not (Version(".".join(map(str, low))) <= parsed < Version(".".join(map(str, high)))):
        raise ConfigError(
            f"--executor ray supports ray >=2.9,<3, but ray {version} is installed: {INSTALL_HINT}"
        )


def check_reachable(address: str, timeout: float = 5.0) -> None:
    """ConfigError at once when a ``HOST:PORT`` (or ``ray://HOST:PORT``) address accepts no connection.

    ``ray.init`` would retry for minutes; other address forms (``auto``) are left to Ray.
    """
    found = re.fullmatch(r"(?:ray://)?\[?([^\]/]+?)\]?:(\d+)", address.strip())
    if found is None:
        return
    host, port = found.group(1), int(found.group(2))
    try:
        with socket.create_connection((host, port), timeout=timeout):
            pass
    except OSError as err:
        reason = err.strerror or type(err).__name__
        raise ConfigError(
            f"--ray-address {address}: nothing answers at {host}:{port} ({reason}); "
            "is the cluster up (`ray start --head`), and is this its address?"
        ) from None


class WorkPool(Generic[U, R]):
    """Runs ``fn`` over units; see the module docstring. Use as a context manager (``close`` at the end)."""

    kind = "serial"

    @property
    def slots(self) -> int:
        """How many units run at once."""
        return 1

    def map(
        self,
        fn: Callable[[U], R],
        units: Iterable[U],
        *,
        in_flight: int | None = None,
        resources: Resources | None = None,
    ) -> Generator[tuple[U, R], None, None]:
        """``(unit, fn(unit))`` for every unit, as each finishes; at most ``in_flight`` (default ``2 * slots``) at once."""
        for unit in units:
            yield unit, fn(unit)

    def close(self) -> None:
        """Stop every worker (units still running are abandoned: they write nothing)."""

    def __enter__(self) -> WorkPool[U, R]:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.close()


@dataclass(frozen=True)
class _Entry(Generic[U]):
    """A unit the pool holds: its submission order and how often its worker died while it ran alone."""

    order: int
    unit: U
    deaths: int = 0


PARENT_POLL_S = 0.25  # how often a pool worker checks that the process that started it is alive
IDLE_EXIT_S = 10.0  # how long an idle pool worker gets to exit on its own when the pool closes


def _quiet_worker(parent: int | None = None) -> None:
    """Pool worker setup: Ctrl-C is the parent's to handle (it stops the workers itself), and the worker
    ends itself soon after its parent (pid ``parent``) dies, even by kill -9 (``_exit_with_parent``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _end_worker)
    if parent is not None:
        _exit_with_parent(parent)


def _end_worker(signum: int, _frame: object) -> None:
    """SIGTERM (a pool closed with units still running): end now, but first unlink the named semaphores
    this worker made (tqdm's lock, made by sentence-transformers), which the default action would leak."""
    from multiprocessing import util

    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # a second SIGTERM would cut the unlinking short
    util._run_finalizers(0)  # type: ignore[attr-defined]  # a worker's normal exit runs it (no public API)
    os._exit(128 + signum)


def _exit_with_parent(parent: int) -> None:
    """End this process when ``parent`` is no longer its parent (it died and this one was re-parented).

    A daemon thread polls ``os.getppid()`` (any POSIX system: a dying process's children are
    re-parented at once, so a changed parent means a dead one). Not ``PR_SET_PDEATHSIG``: it fires
    when the *thread* that started the worker ends, which need not be the parent's main thread.
    """
    import threading
    import time

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(PARENT_POLL_S)
        os._exit(1)  # nobody is left to give a result to; exit now, skipping cleanup handlers

    threading.Thread(target=watch, name="progport-parent-watch", daemon=True).start()


class ProcessPool(WorkPool[U, R]):
    """``workers`` spawned processes on this machine; a dead worker's units are retried on a fresh pool."""

    kind = "local"

    def __init__(self, workers: int, retries: int = 3, start_method: str = "spawn") -> None:
        self.workers = workers
        self.retries = retries
        self._context = multiprocessing.get_context(start_method)
        self._pool: cf.ProcessPoolExecutor | None = None

    @property
    def slots(self) -> int:
        return self.workers

    def _live_pool(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            self._pool = cf.ProcessPoolExecutor(
                self.workers, mp_context=self._context, initializer=_quiet_worker, initargs=(os.getpid(),)
            )
        return self._pool

    def map(
        self,
        fn: Callable[[U], R],
        units: Iterable[U],
        *,
        in_flight: int | None = None,
        resources: Resources | None = None,
    ) -> Generator[tuple[U, R], None, None]:
        """As ``WorkPool.map``; after a worker death the units that were in flight rerun one at a time.

        A pool that breaks cannot say which unit killed it (a finished unit's result may be lost with
        it), so a death is charged to a unit only when it was the one unit in flight.
        """
        limit = max(1, in_flight or 2 * self.workers)
        source = iter(units)
        pending: dict[cf.Future[R], _Entry[U]] = {}
        suspects: collections.deque[_Entry[U]] = collections.deque()  # rerun alone, oldest first
        order = itertools.count()
        exhausted = False
        try:
            while True:
                if suspects:
                    if not pending:
                        entry = suspects.popleft()
                        if not self._submit(fn, entry, pending):
                            suspects.appendleft(entry)  # the pool broke before it ran: not charged
                else:
                    while not exhausted and len(pending) < limit:
                        unit = next(source, _END)
                        if unit is _END:
                            exhausted = True
                            break
                        entry = _Entry(next(order), unit)
                        if not self._submit(fn, entry, pending):  # broke since the last wait
                            self._broke(pending, suspects)
                            suspects.append(entry)  # the newest, and it never ran: not charged
                            break
                if not pending:
                    if suspects:
                        continue
                    return
                done, _ = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
                broken = False
                for future in sorted(done, key=lambda f: pending[f].order):
                    if isinstance(future.exception(), BrokenProcessPool):
                        broken = True  # every unit in flight failed with it
                        continue
                    entry = pending.pop(future)
                    yield entry.unit, future.result()  # fn's own exception is raised here, not retried
                if broken:
                    self._broke(pending, suspects)
        finally:
            for future in pending:
                future.cancel()

    def _submit(self, fn: Callable[[U], R], entry: _Entry[U], pending: dict[cf.Future[R], _Entry[U]]) -> bool:
        """Hand ``entry`` to the pool and add it to ``pending``; False (and not added) if the pool is broken."""
        try:
            pending[self._live_pool().submit(fn, entry.unit)] = entry
        except BrokenProcessPool:
            return False
        return True

    def _broke(self, pending: dict[cf.Future[R], _Entry[U]], suspects: collections.deque[_Entry[U]]) -> None:
        """A worker died, breaking the pool: drop it and queue every unit in flight to rerun alone.

        A unit that was alone in flight when its worker died is charged with the death, and given
        up after ``retries`` such reruns.
        """
        self._terminate()
        entries = sorted(pending.values(), key=lambda entry: entry.order)
        pending.clear()
        if len(entries) == 1:
            entries = [replace(entries[0], deaths=entries[0].deaths + 1)]
            if entries[0].deaths > self.retries:
                raise WorkerLost(
                    f"a worker process died each of the {entries[0].deaths} times it ran {entries[0].unit!r} "
                    f"on its own; giving up (retries: {self.retries})"
                )
        suspects.extendleft(reversed(entries))

    def _terminate(self) -> None:
        pool, self._pool = self._pool, None
        if pool is None:
            return
        workers = dict(getattr(pool, "_processes", None) or {})  # pid -> Process (no public API)
        manager = getattr(pool, "_executor_manager_thread", None)
        idle = not getattr(pool, "_pending_work_items", True)  # every unit's result is in
        pool.shutdown(wait=False, cancel_futures=True)
        if idle:  # let idle workers end on the shutdown's sentinel: their exit handlers unlink named
            for process in workers.values():  # semaphores (tqdm's lock), which a SIGTERM would leak
                process.join(timeout=IDLE_EXIT_S)
        for process in workers.values():
            if process.is_alive():
                process.terminate()
        for process in workers.values():
            process.join(timeout=10)
            if process.is_alive():  # its SIGTERM handler hung (a lock held where the signal came)
                process.kill()
                process.join()
        if manager is not None:  # let it close its wake-up pipe now: at interpreter exit (Python 3.11)
            manager.join(timeout=10)  # the pool's atexit hook would race it, and print an EBADF traceback

    def close(self) -> None:
        self._terminate()


_END: Any = object()


def _call(fn: Callable[[Any], Any], unit: Any) -> Any:
    """The body of every Ray task: ``fn(unit)``."""
    return fn(unit)


STOP_GRACE_S = 120.0  # how long a stopped map waits for its cancelled Ray tasks to finish


class RayPool(WorkPool[U, R]):
    """Ray tasks on a joined cluster or on a local instance started (and shut down) here."""

    kind = "ray"

    def __init__(self, config: PoolConfig) -> None:
        check_ray()
        import ray

        self._ray = ray
        self.retries = config.retries
        self._owned = False
        if not ray.is_initialized():
            address = config.ray_address
            kept = kept_handlers()  # ray.init replaces them (abseil's handler aborts 3 s after a SIGTERM)
            try:  # workers' stdout stays in Ray's logs: this process's stdout ends with its JSON line
                if address is not None:
                    ray.init(address=address, log_to_driver=False, logging_level=logging.WARNING)
                else:
                    ray.init(
                        num_cpus=config.workers or 1,
                        include_dashboard=False,
                        log_to_driver=False,
                        logging_level=logging.WARNING,
                    )
            except (ConnectionError, RuntimeError, ValueError) as err:
                where = f"the Ray cluster at {address}" if address else "a local Ray instance"
                message = " ".join(str(err).split())[:300]
                raise ConfigError(f"cannot start or join {where}: {message}") from None
            finally:
                kept()
            self._owned = True
        self._workers = config.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        self._task = ray.remote(_call)

    @property
    def slots(self) -> int:
        return self._workers

    def map(
        self,
        fn: Callable[[U], R],
        units: Iterable[U],
        *,
        in_flight: int | None = None,
        resources: Resources | None = None,
    ) -> Generator[tuple[U, R], None, None]:
        ray = self._ray
        from ray.exceptions import RayError, RayTaskError, TaskCancelledError

        need = resources or Resources()
        task = self._task.options(
            num_cpus=need.cpus, num_gpus=need.gpus, max_retries=self.retries, retry_exceptions=False
        )
        limit = max(1, in_flight or 2 * self._workers)
        source = iter(units)
        shipped = ray.put(fn)
        pending: dict[Any, tuple[int, U]] = {}
        order = itertools.count()
        exhausted = False
        try:
            while True:
                while not exhausted and len(pending) < limit:
                    unit = next(source, _END)
                    if unit is _END:
                        exhausted = True
                        break
                    pending[task.remote(shipped, unit)] = (next(order), unit)
                if not pending:
                    return
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in sorted(ready, key=lambda r: pending[r][0]):
                    _, unit = pending.pop(ref)
                    try:
                        result = ray.get(ref)
                    except RayTaskError as err:  # fn raised: hand the caller its own exception
                        cause = getattr(err, "cause", None)
                        if isinstance(cause, BaseException):
                            raise cause from None
                        raise
                    except TaskCancelledError:
                        raise KeyboardInterrupt from None
                    except RayError as err:  # the worker (or its node) died after every retry
                        summary = " ".join(str(err).split())[:300]
                        raise WorkerLost(
                            f"Ray lost the worker running {unit!r} {self.retries + 1} times: {summary}"
                        ) from None
                    yield unit, result
        finally:
            for ref in pending:
                with contextlib.suppress(Exception):  # already finished, or gone with its worker
                    ray.cancel(ref)  # a KeyboardInterrupt in the task: a trainer checkpoints, then stops
            if pending:  # let them stop cleanly before close() shuts Ray down (a second signal: at once)
                with contextlib.suppress(Exception):
                    ray.wait(list(pending), num_returns=len(pending), timeout=STOP_GRACE_S)

    def close(self) -> None:
        if self._owned and self._ray.is_initialized():
            self._ray.shutdown()
        self._owned = False


def open_pool(config: PoolConfig) -> WorkPool[Any, Any]:
    """The work pool of ``config`` (checked first); close it (or use ``with``) when done."""
    config.check()
    if config.kind == "ray":
        return RayPool(config)
    workers = config.workers or 1
    if workers == 1:
        return WorkPool()
    return ProcessPool(workers, config.retries)
