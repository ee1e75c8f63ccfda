"""Simulator speed per task: seconds per reset, per step and per oracle episode, and MB per episode file.

Runs the scripted oracle for a few episodes per task in one process (optionally pinned to one core)
and compares seconds per episode with CLIPort's own environment measured on the same kind of
machine (benchmark-facts.md, "Peer timings"); the issue's target is at least 5x faster. Wall time
depends on how busy the machine is, so CPU time of this process is reported as well.

    .venv/bin/python benchmarks/sim_speed.py --episodes 5 --split test
    .venv/bin/python benchmarks/sim_speed.py --tasks put-blocks-in-bowls packing-boxes-pairs --json out.json
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from dataclasses import asdict, dataclass

import numpy as np

# CLIPort seconds per oracle episode (train, test) from benchmark-facts.md, keyed by progport task id.
PEER_SECONDS: dict[str, tuple[float, float]] = {
    "packing-shapes": (5.3, 4.9),
    "put-blocks-in-bowls": (7.6, 8.7),
    "separating-small-piles": (27.6, 31.5),
    "assembling-kits": (12.3, 12.9),
    "towers-of-hanoi": (16.0, 16.2),
    "align-rope": (14.5, 21.4),
    "packing-boxes-pairs": (17.3, 10.8),
}


@dataclass(frozen=True)
class TaskSpeed:
    """Measured means for one task and split."""

    task: str
    split: str
    episodes: int
    mean_reward: float
    steps_per_episode: float
    reset_s: float
    step_s: float
    episode_s: float
    episode_cpu_s: float
    mb_per_episode: float
    kb_per_step: float
    peer_s: float | None
    speedup: float | None


def measure(task: str, split: str, episodes: int, cache_dir: str | None) -> TaskSpeed:
    """Run ``episodes`` oracle episodes of ``task`` and time their parts."""
    from progport.tasks.dataset import EpisodeRecorder, encode
    from progport.tasks.env import TabletopEnv
    from progport.tasks.seeds import split_seed

    env = TabletopEnv(task, split=split, cache_dir=cache_dir)
    env.reset(seed=split_seed(split, 0))  # build the asset cache outside the timings
    resets, steps, totals, episode_wall, episode_cpu, sizes, step_counts = [], [], [], [], [], [], []
    for k in range(episodes):
        seed = split_seed(split, k)
        wall0, cpu0 = time.perf_counter(), time.process_time()
        env.reset(seed=seed)
        resets.append(time.perf_counter() - wall0)
        recorder = EpisodeRecorder(task, split, seed, "fast")
        recorder.observe(env.current())
        total, n = 0.0, 0
        while True:
            action = env.demonstrator_action()
            if action is None:
                break
            t = time.perf_counter()
            _, reward, terminated, truncated, _ = env.step(action)
            steps.append(time.perf_counter() - t)
            recorder.act(action, reward)
            recorder.observe(env.current())
            total += reward
            n += 1
            if terminated or truncated:
                break
        episode_wall.append(time.perf_counter() - wall0)
        episode_cpu.append(time.process_time() - cpu0)
        totals.append(total)
        step_counts.append(n)
        sizes.append(len(encode(recorder.episode())))
    env.close()
    peer = PEER_SECONDS.get(task)
    peer_s = None if peer is None else (peer[1] if split == "test" else peer[0])
    episode_s = float(np.mean(episode_wall))
    return TaskSpeed(
        task=task,
        split=split,
        episodes=episodes,
        mean_reward=float(np.mean(totals)),
        steps_per_episode=float(np.mean(step_counts)),
        reset_s=float(np.mean(resets)),
        step_s=float(np.mean(steps)) if steps else 0.0,
        episode_s=episode_s,
        episode_cpu_s=float(np.mean(episode_cpu)),
        mb_per_episode=float(np.mean(sizes)) / 1e6,
        kb_per_step=float(np.sum(sizes)) / max(1, int(np.sum(step_counts)) + episodes) / 1e3,
        peer_s=peer_s,
        speedup=None if peer_s is None else peer_s / episode_s,
    )


def main(argv: list[str] | None = None) -> int:
    """Measure the chosen tasks and print (and optionally save) the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", nargs="*", help="task ids (default: every registered task)")
    parser.add_argument("--split", default="test", choices=["train", "val", "test", "heldout"])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--one-core", action="store_true", help="pin this process to one CPU core")
    parser.add_argument("--cache-dir", default=None, help="asset cache folder (default: $PROGPORT_CACHE)")
    parser.add_argument("--json", dest="json_out", default=None, help="also write the results to this file")
    args = parser.parse_args(argv)
    if args.one_core and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})
    from progport.tasks.registry import get_task, task_names

    tasks = args.tasks or task_names()
    results = []
    header = (
        f"{'task':30s} {'split':5s} {'eps':>3s} {'reward':>6s} {'steps':>5s} {'reset s':>7s} {'step s':>6s} "
        f"{'ep s':>6s} {'ep cpu':>6s} {'MB/ep':>6s} {'KB/step':>7s} {'CLIPort':>7s} {'speedup':>7s}"
    )
    print(header)
    for task in tasks:
        split = args.split if args.split in get_task(task).splits else get_task(task).splits[-1]
        r = measure(task, split, args.episodes, args.cache_dir)
        results.append(r)
        peer = f"{r.peer_s:7.1f}" if r.peer_s is not None else f"{'-':>7s}"
        speed = f"{r.speedup:6.1f}x" if r.speedup is not None else f"{'-':>7s}"
        print(
            f"{r.task:30s} {r.split:5s} {r.episodes:3d} {r.mean_reward:6.3f} {r.steps_per_episode:5.1f} "
            f"{r.reset_s:7.3f} {r.step_s:6.3f} {r.episode_s:6.2f} {r.episode_cpu_s:6.2f} {r.mb_per_episode:6.3f} "
            f"{r.kb_per_step:7.1f} {peer} {speed}",
            flush=True,
        )
    if args.json_out:
        with open(args.json_out, "w") as handle:
            json.dump([asdict(r) for r in results], handle, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
