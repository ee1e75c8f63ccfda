"""Training on several processes with PyTorch DistributedDataParallel: ``--nproc N`` or ``torchrun``.

``progport train --nproc N`` first makes sure the demonstrations exist (in this process, on the
chosen work pool), then spawns N rank processes on this machine, each joining one process group
(gloo on CPU, nccl on CUDA with one GPU per rank, ``cuda:<local rank>``) and running ``train_run``;
the trainer splits every global batch over the ranks (``trainer.Trainer``) and only rank 0 writes
the run folder. Under ``torchrun`` (``RANK``/``WORLD_SIZE``/``LOCAL_RANK`` set) ``progport train``
is one rank itself: rank 0 generates missing demonstrations while the others wait.

Signals: the ranks ignore SIGINT (a terminal's Ctrl-C reaches the whole process group); the
launcher turns the SIGINT or SIGTERM it receives into one SIGTERM per rank, so every rank finishes
its step, rank 0 checkpoints, and the launcher exits with the status of the signal it got. A rank
whose launcher dies gets SIGTERM too (Linux ``PR_SET_PDEATHSIG``).

This module holds what a rank needs (the process group, its device, the barrier); spawning the
ranks and collecting their reports is ``launch.py``, which calls the worker (``run.train_run``).
"""

from __future__ import annotations

import contextlib
import os
import socket
from collections.abc import Iterator
from datetime import timedelta

from progport.errors import ConfigError

TORCHRUN_VARIABLES = ("RANK", "WORLD_SIZE", "LOCAL_RANK")
DEMOS_WAIT = timedelta(hours=24)  # ranks > 0 under torchrun wait this long for rank 0's demonstrations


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
