"""Scale-out throughput: demos per second on 1 and 2 workers, local vs Ray; training iterations per second on 1 and 2 DDP processes.

Usage: ``python benchmarks/scale.py [--demos 16] [--task packing-shapes] [--iters 12] [--batch 8]
[--profile cpu-small] [--skip-ray] [--skip-demos] [--skip-training] [--json OUT.json]``.

- demos: ``--demos`` successful train episodes of ``--task`` into a fresh folder through
  ``progport.tasks.demos.generate`` on each executor (local 1 = this process, local 2 = a pool of two
  spawned processes, ray 1/2 = a local Ray instance of that many CPUs). ``demos_per_s`` counts from
  the open executor to the last episode on disk (the workers' start-up, imports and env building
  included: what a user waits for); ``startup_s`` is the time to open the executor (Ray's instance).
  Every executor's folder is checked byte for byte against the first one.
- training: the ``--profile`` model on synthetic kitting scenes (no simulator), global batch
  ``--batch``, 1 and 2 gloo processes on the CPU (each process gets cores / processes torch
  threads). ``it_per_s`` is over the optimisation steps after the first two (warm-up); the two-process
  run must follow the one-process loss curve, and its largest relative deviation is reported.
- GPU: the same training on CUDA (bf16, DataLoader workers; nccl across GPUs when there are two)
  whenever torch sees a GPU; otherwise the table says that none was available.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class DemoRow:
    executor: str
    workers: int
    demos: int
    startup_s: float
    seconds: float
    demos_per_s: float
    identical: bool


@dataclass(frozen=True)
class TrainRow:
    device: str
    processes: int
    batch: int
    threads_per_process: int
    it_per_s: float
    max_rel_loss_diff: float  # against the one-process run of the same device


def _digest(folder: Path) -> str:
    digest = hashlib.sha256()
    for path in sorted(folder.iterdir()):
        if not path.name.startswith("."):
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def bench_demos(task: str, n: int, root: Path, skip_ray: bool) -> list[DemoRow]:
    from progport.runners import PoolConfig, open_pool
    from progport.tasks.demos import DemoConfig, generate

    cache = os.environ.get("PROGPORT_CACHE")
    rows: list[DemoRow] = []
    reference: str | None = None
    kinds = [("local", 1), ("local", 2)] + ([] if skip_ray else [("ray", 1), ("ray", 2)])
    for kind, workers in kinds:
        config = DemoConfig(task=task, split="train", n=n, out=root / f"{kind}{workers}", cache_dir=cache)
        opened = time.perf_counter()
        with open_pool(PoolConfig(kind=kind, workers=workers)) as pool:
            started = time.perf_counter()
            summary = generate(config, pool=pool)
            seconds = time.perf_counter() - started
        digest = _digest(config.folder)
        reference = reference or digest
        rows.append(
            DemoRow(
                kind,
                workers,
                summary.episodes,
                round(started - opened, 2),
                round(seconds, 2),
                round(summary.episodes / seconds, 3),
                digest == reference,
            )
        )
        print(f"  demos {kind} x{workers}: {rows[-1].demos_per_s} demos/s", file=sys.stderr, flush=True)
    return rows


def _it_per_s(history: list[dict[str, float]], skip: int = 2) -> float:
    times = [row["elapsed_s"] for row in history]
    if len(times) <= skip:
        return 0.0
    return (len(times) - skip) / (times[-1] - times[skip - 1])


def bench_training(profile: str, iters: int, batch: int, device: str, root: Path) -> list[TrainRow]:
    import torch

    from progport.backends.action.transporter.config import profile as get_profile
    from progport.testing.ddp import run_ranks, train_synthetic

    model = get_profile(profile).model.model_dump()
    cores = os.cpu_count() or 1
    on_gpu = device == "cuda"
    counts = [1, 2] if not on_gpu or torch.cuda.device_count() >= 2 else [1]
    rows: list[TrainRow] = []
    baseline: list[float] | None = None
    for processes in counts:
        threads = max(1, cores // processes)
        spec: dict[str, Any] = {
            "model": model, "iterations": iters, "batch_size": batch, "checkpoint_every": iters,
            "log_every": 1, "augment": True, "source": "bank", "bank_size": 32, "threads": threads,
            "out": str(root / f"train-{device}-{processes}"), "device": device,
            "backend": "nccl" if on_gpu else "gloo",
            "precision": "bf16" if on_gpu and torch.cuda.is_bf16_supported() else "fp32",
            "loader_workers": 2 if on_gpu else 0,
        }  # fmt: skip
        if processes > 1 or not on_gpu:  # a spawned process even for one: the same start as a DDP rank
            results = run_ranks(processes, train_synthetic, spec, timeout=1800)
        else:
            results = [train_synthetic(0, 1, spec)]
        losses = [row["loss"] for row in results[0]["history"]]
        baseline = baseline or losses
        worst = max(abs(a - b) / abs(b) for a, b in zip(losses, baseline, strict=True))
        rows.append(
            TrainRow(device, processes, batch, threads, round(_it_per_s(results[0]["history"]), 3), worst)
        )
        print(f"  train {device} x{processes}: {rows[-1].it_per_s} it/s", file=sys.stderr, flush=True)
    return rows


def markdown(demos: list[DemoRow], training: list[TrainRow], gpu_note: str) -> str:
    lines = [
        "| executor | workers | demos | startup s | seconds | demos/s | same bytes |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.executor} | {r.workers} | {r.demos} | {r.startup_s} | {r.seconds} | {r.demos_per_s} | {r.identical} |"
        for r in demos
    ]
    lines += [
        "",
        "| device | DDP processes | global batch | threads each | it/s | max rel. loss diff |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r.device} | {r.processes} | {r.batch} | {r.threads_per_process} | {r.it_per_s} | {r.max_rel_loss_diff:.1e} |"
        for r in training
    ]
    return "\n".join([*lines, "", gpu_note]) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Measure and print the tables (markdown on stdout; progress on stderr)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--task", default="packing-shapes")
    parser.add_argument("--demos", type=int, default=16, help="successful episodes per executor")
    parser.add_argument("--profile", default="cpu-small")
    parser.add_argument("--iters", type=int, default=12, help="training iterations per run (2 are warm-up)")
    parser.add_argument("--batch", type=int, default=8, help="global batch (split over the DDP processes)")
    parser.add_argument("--skip-ray", action="store_true", help="leave out the Ray rows")
    parser.add_argument("--skip-demos", action="store_true", help="leave out the demos rows")
    parser.add_argument("--skip-training", action="store_true", help="leave out the training rows")
    parser.add_argument("--json", dest="json_path", default=None, help="also write the rows as JSON here")
    args = parser.parse_args(argv)

    import torch

    with tempfile.TemporaryDirectory(prefix="progport-scale-") as folder:
        root = Path(folder)
        demos = [] if args.skip_demos else bench_demos(args.task, args.demos, root, args.skip_ray)
        training = (
            [] if args.skip_training else bench_training(args.profile, args.iters, args.batch, "cpu", root)
        )
        if torch.cuda.is_available() and not args.skip_training:
            training += bench_training(args.profile, args.iters, args.batch, "cuda", root)
            gpu_note = f"GPU: {torch.cuda.get_device_name(0)} x{torch.cuda.device_count()}."
        else:
            gpu_note = "GPU: none available on this machine (torch sees no CUDA device); CPU rows only."
    print(markdown(demos, training, gpu_note), end="")
    if args.json_path:
        Path(args.json_path).write_text(
            json.dumps(
                {
                    "demos": [asdict(r) for r in demos],
                    "training": [asdict(r) for r in training],
                    "gpu": gpu_note,
                    "cpus": os.cpu_count(),
                },
                indent=2,
            )
            + "\n"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
