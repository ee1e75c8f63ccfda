"""Where the methods of a ``progport experiment`` differ: scores by the unseen words of each instruction.

Run: ``.venv/bin/python benchmarks/experiment_breakdown.py EXPERIMENT_DIR [--out breakdown.md]``.

It reads ``results.json`` and every row's episode log (``evals/<model>/episodes-<grounding>-test.jsonl``,
under the experiment's ``--evals`` folder when it had one),
rebuilds each evaluated episode's scene from its seed to read its first instruction, and reports, per
task and row, the mean reward of the episodes whose instruction holds test-only words (unseen colours,
shapes, objects) against those that hold none, and the mean reward per unseen word. Measured, not
modelled: every number comes from the recorded episodes.
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from collections.abc import Iterable
from pathlib import Path

from progport.core.vocabulary import test_only_words
from progport.io.atomic import atomic_write_text
from progport.pipeline.experiments.report import series_label
from progport.tasks.env import TabletopEnv


def episodes(path: Path, task: str) -> dict[int, float]:
    """Seed -> reward of every finished ``task`` episode of one log (a multi model's holds every task)."""
    rewards: dict[int, float] = {}
    for line in path.read_text().splitlines()[1:]:
        row = json.loads(line)
        if row["task"] == task:
            rewards[int(row["seed"])] = float(row["reward"])
    return rewards


def first_instructions(task: str, seeds: Iterable[int]) -> dict[int, str]:
    """The first instruction of each test episode of ``task``, rebuilt from its seed."""
    env = TabletopEnv(task, "test")
    try:
        found = {}
        for seed in sorted(set(seeds)):
            env.begin(seed)
            found[seed] = env.current()[0].instruction
        return found
    finally:
        env.close()


def mean(values: list[float]) -> str:
    return f"{100 * sum(values) / len(values):.1f} ({len(values)})" if values else "-"


def breakdown(folder: Path) -> str:
    """The markdown report of one experiment folder."""
    results = json.loads((folder / "results.json").read_text())
    unseen = test_only_words()
    logs: dict[str, list[tuple[str, dict[int, float]]]] = defaultdict(list)
    shared = results["config"].get("evals")
    evals = Path(shared) if shared else folder / "evals"
    for row in results["rows"]:
        model = Path(row["model"]).name
        log = evals / model / f"episodes-{row['grounding']}-test.jsonl"
        label = series_label((row["method"], row["setting"], row["grounding"], row.get("trained_with", "none")))
        logs[row["task"]].append((label, episodes(log, row["task"])))
    lines = [f"# Breakdown of {folder.name} by unseen words", ""]
    for task, rows in logs.items():
        instructions = first_instructions(task, {s for _, rewards in rows for s in rewards})
        words = {s: sorted(set(text.lower().split()) & unseen) for s, text in instructions.items()}
        vocabulary = sorted({w for found in words.values() for w in found})
        header = ["row", "unseen words", "seen words only", *vocabulary]
        lines += [f"## {task}", "", "| " + " | ".join(header) + " |", "|---" * len(header) + "|"]
        for label, rewards in rows:
            split = [
                mean([r for s, r in rewards.items() if words[s]]),
                mean([r for s, r in rewards.items() if not words[s]]),
            ]
            per_word = [mean([r for s, r in rewards.items() if w in words[s]]) for w in vocabulary]
            lines.append("| " + " | ".join([label, *split, *per_word]) + " |")
        lines.append("")
    lines.append("Cells: mean reward x100 (episodes). Words: the first instruction's test-only words.")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("experiment", type=Path)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    report = breakdown(args.experiment)
    if args.out is not None:
        atomic_write_text(args.out, report)
    print(report, end="")


if __name__ == "__main__":
    main()
