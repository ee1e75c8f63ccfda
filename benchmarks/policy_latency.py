"""Latency of one decision through the public API: ``progport.Policy.act`` on a 320x160 heightmap.

Run: ``.venv/bin/python benchmarks/policy_latency.py [--repeats 30] [--task put-blocks-in-bowls]``.

The policy (default: learned grounding + the shipped transporter, CPU) is loaded once; the first
decision is timed apart (warm-up: lazy weights, allocator), then ``--repeats`` decisions on the first
observation of a test episode are timed one after another on one torch thread. The instruction is the
same each time, so the parse is the parser's cached one, as for a controller repeating a command; the
grounding and the action module run in full each time. Prints one JSON line: load and warm-up seconds,
p50/p90/mean/max milliseconds of the repeats, the machine's CPU count and the settings.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Sequence
from typing import Any


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0-1) of ``values``, linearly interpolated."""
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


def scene(task: str, seed: int) -> Any:
    """The first observation of test episode ``seed`` of ``task`` (an ``Observation``)."""
    from progport.tasks.env import TabletopEnv

    env = TabletopEnv(task, split="test")
    try:
        env.begin(seed)
        obs, _ = env.current()
    finally:
        env.close()
    return obs


def time_decisions(policy: Any, obs: Any, repeats: int) -> tuple[float, list[float]]:
    """(seconds of the first ``policy.act``, milliseconds of each of ``repeats`` more), min_confidence 0
    (time the decision, never abstain); a repeat choosing another action is a RuntimeError."""
    start = time.perf_counter()
    first = policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=0.0)
    warmup_s = time.perf_counter() - start
    times_ms = []
    for _ in range(repeats):
        start = time.perf_counter()
        decision = policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=0.0)
        times_ms.append((time.perf_counter() - start) * 1000.0)
        if decision.pick != first.pick or decision.place != first.place:
            raise RuntimeError("the same observation gave a different action")
    return warmup_s, times_ms


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="timed decisions after the warm-up")
    parser.add_argument("--task", default="put-blocks-in-bowls", help="benchmark task of the scene")
    parser.add_argument("--seed", type=int, default=10001, help="test episode seed of the scene")
    parser.add_argument("--grounding", default="learned")
    parser.add_argument("--action", default="transporter")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be at least 1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")

    import torch

    torch.set_num_threads(1)

    import progport

    obs = scene(args.task, args.seed)
    start = time.perf_counter()
    policy = progport.Policy.load(grounding=args.grounding, action=args.action)
    load_s = time.perf_counter() - start
    try:
        warmup_s, times_ms = time_decisions(policy, obs, args.repeats)
    except RuntimeError as err:
        print(f"error: {err}", file=sys.stderr)
        return 1
    record = {
        "grounding": args.grounding,
        "action": args.action,
        "task": args.task,
        "seed": args.seed,
        "instruction": obs.instruction,
        "threads": torch.get_num_threads(),
        "repeats": args.repeats,
        "load_s": round(load_s, 3),
        "first_decision_s": round(warmup_s, 3),
        "p50_ms": round(percentile(times_ms, 0.5), 1),
        "p90_ms": round(percentile(times_ms, 0.9), 1),
        "mean_ms": round(statistics.fmean(times_ms), 1),
        "max_ms": round(max(times_ms), 1),
        "cpus": os.cpu_count(),
        "machine": platform.processor() or platform.machine(),
    }
    print(json.dumps(record))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
