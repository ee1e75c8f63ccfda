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


def percentile(values: Sequence[float], q: float) -> float:
    """The ``q`` quantile (0-1) of ``values``, linearly interpolated."""
    ordered = sorted(values)
    position = q * (len(ordered) - 1)
    low = int(position)
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (ordered[high] - ordered[low]) * (position - low)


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
    from progport.tasks.env import TabletopEnv

    env = TabletopEnv(args.task, split="test")
    try:
        env.reset(seed=args.seed)
        obs, _ = env.current()
    finally:
        env.close()

    start = time.perf_counter()
    policy = progport.Policy.load(grounding=args.grounding, action=args.action)
    load_s = time.perf_counter() - start
    start = time.perf_counter()  # min_confidence 0: time the decision, never abstain
    first = policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=0.0)
    warmup_s = time.perf_counter() - start

    times_ms = []
    for _ in range(args.repeats):
        start = time.perf_counter()
        decision = policy.act(obs.rgb, obs.height, obs.instruction, min_confidence=0.0)
        times_ms.append((time.perf_counter() - start) * 1000.0)
        if decision.pick != first.pick or decision.place != first.place:
            print("error: the same observation gave a different action", file=sys.stderr)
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
