"""Training on several processes with PyTorch DistributedDataParallel: ``--nproc N`` or ``torchrun``.

``progport train --nproc N`` first makes sure the demonstrations exist (in this process, on the
chosen executor), then spawns N rank processes on this machine, each joining one process group
(gloo on CPU, nccl on CUDA with one GPU per rank, ``cuda:<local rank>``) and running ``train_run``;
the trainer splits every global batch over the ranks (``trainer.Trainer``) and only rank 0 writes
the run folder. Under ``torchrun`` (``RANK``/``WORLD_SIZE``/``LOCAL_RANK`` set) ``progport train``
is one rank itself: rank 0 generates missing demonstrations while the others wait.

Signals: the ranks ignore SIGINT (a terminal's Ctrl-C reaches the whole process group); the
launcher turns the SIGINT or SIGTERM it receives into one SIGTERM per rank, so every rank finishes
its step, rank 0 checkpoints, and the launcher exits with the status of the signal it got. A rank
whose launcher dies gets SIGTERM too (Linux ``PR_SET_PDEATHSIG``).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import socket
import sys
import time
import traceback
from collections.abc import Iterator
from datetime import timedelta
from typing import TYPE_CHECKING, Any

from progport import signals
from progport.errors import ConfigError, ProgportError

if TYPE_CHECKING:
    from progport.executors import ExecutorConfig
    from progport.pipeline.training.run import Log, TrainRunConfig

TORCHRUN_VARIABLES = ("RANK", "WORLD_SIZE", "LOCAL_RANK")
DEMOS_WAIT = timedelta(hours=24)  # ranks > 0 under torchrun wait this long for rank 0's demonstrations
FAILED_GRACE_S = 30.0  # after one rank fails, how long the others get to fail or finish on their own


def under_torchrun() -> bool:
    """Whether this process is one rank of a ``torchrun`` launch."""
    return all(name in os.environ for name in TORCHRUN_VARIABLES)


def torchrun_world() -> tuple[int, int, int]:
    """(rank, world size, local rank) from torchrun's environment."""
    try:
        return tuple(int(os.environ[name]) for name in TORCHRUN_VARIABLES)  # type: ignore[return-value]
    except ValueError as err:
        raise ConfigError(f"malformed torchrun environment ({err})") from None


def check_processes(nproc: int, device: str, batch_size: int) -> int:
    """Refuse, before any work, a process count the machine or the batch cannot serve; returns the world size."""
    from progport.backends.device import resolve_device

    if nproc < 1:
        raise ConfigError(f"--nproc must be at least 1, got {nproc}")
    if under_torchrun() and nproc > 1:
        raise ConfigError(
            "--nproc starts processes itself; under torchrun leave it out (torchrun's --nproc-per-node sets them)"
        )
    size = torchrun_world()[1] if under_torchrun() else nproc
    resolved = resolve_device(device)
    if size > 1 and resolved.type == "cuda":
        import torch

        if resolved.index is not None:
            raise ConfigError(
                f"--device {device} picks one GPU; with several processes each takes its own: pass --device cuda"
            )
        count = torch.cuda.device_count()
        local = int(os.environ.get("LOCAL_WORLD_SIZE", size)) if under_torchrun() else size
        if local > count:
            raise ConfigError(
                f"--nproc {local} with --device cuda needs {local} GPUs, but torch sees {count}"
            )
    if batch_size % size:
        raise ConfigError(
            f"--batch {batch_size} does not split evenly over {size} processes: choose a multiple of {size}"
        )
    return size


def rank_device(device: str, local_rank: int) -> str:
    """The device of one rank: its own GPU (``cuda:<local rank>``) when training on CUDA, else the CPU."""
    from progport.backends.device import resolve_device

    return f"cuda:{local_rank}" if resolve_device(device).type == "cuda" else "cpu"


@contextlib.contextmanager
def process_group(device: str, rank: int, world: int, local_rank: int) -> Iterator[None]:
    """Join the process group (``env://``: MASTER_ADDR/MASTER_PORT) for the block; gloo on CPU, nccl on CUDA."""
    import torch
    import torch.distributed as dist

    on_cuda = rank_device(device, local_rank).startswith("cuda")
    if on_cuda:
        torch.cuda.set_device(local_rank)
    dist.init_process_group("nccl" if on_cuda else "gloo", rank=rank, world_size=world)
    try:
        yield
    finally:
        dist.destroy_process_group()


def wait_for_rank_zero() -> None:
    """A barrier with a long timeout of its own (rank 0 may be generating demonstrations meanwhile)."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized() and dist.get_world_size() > 1:
        group = dist.new_group(backend="gloo", timeout=DEMOS_WAIT)
        if isinstance(group, dist.ProcessGroup):  # every rank is a member
            dist.barrier(group=group)
            dist.destroy_process_group(group)


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now (for the ranks' rendezvous)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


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
    from progport.pipeline.training.run import set_threads, train_run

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
    config: TrainRunConfig, log: Log, executor: ExecutorConfig | None = None, threads: int | None = None
) -> dict[str, Any]:
    """Train ``config`` on ``config.nproc`` local ranks; returns rank 0's summary (see the module docstring)."""
    from progport.executors import ExecutorConfig, open_executor
    from progport.pipeline.training.run import ensure_all_demos

    with open_executor(executor or ExecutorConfig(workers=config.workers)) as pool:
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
    for wanted in ("error", "crash", "interrupted"):
        for rank in sorted(reports):
            kind, payload = reports[rank]
            if kind != wanted:
                continue
            if kind == "error":
                raise ProgportError(payload)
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
