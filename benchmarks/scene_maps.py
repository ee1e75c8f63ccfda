"""How well each vision-only ``scene()`` map covers the scene's objects, per task (no CLIP needed).

For the first seeds of each task's first split: recall of the current goal's pick and place pixels
(what must survive ``scene()`` for the program to act), and precision against every segmented object
pixel. ``uniform`` keeps everything (recall 1, precision = object share of the table).

    python benchmarks/scene_maps.py [--episodes 3] [--tasks a,b]
"""

from __future__ import annotations

import argparse

import numpy as np

from progport.backends.grounding.objectness import SCENE_MAPS
from progport.tasks.env import TabletopEnv
from progport.tasks.registry import TASKS, get_task
from progport.tasks.seeds import split_seed


def measure(task: str, episodes: int) -> dict[str, tuple[float, float, float]]:
    """{map name: (pick recall, place recall, object precision)} averaged over episodes."""
    split = get_task(task).splits[0]
    env = TabletopEnv(task, split=split)
    rows: dict[str, list[tuple[float, float, float]]] = {name: [] for name in SCENE_MAPS.names()}
    try:
        for k in range(episodes):
            env.begin(split_seed(split, k))
            obs, privileged = env.current()
            assert privileged.pick_target is not None and privileged.place_target is not None
            objects = privileged.segm > 0
            for name in rows:
                kept = SCENE_MAPS.get(name)(obs) >= 0.5
                pick = float(kept[privileged.pick_target].mean()) if privileged.pick_target.any() else 1.0
                place = float(kept[privileged.place_target].mean()) if privileged.place_target.any() else 1.0
                precision = float(objects[kept].mean()) if kept.any() else 0.0
                rows[name].append((pick, place, precision))
    finally:
        env.close()
    return {name: tuple(np.mean(values, axis=0)) for name, values in rows.items()}  # type: ignore[misc]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--tasks", default=None, help="comma-separated task ids (default: all)")
    args = parser.parse_args()
    tasks = args.tasks.split(",") if args.tasks else TASKS.names()
    print("| task | map | pick recall | place recall | object precision |")
    print("|---|---|---|---|---|")
    for task in tasks:
        for name, (pick, place, precision) in measure(task, args.episodes).items():
            print(f"| {task} | {name} | {pick:.3f} | {place:.3f} | {precision:.3f} |")


if __name__ == "__main__":
    main()
