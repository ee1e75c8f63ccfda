"""Training iterations/s and inference ms per action of the Transporter profiles, batched vs batch size 1;
with ``--cost``, what a trained model's training cost (the shipped one by default).

Usage: ``python benchmarks/train_speed.py [--profiles cpu-small,paper] [--device cpu|cuda|all]
[--batch 8] [--iters 5] [--warmup 1] [--threads N] [--json OUT.json]``, or
``python benchmarks/train_speed.py --cost [CHECKPOINT_OR_RUN ...]``. Batches come from the synthetic kitting source, so no
simulator or dataset is needed. "looped" runs the same network one sample at a time (CLIPort's batch
size 1): training takes one AdamW step per sample, inference one forward pass per action.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np
import torch

from progport.backends.action.transporter.backend import default_checkpoint
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import profile
from progport.backends.action.transporter.inference import infer
from progport.backends.action.transporter.loss import transporter_loss
from progport.backends.action.transporter.model import TransporterNet, build_model
from progport.backends.action.transporter.model_io import load_model, resolve_checkpoint, summarize
from progport.pipeline.training.run import train_cpu_seconds
from progport.testing.synthetic_transporter import SyntheticKitting


@dataclass(frozen=True)
class SpeedRow:
    """One profile on one device."""

    profile: str
    device: str
    batch: int
    parameters: int
    gflops_per_action: float
    train_it_per_s: float  # batched iterations (of ``batch`` samples) per second
    train_samples_per_s: float
    looped_train_samples_per_s: float  # batch size 1, one optimiser step per sample
    infer_ms_per_action: float  # batched inference, per action
    looped_infer_ms_per_action: float  # batch size 1


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _timed(device: torch.device, fn: Callable[[], None], repeats: int, warmup: int) -> float:
    """Mean seconds per call after ``warmup`` untimed calls; reports the phase on stderr."""
    for _ in range(warmup):
        fn()
    _sync(device)
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    _sync(device)
    seconds = (time.perf_counter() - start) / repeats
    print(f"  {getattr(fn, '__name__', 'phase')}: {seconds:.3f} s per call", file=sys.stderr, flush=True)
    return seconds


def _train_step(model: TransporterNet, optimizer: torch.optim.Optimizer, batch: TransporterBatch) -> None:
    pick, place = model(batch)
    loss = transporter_loss(pick, place, batch.pick_pixel, batch.place_pixel, batch.place_rotation_bin).total
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()


def measure(name: str, device: torch.device, batch_size: int, iters: int, warmup: int = 1) -> SpeedRow:
    """Time batched and looped training and inference for profile ``name`` on ``device``."""
    config = profile(name).model
    model = build_model(config).to(device)
    summary = summarize(model)
    optimizer = torch.optim.AdamW(model.parameters(), lr=2e-4)
    batch = SyntheticKitting(config)(np.random.default_rng(0), batch_size).to(device)
    singles = [batch.take(i, i + 1) for i in range(batch_size)]

    def train_batched() -> None:
        """One AdamW step on the whole batch."""
        _train_step(model, optimizer, batch)

    def train_looped() -> None:
        """One AdamW step per sample, as at batch size 1."""
        for one in singles:
            _train_step(model, optimizer, one)

    def infer_batched() -> None:
        """All actions of the batch in one pass per stream."""
        infer(model, batch.image, batch.pick_map, batch.place_map, batch.action_id, batch.relation_id)

    def infer_looped() -> None:
        """One action at a time."""
        for one in singles:
            infer(model, one.image, one.pick_map, one.place_map, one.action_id, one.relation_id)

    model.train()
    train_s = _timed(device, train_batched, iters, warmup)
    train_loop_s = _timed(device, train_looped, iters, warmup)
    model.eval()
    infer_s = _timed(device, infer_batched, iters, warmup)
    infer_loop_s = _timed(device, infer_looped, iters, warmup)
    return SpeedRow(
        profile=name,
        device=torch.cuda.get_device_name(device)
        if device.type == "cuda"
        else f"cpu ({torch.get_num_threads()} threads)",
        batch=batch_size,
        parameters=summary.parameters,
        gflops_per_action=summary.flops / 1e9,
        train_it_per_s=1.0 / train_s,
        train_samples_per_s=batch_size / train_s,
        looped_train_samples_per_s=batch_size / train_loop_s,
        infer_ms_per_action=1000.0 * infer_s / batch_size,
        looped_infer_ms_per_action=1000.0 * infer_loop_s / batch_size,
    )


@dataclass(frozen=True)
class CostRow:
    """What one trained model cost, from the metadata its checkpoint records."""

    checkpoint: str
    tasks: int
    demos: int
    samples: int
    sampling: str
    iterations: int
    batch: int
    wall_hours: float
    threads: int | None  # torch threads per process; None when the checkpoint predates recording them
    processes: int
    cpu_hours: float | None  # each stretch's wall x threads, x processes: the cores the training held


def training_cost(path: str) -> CostRow:
    """The training cost recorded in the checkpoint at ``path`` (a run folder or a model file)."""
    _, meta = load_model(resolve_checkpoint(path))
    threads = meta.get("torch_threads")
    processes = int(meta.get("processes", 1))
    hours = float(meta["train_seconds"]) / 3600.0
    known = threads is not None or meta.get("train_thread_seconds") is not None  # each stretch's threads
    return CostRow(
        checkpoint=path,
        tasks=len(meta.get("tasks", [])),
        demos=int(meta.get("demos", 0)),
        samples=int(meta.get("samples", 0)),
        sampling=str(meta.get("sampling", "pooled")),  # checkpoints before per-task sampling were pooled
        iterations=int(meta["iteration"]),
        batch=int(meta["train"]["batch_size"]),
        wall_hours=hours,
        threads=int(threads) if threads is not None else None,
        processes=processes,
        cpu_hours=train_cpu_seconds(meta) / 3600.0 if known else None,
    )


def cost_markdown(rows: list[CostRow]) -> str:
    """The cost rows as a Markdown table."""
    head = (
        "| checkpoint | tasks | demos/task | samples | sampling | iterations | batch | wall h | threads x procs "
        "| CPU-hours |\n|---|---|---|---|---|---|---|---|---|---|\n"
    )
    body = "".join(
        f"| {r.checkpoint} | {r.tasks} | {r.demos} | {r.samples} | {r.sampling} | {r.iterations} | {r.batch} | "
        f"{r.wall_hours:.2f} | {r.threads if r.threads is not None else 'not recorded'} x {r.processes} | "
        f"{f'{r.cpu_hours:.2f}' if r.cpu_hours is not None else 'not recorded'} |\n"
        for r in rows
    )
    return head + body


def markdown(rows: list[SpeedRow]) -> str:
    """The rows as a Markdown table."""
    head = (
        "| profile | device | batch | params | GFLOP/action | train it/s | train samples/s | "
        "batch-1 train samples/s | infer ms/action | batch-1 infer ms/action |\n"
        "|---|---|---|---|---|---|---|---|---|---|\n"
    )
    body = "".join(
        f"| {r.profile} | {r.device} | {r.batch} | {r.parameters / 1e6:.2f}M | {r.gflops_per_action:.1f} | "
        f"{r.train_it_per_s:.3g} | {r.train_samples_per_s:.3g} | {r.looped_train_samples_per_s:.3g} | "
        f"{r.infer_ms_per_action:.4g} | {r.looped_infer_ms_per_action:.4g} |\n"
        for r in rows
    )
    return head + body


def main(argv: list[str] | None = None) -> int:
    """Parse arguments, measure every requested profile/device and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--profiles", default="cpu-small", help="comma-separated profile names")
    parser.add_argument(
        "--device", default="all", choices=["cpu", "cuda", "all"], help="all = cpu and, if present, cuda"
    )
    parser.add_argument("--batch", type=int, default=8)
    parser.add_argument("--iters", type=int, default=5, help="timed repetitions of each phase")
    parser.add_argument("--warmup", type=int, default=1, help="untimed calls before each phase")
    parser.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    parser.add_argument("--json", dest="json_path", default=None, help="also write the rows as JSON here")
    parser.add_argument(
        "--cost",
        nargs="*",
        default=None,
        metavar="CHECKPOINT",
        help="report the training cost recorded in these checkpoints or run folders (none given: the shipped one)",
    )
    args = parser.parse_args(argv)
    if args.cost is not None:
        shipped = default_checkpoint()
        paths = args.cost or ([str(shipped)] if shipped is not None else [])
        if not paths:
            print("error: --cost without a checkpoint, and this install ships none", file=sys.stderr)
            return 2
        costs = [training_cost(path) for path in paths]
        print(cost_markdown(costs), end="")
        if args.json_path:
            with open(args.json_path, "w", encoding="utf-8") as handle:
                json.dump([asdict(r) for r in costs], handle, indent=2)
        return 0
    if args.threads:
        torch.set_num_threads(args.threads)
    devices = [torch.device("cpu")] if args.device in ("cpu", "all") else []
    if args.device in ("cuda", "all") and torch.cuda.is_available():
        devices.append(torch.device("cuda"))
    if args.device == "cuda" and not devices:
        print("error: --device cuda but torch sees no CUDA GPU", file=sys.stderr)
        return 2
    rows = []
    for name in args.profiles.split(","):
        for device in devices:
            print(f"{name.strip()} on {device}:", file=sys.stderr, flush=True)
            rows.append(measure(name.strip(), device, args.batch, args.iters, args.warmup))
            print(markdown(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    print(markdown(rows), end="")
    if args.json_path:
        with open(args.json_path, "w", encoding="utf-8") as handle:
            json.dump([asdict(r) for r in rows], handle, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
