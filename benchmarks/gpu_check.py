"""One check of every CUDA path, measured, in one script that fits 8 minutes on one GPU (issue 33).

Usage: ``python benchmarks/gpu_check.py --out DIR [--profiles cpu-small,paper] [--iters 30] [--batch B]
[--compare 2] [--compare-batch 1] [--bank 32] [--cli-iters 6] [--repeats 5] [--parts a,b] [--budget-s 420]
[--require-cuda] [--rehearse]`` (``benchmarks/gpu_check.sh DIR`` is the GPU run with the defaults).
``DIR/gpu_check.json`` and ``DIR/gpu_check.md`` are rewritten (atomically) after every part, so an
interrupted run keeps what it measured. Each part records ``status`` ok, skipped (``reason``, e.g. no
CUDA device) or failed (``error``); within a training part each row does.

Parts (``PARTS``; the CPU ones also run without a GPU, the others need CUDA):

- ``train-cpu``: the CPU baseline, fp32: each profile's losses (and it/s) over ``--compare``
  iterations at batch ``--compare-batch`` (synthetic kitting scenes in a ``SampleBank``,
  ``progport.testing.ddp.train_synthetic``). Small on purpose: the paper profile takes minutes per
  sample on a CPU.
- ``train-cuda``: each profile on CUDA in fp32 and bf16 autocast: ``--iters`` iterations at the
  profile's batch (or ``--batch``) for it/s (after 2 warm-up iterations) and peak memory, and the CPU
  baseline's run again from the same seed, its losses beside the CPU's (bf16 within 5e-2 relative,
  fp32 within 1e-2: cuDNN convolutions use TF32 by default).
- ``loader-workers-cuda``: the first profile with 2 DataLoader workers into pinned memory vs none: the
  batches are the same, so the losses must agree (1e-3 relative); it/s of both.
- ``torchrun-nccl``: ``progport train`` on one process as the one rank of ``torchrun --standalone
  --nproc-per-node 1 -m progport.cli train --device cuda`` on 2 packing-shapes demos (nccl process
  group, bf16, loader workers: the CLI's defaults). ``--nproc`` itself cannot be passed under torchrun:
  torchrun's own parser reads every argument and refuses it as an ambiguous abbreviation of its
  ``--nproc-per-node`` (progport's docs already say to leave it out there).
- ``act-cuda``: one decision's latency on a simulated heightmap written as files: ``progport act``
  (maskclip with a tiny random CLIP, the shipped transporter) as a command on CUDA and on the CPU, and
  through the Policy API (first decision, then the median over new images with the prompts cached).
- ``maskclip-cuda``: MaskCLIP dense features and concept maps of tiny random ViT and ResNet CLIPs on
  CUDA equal to the CPU's (TF32 off: features 1e-4, maps 1e-3 absolute; the default TF32 difference
  is reported beside), and the dense forward's milliseconds on each device.
- ``clip-pretraining``: the vision-language pretraining's step time; ``progport clip`` does not exist
  yet, so it is recorded as not available.

Exit status 0 when no part failed (parts skipped for lack of CUDA included), 1 when one failed, 2 for a
bad argument (one ``error:`` line), 130/143 when interrupted. ``--rehearse`` runs the CUDA parts on
the CPU (gloo for nccl, no pinned memory) at whatever sizes are given: a check of this script itself
before GPU time is spent on it; its numbers say nothing about a GPU.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import fcntl
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import partial
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
from scale import _it_per_s

from progport import signals
from progport.io.atomic import atomic_write_text

RESULTS_JSON, RESULTS_MD, LOCK = "gpu_check.json", "gpu_check.md", ".gpu_check.lock"
SCHEMA = 1
TASK, SEED = "packing-shapes", 10001  # the heightmap of ``act-cuda`` (a test episode, as in the act tests)
CONCEPTS = ("red", "box", "hexagon")
LOSS_TOLERANCE = {"fp32": 1e-2, "bf16": 5e-2}  # relative, CUDA vs CPU over the --compare losses
LOADER_TOLERANCE = 1e-3  # relative, loader workers vs none (the same batches)
FEATURE_ATOL, MAP_ATOL = 1e-4, 1e-3  # MaskCLIP CUDA vs CPU with TF32 off
WARMUP = 2  # iterations left out of it/s (cuDNN's first calls, the allocator)


class Skip(Exception):
    """A part (or one row of it) that cannot run here; the message is the reason."""


@dataclass(frozen=True)
class Context:
    """What every part reads: the arguments, the scratch folder, the device, the deadline, earlier results."""

    args: argparse.Namespace
    work: Path
    device: str  # "cuda", or "cpu" when rehearsing
    deadline: float  # time.monotonic() after which no new run starts
    shared: dict[str, Any] = field(default_factory=dict)  # e.g. the CPU losses train-cuda compares with

    def remaining(self) -> float:
        """Seconds left of ``--budget-s``."""
        return self.deadline - time.monotonic()

    def check_time(self, what: str) -> None:
        """Skip ``what`` when the budget is spent."""
        if self.remaining() <= 0:
            raise Skip(f"time budget of {self.args.budget_s:g} s spent before {what}")


@dataclass(frozen=True)
class Part:
    """One check: a name, whether it needs CUDA, and the function that measures it (returns its data)."""

    name: str
    cuda: bool
    run: Callable[[Context], dict[str, Any]]


# -- training -------------------------------------------------------------------------------------
def profile_batch(ctx: Context, name: str) -> int:
    """The batch of the timed runs: ``--batch``, else the profile's own."""
    from progport.backends.action.transporter.config import profile

    return int(ctx.args.batch or profile(name).train.batch_size)


def train_row(
    ctx: Context,
    name: str,
    device: str,
    precision: str,
    iterations: int,
    batch: int,
    loader_workers: int = 0,
) -> dict[str, Any]:
    """Train profile ``name`` on synthetic scenes for ``iterations``; its it/s, losses and peak memory."""
    import torch

    from progport.backends.action.transporter.config import profile
    from progport.testing.ddp import train_synthetic

    chosen = profile(name)
    spec = {
        "model": chosen.model.model_dump(), "iterations": iterations, "batch_size": batch,
        "checkpoint_every": iterations, "log_every": 1, "augment": True, "source": "bank",
        "bank_size": ctx.args.bank, "seed": ctx.args.seed, "lr": chosen.train.lr, "device": device,
        "precision": precision, "loader_workers": loader_workers,
        "out": tempfile.mkdtemp(prefix=f"train-{name}-{device}-{precision}-w{loader_workers}-", dir=ctx.work),
    }  # fmt: skip
    on_cuda = device == "cuda"
    if on_cuda:
        torch.cuda.reset_peak_memory_stats()
    started = time.perf_counter()
    result = train_synthetic(0, 1, spec)
    seconds = time.perf_counter() - started
    losses = [float(row["loss"]) for row in result["history"]]
    history = result["history"]
    row: dict[str, Any] = {
        "profile": name, "device": device, "precision": precision, "loader_workers": loader_workers,
        "batch": batch, "iterations": iterations,
        "it_per_s": round(_it_per_s(history, skip=min(WARMUP, max(1, len(history) - 1))), 4),
        "losses": losses, "seconds": round(seconds, 2),
        "peak_gpu_mib": round(torch.cuda.max_memory_allocated() / 2**20, 1) if on_cuda else None,
    }  # fmt: skip
    if not all(np.isfinite(losses)):
        row["problem"] = f"non-finite losses {losses}"
    return row


def max_rel_diff(ours: list[float], reference: list[float]) -> float:
    """Largest relative difference over the losses both lists have."""
    pairs = list(zip(ours, reference, strict=False))
    return max((abs(a - b) / max(abs(b), 1e-12) for a, b in pairs), default=float("nan"))


def guarded_row(ctx: Context, what: str, make: Callable[[], dict[str, Any]]) -> dict[str, Any]:
    """One row of a part: its data, or why it was skipped or failed (the part's other rows still run)."""
    try:
        ctx.check_time(what)
        return make()
    except Skip as skip:
        return {"skipped": str(skip)}
    except Exception as err:  # e.g. out of GPU memory at the paper profile: the other rows still count
        return {"problem": f"{type(err).__name__}: {err}", "traceback": traceback.format_exc()}


def part_train_cpu(ctx: Context) -> dict[str, Any]:
    """The CPU baseline of every profile: fp32, ``--compare`` iterations at ``--compare-batch``."""
    import torch

    rows = []
    for name in ctx.args.profiles:
        run = partial(train_row, ctx, name, "cpu", "fp32", ctx.args.compare, ctx.args.compare_batch)
        row = {"profile": name, "precision": "fp32", **guarded_row(ctx, f"the CPU run of {name}", run)}
        rows.append(row)
        if "losses" in row:
            row["threads"] = torch.get_num_threads()
            ctx.shared.setdefault("cpu_losses", {})[name] = row["losses"]
            print(f"  train cpu {name}: {row['it_per_s']} it/s, losses {row['losses']}", file=sys.stderr)
    return {"rows": rows, "problems": [f"{r['profile']}: {r['problem']}" for r in rows if "problem" in r]}


def part_train_cuda(ctx: Context) -> dict[str, Any]:
    """Every profile in fp32 and bf16 on the device, its losses beside the CPU baseline's."""
    import torch

    bf16 = ctx.device != "cuda" or torch.cuda.is_bf16_supported()
    rows, problems = [], []
    for name in ctx.args.profiles:
        for precision in ("fp32", "bf16"):
            if precision == "bf16" and not bf16:
                rows.append({"profile": name, "precision": precision, "skipped": "no bf16 on this GPU"})
                continue
            row = {"profile": name, "precision": precision}
            row.update(
                guarded_row(ctx, f"the {precision} runs of {name}", partial(cuda_row, ctx, name, precision))
            )
            rows.append(row)
            if "problem" in row:
                problems.append(f"{name} {precision}: {row['problem']}")
            if "it_per_s" in row:
                print(f"  train {ctx.device} {name} {precision}: {row['it_per_s']} it/s", file=sys.stderr)
    return {"rows": rows, "problems": problems}


def cuda_row(ctx: Context, name: str, precision: str) -> dict[str, Any]:
    """The timed run (``--iters`` at the profile's batch) and the compared one (the CPU baseline's settings)."""
    row = train_row(ctx, name, ctx.device, precision, ctx.args.iters, profile_batch(ctx, name))
    compared = train_row(ctx, name, ctx.device, precision, ctx.args.compare, ctx.args.compare_batch)
    reference = ctx.shared.get("cpu_losses", {}).get(name)  # None: train-cpu was not run (or skipped)
    diff = max_rel_diff(compared["losses"], reference) if reference is not None else None
    row["compare"] = {
        "batch": ctx.args.compare_batch, "iterations": ctx.args.compare, "losses": compared["losses"],
        "cpu_losses": reference, "max_rel_diff_vs_cpu": diff, "tolerance": LOSS_TOLERANCE[precision],
    }  # fmt: skip
    problems = [p for p in (row.get("problem"), compared.get("problem")) if p]
    if diff is not None and not diff <= LOSS_TOLERANCE[precision]:
        problems.append(
            f"the first {ctx.args.compare} losses differ from the CPU's by {diff:.2e} relative "
            f"(tolerance {LOSS_TOLERANCE[precision]:g})"
        )
    if problems:
        row["problem"] = "; ".join(problems)
    return row


def part_loader_workers(ctx: Context) -> dict[str, Any]:
    """The first profile with 2 DataLoader workers (pinned batches on CUDA) against none."""
    import torch

    name = ctx.args.profiles[0]
    precision = "bf16" if ctx.device != "cuda" or torch.cuda.is_bf16_supported() else "fp32"
    rows = []
    for workers in (0, 2):
        ctx.check_time(f"the run with {workers} loader workers")
        batch = profile_batch(ctx, name)
        rows.append(
            train_row(ctx, name, ctx.device, precision, ctx.args.iters, batch, loader_workers=workers)
        )
    diff = max_rel_diff(rows[1]["losses"], rows[0]["losses"])
    problems = [f"workers {r['loader_workers']}: {r['problem']}" for r in rows if "problem" in r]
    if not diff <= LOADER_TOLERANCE:
        problems.append(
            f"losses with loader workers differ by {diff:.2e} relative (tolerance {LOADER_TOLERANCE:g})"
        )
    return {
        "rows": rows,
        "pinned": ctx.device == "cuda",
        "identical_losses": rows[0]["losses"] == rows[1]["losses"],
        "max_rel_diff": diff,
        "problems": problems,
    }


# -- torchrun ---------------------------------------------------------------------------------------
def part_torchrun(ctx: Context) -> dict[str, Any]:
    """``progport train`` as the one rank of a torchrun launch (nccl on CUDA, gloo on the CPU)."""
    from progport.backends.action.transporter.metrics import read_metrics

    run = ctx.work / "torchrun-run"
    command = [
        sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "1",
        "-m", "progport.cli", "train", "--tasks", TASK, "--demos", "2", "--iters", str(ctx.args.cli_iters),
        "--device", ctx.device, "--out", str(run),
    ]  # fmt: skip
    done, seconds = _run(command, ctx)
    data: dict[str, Any] = {
        "command": " ".join(command[1:]), "backend": "nccl" if ctx.device == "cuda" else "gloo",
        "returncode": done.returncode, "wall_s": round(seconds, 2),
    }  # fmt: skip
    if done.returncode != 0:
        data["problems"] = [f"exit status {done.returncode}: {_tail(done.stderr)}"]
        return data
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    history = read_metrics(run / "metrics.csv")
    saved = json.loads((run / "train-config.json").read_text())
    data.update(
        summary=summary,
        device=saved["device"],
        precision=saved["precision"],
        # the CLI logs every 10th iteration: over all of them, the first (warm-up) included
        it_per_s=round(history[-1]["iteration"] / history[-1]["elapsed_s"], 4),
        losses=[row["loss"] for row in history],
    )
    data["problems"] = [] if summary.get("iterations") == ctx.args.cli_iters else [f"summary {summary}"]
    return data


def _run(command: list[str], ctx: Context) -> tuple[subprocess.CompletedProcess[str], float]:
    """Run ``command`` (within the budget left, at least a minute); its result and wall seconds."""
    started = time.perf_counter()
    done = subprocess.run(
        command, capture_output=True, text=True, timeout=max(60.0, ctx.remaining()), check=False
    )
    return done, time.perf_counter() - started


def _tail(text: str, lines: int = 6) -> str:
    return " | ".join(text.strip().splitlines()[-lines:])


# -- act ----------------------------------------------------------------------------------------------
def heightmap(folder: Path) -> Any:
    """The first observation of a test episode, written as ``--rgb`` PNG and ``--depth`` .npy files."""
    from PIL import Image

    from progport.tasks.env import TabletopEnv

    env = TabletopEnv(TASK, split="test")
    try:
        env.reset(seed=SEED)
        obs, _ = env.current()
    finally:
        env.close()
    Image.fromarray(obs.rgb).save(folder / "rgb.png")
    np.save(folder / "depth.npy", obs.height)
    return obs


def tiny_clip_file(ctx: Context, kind: str) -> Path:
    """A tiny random open_clip model of ``kind`` saved as a MaskCLIP checkpoint (once per run)."""
    from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
    from progport.testing.tiny_clip import tiny_architecture, tiny_clip

    path = ctx.work / f"tiny-clip-{kind}.safetensors"
    if not path.is_file():
        save_clip_checkpoint(tiny_clip(kind, seed=0), path, tiny_architecture(kind))
    return path


def part_act(ctx: Context) -> dict[str, Any]:
    """One decision's latency: ``progport act`` on the device and the CPU, and the Policy API on the device."""
    obs = heightmap(ctx.work)
    clip = tiny_clip_file(ctx, "vit")
    devices = [ctx.device] if ctx.device == "cpu" else [ctx.device, "cpu"]
    commands: dict[str, Any] = {}
    for device in devices:
        ctx.check_time(f"progport act on {device}")
        command = [
            sys.executable, "-m", "progport.cli", "act", obs.instruction, "--rgb", str(ctx.work / "rgb.png"),
            "--depth", str(ctx.work / "depth.npy"), "--grounding", "maskclip", "--clip-checkpoint", str(clip),
            "--action", "transporter", "--device", device,
        ]  # fmt: skip
        done, seconds = _run(command, ctx)
        record = json.loads(done.stdout.strip().splitlines()[-1]) if done.returncode == 0 else None
        commands[device] = {"returncode": done.returncode, "wall_s": round(seconds, 2), "action": record}
        if done.returncode != 0:
            commands[device]["error"] = _tail(done.stderr)
    problems = [f"act on {d}: {c['error']}" for d, c in commands.items() if "error" in c]
    data: dict[str, Any] = {"instruction": obs.instruction, "command": commands, "problems": problems}
    if len(commands) == 2 and not problems:
        first, second = (commands[d]["action"] for d in devices)
        data["same_action_as_cpu"] = all(first[k] == second[k] for k in ("pose0", "pose1", "primitive"))
    ctx.check_time("the Policy API")
    data["policy_api"] = policy_latency(obs, clip, ctx.device, ctx.args.repeats)
    return data


def policy_latency(obs: Any, clip: Path, device: str, repeats: int) -> dict[str, Any]:
    """Milliseconds of the first ``ProgramPolicy.decide`` and the median of ``repeats`` on new images."""
    from dataclasses import replace

    from progport.backends.action import create_action
    from progport.backends.grounding import create_grounding
    from progport.ccg import Parser
    from progport.dsl.executor import ProgramExecutor
    from progport.pipeline.rollout.parsing import InstructionCache
    from progport.pipeline.rollout.policy import ProgramPolicy

    started = time.perf_counter()
    policy = ProgramPolicy(
        InstructionCache(Parser()),
        ProgramExecutor(create_grounding("maskclip", {"checkpoint": clip, "device": device})),
        create_action("transporter", {"device": device}),
    )
    build_ms = (time.perf_counter() - started) * 1000
    first = _ms(lambda: policy.decide(obs))
    times = []
    for i in range(repeats):  # a new image each time (its dense features are not cached), known concepts
        rgb = obs.rgb.copy()
        rgb[0, i % rgb.shape[1], 0] ^= 1
        fresh = replace(obs, rgb=rgb)
        times.append(_ms(partial(policy.decide, fresh)))
    return {
        "device": device, "build_ms": round(build_ms, 1), "first_ms": round(first, 1),
        "median_ms": round(statistics.median(times), 2), "min_ms": round(min(times), 2), "repeats": repeats,
    }  # fmt: skip


def _ms(run: Callable[[], object]) -> float:
    started = time.perf_counter()
    run()  # a decision ends in numpy arrays: the device work is done when it returns
    return (time.perf_counter() - started) * 1000


# -- MaskCLIP -------------------------------------------------------------------------------------
@contextlib.contextmanager
def tf32(enabled: bool) -> Iterator[None]:
    """TF32 matmuls and cuDNN convolutions on or off for the block (torch's defaults restored after)."""
    import torch

    before = torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32
    torch.backends.cuda.matmul.allow_tf32 = torch.backends.cudnn.allow_tf32 = enabled
    try:
        yield
    finally:
        torch.backends.cuda.matmul.allow_tf32, torch.backends.cudnn.allow_tf32 = before


def part_maskclip(ctx: Context) -> dict[str, Any]:
    """Tiny random ViT and ResNet CLIPs: dense features and maps on the device equal the CPU's."""
    from progport.core import workspace

    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 256, (workspace.HEIGHT, workspace.WIDTH, 3), dtype=np.uint8)
    rows = [
        {
            "model": kind,
            **guarded_row(ctx, f"the {kind} MaskCLIP check", partial(maskclip_row, ctx, kind, rgb)),
        }
        for kind in ("vit", "resnet")
    ]
    problems = [f"{r['model']}: {r['problem']}" for r in rows if "problem" in r]
    return {"rows": rows, "concepts": list(CONCEPTS), "problems": problems}


def maskclip_row(ctx: Context, kind: str, rgb: np.ndarray) -> dict[str, Any]:
    """One tiny CLIP's features and maps on the device against the CPU's, with TF32 off and at torch's default."""
    import torch

    from progport.backends.grounding.maskclip.config import MaskCLIPConfig
    from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder

    default_tf32 = torch.backends.cudnn.allow_tf32
    path = tiny_clip_file(ctx, kind)
    grounders = {
        d: MaskCLIPGrounder.from_config(MaskCLIPConfig(checkpoint=path, device=d))
        for d in ("cpu", ctx.device)
    }
    reference = _maskclip_outputs(grounders["cpu"], rgb)
    with tf32(False):
        strict = _maskclip_outputs(grounders[ctx.device], rgb)
    grounders[ctx.device].clear_caches()
    with tf32(default_tf32):
        loose = _maskclip_outputs(grounders[ctx.device], rgb)
    row: dict[str, Any] = {
        "feature_max_abs_diff": _max_abs(strict[0], reference[0]),
        "map_max_abs_diff": max(_max_abs(a, b) for a, b in zip(strict[1], reference[1], strict=True)),
        "default_tf32": default_tf32,
        "feature_max_abs_diff_default_tf32": _max_abs(loose[0], reference[0]),
        "map_max_abs_diff_default_tf32": max(
            _max_abs(a, b) for a, b in zip(loose[1], reference[1], strict=True)
        ),
        "dense_ms": {d: _dense_ms(g, rgb, ctx.args.repeats) for d, g in grounders.items()},
    }
    if not (row["feature_max_abs_diff"] <= FEATURE_ATOL and row["map_max_abs_diff"] <= MAP_ATOL):
        row["problem"] = (
            f"{ctx.device} differs from the CPU by {row['feature_max_abs_diff']:.1e} (features, "
            f"tolerance {FEATURE_ATOL:g}) and {row['map_max_abs_diff']:.1e} (maps, tolerance {MAP_ATOL:g})"
        )
    return row


def _maskclip_outputs(grounder: Any, rgb: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    features = grounder.image_features([rgb]).cpu().numpy()
    return features, [grounder.ground(rgb, concept) for concept in CONCEPTS]


def _max_abs(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(np.asarray(a, np.float64) - np.asarray(b, np.float64))))


def _features_on_cpu(grounder: Any, rgb: np.ndarray) -> Any:
    """The dense features of ``rgb``, copied to the CPU (so the device work is finished)."""
    return grounder.image_features([rgb]).cpu()


def _dense_ms(grounder: Any, rgb: np.ndarray, repeats: int) -> float:
    """Median milliseconds of the dense features of a new image (nothing cached), after one warm-up."""
    times = []
    for i in range(repeats + 1):
        fresh = rgb.copy()
        fresh[1, i % rgb.shape[1], 1] ^= 1
        times.append(_ms(partial(_features_on_cpu, grounder, fresh)))
    return round(statistics.median(times[1:]), 2)


# -- vision-language pretraining ----------------------------------------------------------------------
def part_clip_pretraining(ctx: Context) -> dict[str, Any]:
    """Not available: progport has no ``progport clip`` command to time yet."""
    import importlib.util

    if importlib.util.find_spec("progport.commands.clip") is None:
        raise Skip("not available: `progport clip` (the vision-language pretraining) does not exist yet")
    raise Skip("not available: `progport clip` exists but this script does not time it yet (add it here)")


PARTS = (
    Part("train-cpu", False, part_train_cpu),
    Part("train-cuda", True, part_train_cuda),
    Part("loader-workers-cuda", True, part_loader_workers),
    Part("torchrun-nccl", True, part_torchrun),
    Part("act-cuda", True, part_act),
    Part("maskclip-cuda", True, part_maskclip),
    Part("clip-pretraining", False, part_clip_pretraining),
)


# -- results --------------------------------------------------------------------------------------
def environment() -> dict[str, Any]:
    """What the numbers were measured on."""
    import open_clip
    import torch

    cuda = torch.cuda.is_available()
    info: dict[str, Any] = {
        "python": platform.python_version(), "platform": platform.platform(), "cpus": os.cpu_count(),
        "torch": torch.__version__, "torch_threads": torch.get_num_threads(), "open_clip": open_clip.__version__,
        "cuda_available": cuda, "torch_cuda": torch.version.cuda, "cudnn": torch.backends.cudnn.version(),
    }  # fmt: skip
    if cuda:
        props = torch.cuda.get_device_properties(0)
        info.update(
            gpu=torch.cuda.get_device_name(0), gpus=torch.cuda.device_count(),
            gpu_memory_gib=round(props.total_memory / 2**30, 1), capability=f"{props.major}.{props.minor}",
            bf16=torch.cuda.is_bf16_supported(),
        )  # fmt: skip
    with contextlib.suppress(OSError, subprocess.SubprocessError):
        head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
        if head.returncode == 0:
            info["commit"] = head.stdout.strip()
    return info


def run_part(part: Part, ctx: Context, cuda: bool) -> dict[str, Any]:
    """One part's record: ok with its data, skipped with a reason, or failed with the error."""
    started = time.perf_counter()
    record: dict[str, Any]
    try:
        if part.cuda and not cuda and not ctx.args.rehearse:
            raise Skip("no CUDA device (torch sees no GPU on this machine)")
        ctx.check_time(part.name)
        print(f"{part.name}:", file=sys.stderr, flush=True)
        data = part.run(ctx)
        problems = data.pop("problems", [])
        record = {"status": "failed", "error": "; ".join(problems)} if problems else {"status": "ok"}
        record.update(data)
    except Skip as skip:
        record = {"status": "skipped", "reason": str(skip)}
    except Exception as err:
        record = {
            "status": "failed",
            "error": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(),
        }
    record["seconds"] = round(time.perf_counter() - started, 2)
    if part.cuda and ctx.args.rehearse and record["status"] != "skipped":
        record["rehearsal_on"] = ctx.device
    return record


def markdown(results: dict[str, Any]) -> str:
    """The results as Markdown: the environment, one line per part, the training rows as a table."""
    env = results["environment"]
    where = env.get("gpu", "no GPU") + (f" x{env['gpus']}" if env.get("gpus") else "")
    lines = [
        "# GPU check",
        "",
        f"{where}; torch {env['torch']} (CUDA {env['torch_cuda']}), {env['cpus']} CPUs; started "
        f"{results['started']}, {results['seconds']} s"
        + ("; REHEARSAL on the CPU" if results["rehearsal"] else ""),
        "",
        "| part | status | seconds | note |",
        "|---|---|---|---|",
    ]
    for name, part in results["parts"].items():
        note = part.get("reason") or part.get("error") or _note(name, part)
        lines.append(f"| {name} | {part['status']} | {part['seconds']} | {note.replace('|', '/')} |")
    rows = [
        r
        for n in ("train-cpu", "train-cuda", "loader-workers-cuda")
        for r in results["parts"].get(n, {}).get("rows", [])
    ]
    if rows:
        lines += [
            "",
            "| profile | device | precision | loader workers | batch | iterations | it/s | peak GPU MiB "
            "| compared: batch x iterations | losses | CPU's | max rel. diff |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            if "losses" not in r:  # skipped, or failed before it trained
                why = f"skipped: {r['skipped']}" if "skipped" in r else f"failed: {r.get('problem', '')}"
                lines.append(f"| {r['profile']} | | {r['precision']} | | | | {why} | | | | | |")
                continue
            lines.append(
                f"| {r['profile']} | {r['device']} | {r['precision']} | {r['loader_workers']} | {r['batch']} | "
                f"{r['iterations']} | {r['it_per_s']} | {r['peak_gpu_mib'] or ''} | {_compared(r)} |"
            )
    return "\n".join(lines) + "\n"


def _compared(row: dict[str, Any]) -> str:
    """The comparison cells of a training row: the CPU baseline's own losses, or a device run's beside them."""
    if "compare" not in row:  # a CPU baseline (or a loader run): its own losses
        is_baseline = row["device"] == "cpu" and row["loader_workers"] == 0 and row["precision"] == "fp32"
        losses = ", ".join(f"{x:.4g}" for x in row["losses"]) if is_baseline else ""
        return f"{row['batch']} x {row['iterations']} | {losses} | | " if is_baseline else " | | | "
    c = row["compare"]
    cpu = ", ".join(f"{x:.4g}" for x in c["cpu_losses"]) if c["cpu_losses"] is not None else "not run"
    diff = f"{c['max_rel_diff_vs_cpu']:.1e}" if c["max_rel_diff_vs_cpu"] is not None else ""
    return f"{c['batch']} x {c['iterations']} | {', '.join(f'{x:.4g}' for x in c['losses'])} | {cpu} | {diff}"


def _note(name: str, part: dict[str, Any]) -> str:
    """A short summary of an ok part's numbers for its line of the table."""
    if name == "torchrun-nccl":
        return f"{part['backend']}, {part['it_per_s']} it/s, wall {part['wall_s']} s"
    if name == "act-cuda":
        api = part["policy_api"]
        cli = ", ".join(f"{d} {c['wall_s']} s" for d, c in part["command"].items())
        same = part.get("same_action_as_cpu")
        return (
            f"Policy API on {api['device']}: first {api['first_ms']} ms, then {api['median_ms']} ms; command {cli}"
            + (f"; same action as the CPU: {same}" if same is not None else "")
        )
    if name == "maskclip-cuda":
        return "; ".join(
            f"{r['model']}: features {r['feature_max_abs_diff']:.1e}, maps {r['map_max_abs_diff']:.1e} "
            f"(default TF32 {r['map_max_abs_diff_default_tf32']:.1e}), dense ms {r['dense_ms']}"
            if "dense_ms" in r
            else f"{r['model']}: {r.get('skipped') or r.get('problem')}"
            for r in part["rows"]
        )
    if name == "loader-workers-cuda":
        return f"identical losses {part['identical_losses']}, max rel. diff {part['max_rel_diff']:.1e}"
    return "see the table below" if "rows" in part else ""


def write_results(out: Path, results: dict[str, Any]) -> None:
    """Both files, atomically."""
    atomic_write_text(out / RESULTS_JSON, json.dumps(results, indent=2, allow_nan=True) + "\n")
    atomic_write_text(out / RESULTS_MD, markdown(results))


@contextlib.contextmanager
def folder_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive ``flock`` on ``out/.gpu_check.lock`` (a second run on the folder: one error line)."""
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            if err.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                fail(f"--out {out} is in use by another gpu_check run")
            raise
        yield
    finally:
        os.close(fd)


# -- command line ---------------------------------------------------------------------------------
def fail(message: str) -> NoReturn:
    """One ``error:`` line on stderr, exit status 2."""
    print(f"error: {message}", file=sys.stderr)
    raise SystemExit(2)


class Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors."""

    def error(self, message: str) -> NoReturn:
        fail(message)


def parse(argv: list[str] | None) -> argparse.Namespace:
    """The arguments, checked before any work."""
    parser = Parser(description=__doc__.splitlines()[0] if __doc__ else None)
    parser.add_argument("--out", type=Path, required=True, help="folder for gpu_check.json and gpu_check.md")
    parser.add_argument("--profiles", default="cpu-small,paper", help="comma-separated Transporter profiles")
    parser.add_argument(
        "--iters", type=int, default=30, help="training iterations per CUDA run (2 are warm-up)"
    )
    parser.add_argument("--compare", type=int, default=2, help="iterations of the CPU baseline, compared")
    parser.add_argument(
        "--compare-batch",
        type=int,
        default=1,
        help="batch of the compared runs (paper on a CPU: minutes per sample)",
    )
    parser.add_argument("--batch", type=int, default=None, help="batch size (default: each profile's)")
    parser.add_argument("--bank", type=int, default=32, help="synthetic scenes in the sample bank")
    parser.add_argument("--cli-iters", type=int, default=6, help="iterations of the torchrun training")
    parser.add_argument(
        "--repeats", type=int, default=5, help="timed repetitions of a decision or dense forward"
    )
    parser.add_argument("--seed", type=int, default=0, help="training seed (the same on every device)")
    parser.add_argument(
        "--parts", default=",".join(p.name for p in PARTS), help="comma-separated parts to run"
    )
    parser.add_argument(
        "--budget-s", type=float, default=420.0, help="no new run starts after this many seconds"
    )
    parser.add_argument("--require-cuda", action="store_true", help="refuse to run where torch sees no GPU")
    parser.add_argument(
        "--rehearse", action="store_true", help="run the CUDA parts on the CPU (checks this script)"
    )
    args = parser.parse_args(argv)
    for name in ("iters", "compare", "compare_batch", "bank", "cli_iters", "repeats"):
        if getattr(args, name) < 1:
            fail(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    if args.batch is not None and args.batch < 1:
        fail(f"--batch must be at least 1, got {args.batch}")
    if not args.budget_s > 0:
        fail(f"--budget-s must be positive, got {args.budget_s}")
    if args.seed < 0:
        fail(f"--seed must be zero or positive, got {args.seed}")
    from progport.backends.action.transporter.config import PROFILES

    args.profiles = [p.strip() for p in args.profiles.split(",") if p.strip()]
    known = {p.name for p in PARTS}
    args.parts = [p.strip() for p in args.parts.split(",") if p.strip()]
    for kind, chosen, valid in (
        ("profile", args.profiles, set(PROFILES.names())),
        ("part", args.parts, known),
    ):
        unknown = [c for c in chosen if c not in valid]
        if unknown or not chosen:
            fail(
                f"--{kind}s: unknown {kind} {', '.join(unknown) or '(none given)'} (valid: {', '.join(sorted(valid))})"
            )
    if args.out.exists() and not args.out.is_dir():
        fail(f"--out {args.out} is a file, not a folder")
    if (args.out / RESULTS_JSON).exists():
        fail(
            f"--out {args.out} already holds {RESULTS_JSON}; choose another folder (results are never overwritten)"
        )
    return args


def main(argv: list[str] | None = None) -> int:
    """Run the chosen parts, writing both result files after each; the exit status (see the docstring)."""
    args = parse(argv)
    import torch

    cuda = torch.cuda.is_available()
    if args.require_cuda and not cuda:
        fail("--require-cuda: torch sees no CUDA device on this machine")
    started = time.monotonic()
    results: dict[str, Any] = {
        "schema": SCHEMA,
        "started": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "seconds": 0.0,
        "rehearsal": bool(args.rehearse),
        "settings": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
        "environment": environment(),
        "parts": {},
    }
    with folder_lock(args.out), tempfile.TemporaryDirectory(prefix="gpu-check-") as scratch:
        ctx = Context(args, Path(scratch), "cuda" if cuda else "cpu", started + args.budget_s)
        try:
            with signals.interrupts_alike():
                for part in (p for p in PARTS if p.name in args.parts):
                    results["parts"][part.name] = {"status": "running", "seconds": 0.0}
                    results["parts"][part.name] = run_part(part, ctx, cuda)
                    results["seconds"] = round(time.monotonic() - started, 1)
                    write_results(args.out, results)
        except KeyboardInterrupt as stop:
            status = signals.exit_status(stop)
            for name, part in results["parts"].items():  # the part that was running when it came
                if part["status"] == "running":
                    results["parts"][name] = {
                        "status": "failed", "error": f"interrupted ({signals.signal_name(status)})", "seconds": 0.0
                    }  # fmt: skip
            results["seconds"] = round(time.monotonic() - started, 1)
            write_results(args.out, results)
            print(
                f"error: interrupted by {signals.signal_name(status)}; results so far in {args.out}",
                file=sys.stderr,
            )
            return status
    failed = [n for n, p in results["parts"].items() if p["status"] == "failed"]
    print(markdown(results), end="")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
