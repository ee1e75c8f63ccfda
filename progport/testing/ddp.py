"""Multi-process training without the simulator, for the DDP tests and ``benchmarks/scale.py``.

``run_ranks(world, target, spec)`` spawns ``world`` processes on this machine, joins them in one gloo
process group, calls ``target(rank, world, spec)`` in each and returns their return values (rank
order). ``train_synthetic`` is such a target: a tiny Transporter trained on synthetic kitting scenes,
from a plain sample source or from a ``SampleBank`` (the trainer's indexed path, optionally with
DataLoader workers).
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

Target = Callable[[int, int, dict[str, Any]], Any]

TINY = {
    "height": 48,
    "width": 32,
    "n_rotations": 4,
    "crop_size": 8,
    "widths": (8, 16),
    "blocks_per_level": 1,
    "embed_dim": 4,
}


def _port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def _entry(rank: int, world: int, port: int, target: Target, spec: dict[str, Any], queue: Any) -> None:
    import torch
    import torch.distributed as dist

    torch.set_num_threads(int(spec.get("threads", 1)))
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    try:
        if world > 1:
            backend = str(spec.get("backend", "gloo"))
            if backend == "nccl":
                torch.cuda.set_device(rank)
            dist.init_process_group(backend, rank=rank, world_size=world)
        try:
            queue.put((rank, "ok", target(rank, world, spec)))
        finally:
            if world > 1:
                dist.destroy_process_group()
    except BaseException:
        queue.put((rank, "error", traceback.format_exc()))


def run_ranks(world: int, target: Target, spec: dict[str, Any], timeout: float = 300.0) -> list[Any]:
    """``target(rank, world, spec)`` on ``world`` spawned processes in one process group; their results by rank.

    ``spec["backend"]``: gloo (default) or nccl (rank r on ``cuda:r``); ``spec["threads"]``: torch threads.
    """
    context = multiprocessing.get_context("spawn")
    queue = context.SimpleQueue()
    port = _port()
    ranks = [
        context.Process(target=_entry, args=(rank, world, port, target, spec, queue)) for rank in range(world)
    ]
    for process in ranks:
        process.start()
    results: dict[int, Any] = {}
    deadline = time.monotonic() + timeout
    try:
        while len(results) < world:
            if time.monotonic() > deadline:
                raise TimeoutError(f"the {world} ranks did not finish within {timeout} s")
            if queue.empty():
                if any(p.exitcode not in (None, 0) for p in ranks) and queue.empty():
                    raise RuntimeError(f"a rank died: exit codes {[p.exitcode for p in ranks]}")
                time.sleep(0.05)
                continue
            rank, kind, value = queue.get()
            if kind == "error":
                raise RuntimeError(f"rank {rank} failed:\n{value}")
            results[rank] = value
    finally:
        for process in ranks:
            process.join(timeout=30)
            if process.is_alive():
                process.terminate()
    return [results[rank] for rank in range(world)]


def train_synthetic(rank: int, world: int, spec: dict[str, Any]) -> dict[str, Any]:
    """Train a tiny model on synthetic scenes per ``spec``; returns the loss history and timing (every rank).

    ``spec``: ``out`` (run folder), ``iterations``, ``batch_size`` (global), ``seed``, ``resume``,
    ``source`` ("plain" or "bank"), ``loader_workers``, ``augment``, ``model`` (TransporterConfig fields,
    default ``TINY``), ``checkpoint_every``, ``log_every``, ``precision``, ``device`` (cpu or cuda: rank
    r trains on ``cuda:r``).
    """
    import numpy as np

    from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
    from progport.backends.action.transporter.trainer import Trainer
    from progport.pipeline.training.sample_bank import SampleBank
    from progport.testing.synthetic_transporter import SyntheticKitting

    config = TransporterConfig(**spec.get("model", TINY))
    synthetic = SyntheticKitting(config)
    source: Any = synthetic
    if spec.get("source", "plain") == "bank":
        source = SampleBank(config, synthetic(np.random.default_rng(1234), int(spec.get("bank_size", 16))))
    schedule = TransporterTrainConfig(
        iterations=int(spec["iterations"]),
        batch_size=int(spec.get("batch_size", 4)),
        checkpoint_every=int(spec.get("checkpoint_every", 2)),
        log_every=int(spec.get("log_every", 1)),
        seed=int(spec.get("seed", 5)),
        augment=bool(spec.get("augment", True)),
        lr=float(spec.get("lr", 2e-3)),
    )
    trainer = Trainer(
        config,
        schedule,
        source,
        Path(spec["out"]),
        device=f"cuda:{rank}" if spec.get("device", "cpu") == "cuda" else "cpu",
        resume=bool(spec.get("resume", False)),
        progress=False,
        precision=str(spec.get("precision", "fp32")),
        loader_workers=int(spec.get("loader_workers", 0)),
    )
    started = time.perf_counter()
    done_before = trainer.counters.iteration
    trainer.run()
    seconds = time.perf_counter() - started
    return {
        "history": trainer.history,
        "iterations": trainer.counters.iteration,
        "iterations_per_s": (trainer.counters.iteration - done_before) / seconds if seconds > 0 else 0.0,
    }


def train_many(rank: int, world: int, spec: dict[str, Any]) -> list[dict[str, Any]]:
    """``train_synthetic`` for each spec of ``spec["runs"]`` in turn, in the same ranks (one spawn for all)."""
    return [train_synthetic(rank, world, run) for run in spec["runs"]]
