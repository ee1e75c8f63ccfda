"""Scores of ``--grounding learned`` through the real CLI, per task and split, as a Markdown table.

Run: ``.venv/bin/python benchmarks/learned_grounding.py [--checkpoint RUN] [--episodes 20]
[--splits train,heldout,test] [--action heuristic] [--tasks a,b] [--seed-offset 0]``.
``--split train`` seeds start at 0, the seeds of the first training demonstrations; ``heldout`` uses
the train vocabulary on seeds no demonstration used; ``val`` and ``test`` have the unseen colours,
shapes and objects (val to select on, test to report: docs/benchmark.md).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time

TASKS = "packing-shapes,put-blocks-in-bowls,packing-objects-seq,packing-boxes-pairs"


def score(task: str, split: str, args: argparse.Namespace) -> tuple[float, float]:
    """(score, seconds) of one ``progport run`` invocation."""
    command = [sys.executable, "-m", "progport.cli", "run", task, "--grounding", "learned", "--action",
               args.action, "--split", split, "--episodes", str(args.episodes), "--json"]  # fmt: skip
    if args.checkpoint:
        command += ["--grounding-checkpoint", args.checkpoint]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed: {done.stderr.strip().splitlines()[-1:]}")
    return float(json.loads(done.stdout.strip().splitlines()[-1])["score"]), time.perf_counter() - started


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--checkpoint", default=None, help="run folder or file (default: the shipped model)")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--splits", default="train,heldout,test")
    parser.add_argument("--action", default="heuristic")
    parser.add_argument("--tasks", default=TASKS)
    args = parser.parse_args()
    splits = args.splits.split(",")
    print(f"| task | {' | '.join(splits)} |")
    print(f"|---|{'---|' * len(splits)}")
    for task in args.tasks.split(","):
        cells = []
        for split in splits:
            value, seconds = score(task, split, args)
            cells.append(f"{value:.1f}")
            print(f"{task} {split}: {value:.1f} ({seconds:.0f} s)", file=sys.stderr)
        print(f"| {task} | {' | '.join(cells)} |", flush=True)
    print(
        f"\n{args.episodes} episodes per cell, action {args.action}, checkpoint {args.checkpoint or 'shipped'}"
    )


if __name__ == "__main__":
    main()
