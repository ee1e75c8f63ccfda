"""align-rope's place map: "from A to B" as obj_span(A, B) against the paper's obj_union(A, B).

For the first test seeds: how many of the 20 bead targets each oracle-grounded place map covers, and
its overlap (IoU) with the simulator's place target (what gt grounding hands the action module); with
``--picture``, the three maps of the first seed over its heightmap colour image.

    python benchmarks/rope_place_maps.py [--episodes 10] [--picture docs/images/rope-place-maps.png]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from itertools import islice
from pathlib import Path

import numpy as np

from progport.backends.grounding import create_grounding
from progport.ccg import Parser
from progport.core import workspace as ws
from progport.dsl.executor import ProgramExecutor
from progport.dsl.program import Call
from progport.tasks.env import TabletopEnv
from progport.tasks.seeds import split_seeds


def as_union(node: Call) -> Call:
    """The program with every ``obj_span`` read as ``obj_union`` (the paper's semantics)."""
    op = "obj_union" if node.op == "obj_span" else node.op
    args = tuple(as_union(arg) if isinstance(arg, Call) else arg for arg in node.args)
    return replace(node, op=op, args=args)


def measure(episodes: int, picture: Path | None) -> list[dict[str, float]]:
    """Per seed: targets covered and IoU with the gt place target, for span and union."""
    env = TabletopEnv("align-rope", split="test")
    executor, parser = ProgramExecutor(create_grounding("oracle")), Parser()
    rows = []
    try:
        for index, seed in enumerate(islice(split_seeds("test"), episodes)):
            env.begin(seed)
            obs, privileged = env.current()
            program = parser.parse(obs.instruction).program
            assert program is not None and privileged.place_target is not None
            gt = privileged.place_target
            targets = [tuple(map(int, ws.xy_to_pix(x, y))) for x, y in env.scene.extras["targets"]]  # type: ignore[union-attr]
            maps = {}
            for name, prog in (("span", program), ("union", as_union(program))):
                place = executor.plan(prog, obs, privileged).step(0).goal.place.mask >= 0.5
                maps[name] = place
            row: dict[str, float] = {"seed": seed}
            for name, place in maps.items():
                row[f"{name}_targets"] = sum(bool(place[u, v]) for u, v in targets)
                row[f"{name}_iou"] = float((place & gt).sum() / (place | gt).sum())
            rows.append(row)
            if index == 0 and picture is not None:
                draw(picture, obs.rgb, {**maps, "gt": gt}, targets, obs.instruction)
    finally:
        env.close()
    return rows


def draw(
    path: Path, rgb: np.ndarray, maps: dict[str, np.ndarray], targets: list[tuple[int, ...]], title: str
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    captions = {
        "union": "obj_union(A, B) (paper)",
        "span": "obj_span(A, B) (progport)",
        "gt": "gt place target",
    }
    fig, axes = plt.subplots(1, 3, figsize=(9, 7.5))
    for ax, name in zip(axes, ("union", "span", "gt"), strict=True):
        ax.imshow(rgb)
        ax.imshow(np.ma.masked_where(~maps[name], maps[name]), cmap="autumn", alpha=0.55, vmin=0, vmax=1)
        rows, cols = zip(*targets, strict=True)
        ax.scatter(cols, rows, s=6, c="cyan", label="bead targets")
        covered = sum(bool(maps[name][u, v]) for u, v in targets)
        ax.set_title(f"{captions[name]}\n{covered} of {len(targets)} targets inside", fontsize=9)
        ax.set_axis_off()
    fig.suptitle(f'"{title}" (oracle grounding, test seed)', fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--picture", type=Path, default=None)
    args = parser.parse_args()
    rows = measure(args.episodes, args.picture)
    print("| seed | span: targets inside | span: IoU with gt | union: targets inside | union: IoU with gt |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['seed']} | {r['span_targets']:.0f} | {r['span_iou']:.2f} | {r['union_targets']:.0f} | "
            f"{r['union_iou']:.2f} |"
        )
    mean = {k: np.mean([r[k] for r in rows]) for k in rows[0] if k != "seed"}
    print(
        f"| mean | {mean['span_targets']:.1f} | {mean['span_iou']:.2f} | {mean['union_targets']:.1f} | "
        f"{mean['union_iou']:.2f} |"
    )


if __name__ == "__main__":
    main()
