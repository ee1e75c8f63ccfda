"""Launching a training run: one process, ``--nproc N`` spawned DDP ranks, or one ``torchrun`` rank.

``train`` is the process dispatch of ``progport train`` (and of experiments): it checks the process
count and what the config's validators cannot see before any work, checks and locks the run folder
(``locked_run``) and runs ``run.train_run`` (what one worker does) here, on each spawned rank
(``launch``) or as this torchrun rank. Ranks join their process group through ``ddp.py``; see its
docstring for how signals reach the ranks.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import time
import traceback
from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from progport import signals
from progport.errors import ProgportError
from progport.pipeline.training.ddp import (
    check_processes,
    free_port,
    process_group,
    torchrun_world,
    under_torchrun,
)
from progport.pipeline.training.run import (
    Log,
    TrainRunConfig,
    check_run_folder,
    check_train_config,
    ensure_all_demos,
    set_threads,
    train_run,
)

if TYPE_CHECKING:
    from progport.runners import PoolConfig

FAILED_GRACE_S = 30.0  # after one rank fails, how long the others get to fail or finish on their own


def train(
    config: TrainRunConfig,
    log: Log,
    pool_config: PoolConfig | None = None,
    threads: int | None = None,
    command: str = "train",
) -> dict[str, Any] | None:
    """``progport train``: on one process, ``config.nproc`` spawned ranks, or as a torchrun rank.

    Returns the summary to print (None on torchrun ranks other than 0, which print nothing). The run
    folder is locked throughout (``locked_run``; by rank 0 or the launcher of the ranks): a second run
    on it fails at once. ``command`` names the command that holds it (for the second run's message).
    """
    from progport.runners import PoolConfig, open_pool

    check_processes(config.nproc, config.device, config.batch())
    check_train_config(config)  # before the lock makes the folder
    where = pool_config or PoolConfig(workers=config.workers)
    if config.nproc > 1:
        with locked_run(config, command):
            return launch(config, log, where, threads)
    set_threads(threads)
    if not under_torchrun():
        with locked_run(config, command), open_pool(where) as pool:
            return train_run(config, log, pool)
    rank, world, local_rank = torchrun_world()
    if threads is None:
        set_threads(max(1, (os.cpu_count() or 1) // int(os.environ.get("LOCAL_WORLD_SIZE", world))))
    with process_group(config.device, rank, world, local_rank):
        if rank != 0:
            with locked_run(config, command, hold=False):
                train_run(config, lambda _line: None)
            return None
        with locked_run(config, command), open_pool(where) as pool:
            return train_run(config, log, pool)


@contextlib.contextmanager
def locked_run(config: TrainRunConfig, command: str, hold: bool = True) -> Iterator[None]:
    """The run folder ``config.out``, checked and locked for the block: the one place that runs
    ``check_run_folder`` (and holds the lock, ``progport.io.lock``, naming ``command``).

    The check runs twice on purpose: before the lock, so that a refused run leaves no folder behind
    (taking the lock makes it), and again under it, because another run may have started in the folder
    between the two (the race guard). ``hold=False``: a torchrun rank other than 0 checks without the
    lock, which rank 0 holds, so that it refuses a bad run itself instead of waiting for rank 0.
    """
    from progport.io.lock import folder_lock

    check_run_folder(config)
    if not hold:
        yield
        return
    with folder_lock(config.out, command):
        check_run_folder(config)  # again, under the lock
        yield


def _die_with_parent() -> None:
    """SIGTERM this process when its parent dies (Linux; elsewhere nothing)."""
    if not sys.platform.startswith("linux"):
        return
    with contextlib.suppress(OSError, AttributeError):
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)


def _rank_main(
    config: TrainRunConfig, rank: int, world: int, port: int, threads: int | None, queue: Any
) -> None:
    """One spawned rank: join the group, train, report (rank, outcome, payload) to the launcher."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the launcher forwards Ctrl-C as one SIGTERM
    _die_with_parent()
    os.environ.update(
        RANK=str(rank), WORLD_SIZE=str(world), LOCAL_RANK=str(rank), LOCAL_WORLD_SIZE=str(world),
        MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port),
    )  # fmt: skip
    outcome: tuple[str, Any] = ("ok", None)
    try:
        with signals.interrupts_alike():
            set_threads(threads or max(1, (os.cpu_count() or 1) // world))
            with process_group(config.device, rank, world, rank):
                summary = train_run(config, _quiet if rank else _stderr_after_demos)
            outcome = ("ok", summary if rank == 0 else None)
    except KeyboardInterrupt:
        outcome = ("interrupted", None)
    except ProgportError as err:
        outcome = ("error", str(err))
    except OSError as err:  # a full disk (metrics.csv, a checkpoint): the launcher raises it again, one line
        outcome = ("oserror", (err.errno, err.strerror, None if err.filename is None else os.fsdecode(err.filename)))
    except BaseException:
        outcome = ("crash", traceback.format_exc())
    queue.put((rank, *outcome))


def _quiet(_line: str) -> None:
    pass


def _stderr_after_demos(line: str) -> None:
    """Rank 0's log: the launcher already said where the demonstrations are."""
    if not line.startswith("demos:"):
        print(line, file=sys.stderr, flush=True)


def launch(
    config: TrainRunConfig, log: Log, pool_config: PoolConfig | None = None, threads: int | None = None
) -> dict[str, Any]:
    """Train ``config`` on ``config.nproc`` local ranks; returns rank 0's summary (see the module docstring)."""
    from progport.runners import PoolConfig, open_pool

    with open_pool(pool_config or PoolConfig(workers=config.workers)) as pool:
        ensure_all_demos(config, log, pool)
    context = multiprocessing.get_context("spawn")
    queue = context.SimpleQueue()
    port = free_port()
    ranks = [
        context.Process(
            target=_rank_main,
            args=(config, rank, config.nproc, port, threads, queue),
            name=f"progport-rank-{rank}",
        )
        for rank in range(config.nproc)
    ]
    for process in ranks:
        process.start()
    reports: dict[int, tuple[str, Any]] = {}
    interrupted: KeyboardInterrupt | None = None
    failed_at: float | None = None
    while any(p.is_alive() for p in ranks) or not queue.empty():
        try:
            while not queue.empty():
                rank, kind, payload = queue.get()
                reports[rank] = (kind, payload)
            for process in ranks:
                process.join(timeout=0.1)
            if failed_at is None and any(p.exitcode not in (None, 0) for p in ranks):
                failed_at = time.monotonic()
            if failed_at is not None and time.monotonic() - failed_at > FAILED_GRACE_S:
                for process in ranks:  # a rank died: the others would wait for it forever
                    if process.is_alive():
                        process.terminate()
        except KeyboardInterrupt as err:  # Ctrl-C or SIGTERM here: every rank checkpoints and stops
            interrupted = err
            for process in ranks:
                if process.is_alive() and process.pid is not None:
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(process.pid, signal.SIGTERM)
    for process in ranks:
        process.join()
    if interrupted is not None:
        raise interrupted
    return _outcome(reports, ranks)


def _outcome(reports: dict[int, tuple[str, Any]], ranks: list[Any]) -> dict[str, Any]:
    """Rank 0's summary, or the most telling failure: a user error first, then a crash, then a lost rank."""
    for wanted in ("error", "oserror", "crash", "interrupted"):
        for rank in sorted(reports):
            kind, payload = reports[rank]
            if kind != wanted:
                continue
            if kind == "error":
                raise ProgportError(payload)
            if kind == "oserror":  # the CLI names the file: ``cannot write FILE: No space left on device``
                raise OSError(*payload)
            if kind == "crash":
                sys.stderr.write(payload)
                raise RuntimeError(f"training rank {rank} failed (its traceback is above)")
            raise KeyboardInterrupt
    lost = [i for i, p in enumerate(ranks) if i not in reports or p.exitcode != 0]
    if lost:
        codes = ", ".join(f"rank {i}: exit status {ranks[i].exitcode}" for i in lost)
        raise ProgportError(f"training process(es) died without a report ({codes})")
    kind, summary = reports[0]
    return dict(summary)
