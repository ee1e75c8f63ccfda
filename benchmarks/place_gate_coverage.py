"""How often the expert's place lies inside Q_place's output gate, per task: suction gate vs object gate.

For the first N train demonstrations of each task (grounded as ``progport train`` grounds them), the
gate of ``place_gate="suction"`` (the place map, where the suction cup goes) and of
``place_gate="object"`` (the map shifted so that the picked instance's centre lands in it) is read at
the expert's place pixel and rotation bin. A share well below 1 means the output fusion fights the
expert there (docs/transporter.md, "Rings are picked on their rim").

    python benchmarks/place_gate_coverage.py --data data --demos 20 \
        --tasks towers-of-hanoi,assembling-kits,packing-boxes-pairs [--grounding oracle]

Demonstrations that are missing are generated into ``--data`` first (train split).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from progport.backends.action.transporter.config import profile
from progport.backends.action.transporter.place import PlaceModule
from progport.backends.grounding import create_grounding
from progport.ccg import Parser
from progport.dsl.executor import ProgramExecutor
from progport.pipeline.rollout.parsing import InstructionCache
from progport.pipeline.training.demos_source import demo_steps, ensure_demos
from progport.pipeline.training.sample_bank import build_bank

GATES = ("suction", "object")


def coverage(folder: Path, demos: int, grounding: str) -> dict[str, float]:
    """Share of the task's grounded steps whose expert (pixel, rotation) lies inside each gate (> 0.5)."""
    executor, parses = ProgramExecutor(create_grounding(grounding)), InstructionCache(Parser())
    base = profile("cpu-small").model
    bank, _ = build_bank(
        demo_steps(folder, demos), base, executor, parses
    )  # samples do not depend on the gate
    t = bank.data.tensors()
    row: dict[str, float] = {}
    for gate in GATES:
        config = base.replace(place_gate=gate)
        gates = PlaceModule(config).gate(
            t["pick_map"].float(), t["place_map"].float(), t["action_id"], t["pick_pixel"]
        )
        rotation = (
            t["place_rotation_bin"] if gates.shape[1] > 1 else torch.zeros_like(t["place_rotation_bin"])
        )
        rows, cols = t["place_pixel"][:, 0], t["place_pixel"][:, 1]
        inside = gates[torch.arange(len(gates)), rotation, rows, cols] > 0.5
        row["steps"] = float(len(gates))
        row[gate] = float(inside.float().mean())
    return row


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", required=True, help="comma-separated task ids")
    p.add_argument("--data", type=Path, required=True, help="demonstrations folder (train split)")
    p.add_argument("--demos", type=int, default=20, help="demonstrations per task")
    p.add_argument("--grounding", default="oracle", help="grounding backend the maps come from")
    p.add_argument("--json", action="store_true", help="one JSON line per task instead of a table")
    args = p.parse_args()
    if not args.json:
        print("| task | steps | expert place inside the suction gate | inside the object gate |")
        print("|---|---|---|---|")
    for task in args.tasks.split(","):
        folder, _ = ensure_demos(task, args.demos, args.data)
        row = coverage(folder, args.demos, args.grounding)
        if args.json:
            print(json.dumps({"task": task, **row}))
        else:
            print(f"| {task} | {row['steps']:.0f} | {row['suction']:.2f} | {row['object']:.2f} |")


if __name__ == "__main__":
    main()
