"""towers-of-hanoi: move three rings between the pegs of a stand in the 7 moves of the optimal solution."""

from __future__ import annotations

import numpy as np
from scipy.ndimage import distance_transform_edt

from progport.core import workspace as ws
from progport.core.records import Action, Privileged
from progport.core.vocabulary import colors_for
from progport.tasks import instructions
from progport.tasks.assets.hanoi import RINGS, StandSpec, peg_points, ring_urdf, stand_urdf, tower_bottoms
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.demonstrator import place_action
from progport.tasks.geometry import disc_polygon, make_pose
from progport.tasks.library._careful_pick_place import CarefulMotion, CarefulPickPlace
from progport.tasks.primitives import MotionPrimitive
from progport.tasks.scene import Scene

HANOI_LOCATIONS = ("lighter brown side", "middle of the stand", "darker brown side")  # pegs, -y to +y
STAND = StandSpec()
START_PEG, GOAL_PEG = 0, 2  # lighter brown side -> darker brown side, as in CLIPort
SITE_RADIUS = 0.011  # peg sites are painted inside the rings' holes (inner radius 1.5 cm)
GRIP_BORDER = 2  # pixels between the suction point and the ring's outline
ON_PEG_EPS = RINGS[0].inner - STAND.peg_radius + 0.002
SITE_CONCEPTS: tuple[frozenset[str], ...] = (
    frozenset({"stand", "side", "brown", "lighter"}),
    frozenset({"stand"}),
    frozenset({"stand", "side", "brown", "darker"}),
)

RING_MOTION = CarefulMotion()
Move = tuple[int, int, int]  # (ring index, from peg, to peg)


def solve_hanoi(n: int, source: int, target: int, spare: int) -> list[Move]:
    """The optimal move sequence (2**n - 1 moves) for rings 0..n-1 (0 smallest), by depth-first recursion."""
    if n == 0:
        return []
    return [
        *solve_hanoi(n - 1, source, spare, target),
        (n - 1, source, target),
        *solve_hanoi(n - 1, spare, target, source),
    ]


@register_task
class TowersOfHanoi(Task):
    """Move the three rings from the lighter to the darker brown side of the stand, one move at a time.

    Task Description: a stand with three pegs (lighter brown side, middle, darker brown side) and three
    rings of decreasing size stacked on the lighter side; one instruction per move of the optimal
    7-move solution, "move the {color} ring to the {hanoi_loc}".
    Randomizations: the stand's position and yaw (any), the three ring colours (distinct, from the
    split's colours).
    Success: fraction of the 7 moves done; a move counts when its ring sits on the named peg (centre
    within 1.2 cm of the peg's axis, below the peg's top).
    """

    id = "towers-of-hanoi"
    template = "move the {color} ring to the {hanoi_loc}"
    words = ("move", "the", "to", "lighter", "side", "middle", "of", "stand", "darker")
    max_steps = 14

    @classmethod
    def slot_values(cls, split: str) -> dict[str, tuple[str, ...]]:
        return instructions.slot_values(cls.template, split, own={"hanoi_loc": HANOI_LOCATIONS})

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        yaw = float(rng.uniform(-np.pi, np.pi))
        stand_pose = scene.random_pose((STAND.depth, STAND.length, 0.0), z=0.0, yaw=yaw)
        stand = scene.add(
            stand_urdf(scene.assets, STAND),
            stand_pose,
            name="stand",
            category="stand",
            concepts={"stand", "brown"},
            color="brown",
            size=(STAND.depth, STAND.length, STAND.thickness + STAND.peg_height),
            fixed=True,
            recolor=False,
        )
        pegs = peg_points(STAND, stand_pose)
        sites = [
            scene.add_virtual(
                disc_polygon(float(x), float(y), SITE_RADIUS, sides=12),
                name=name,
                category="peg",
                concepts=concepts,
                color="brown",
                size=(2 * SITE_RADIUS, 2 * SITE_RADIUS, 0.0),
                pose=make_pose(float(x), float(y), float(z)),
                host=stand,
            )
            for (x, y, z), name, concepts in zip(pegs, HANOI_LOCATIONS, SITE_CONCEPTS, strict=True)
        ]
        colors = [str(c) for c in rng.choice(colors_for(scene.split), len(RINGS), replace=False)]
        rings = []
        x, y, z = pegs[START_PEG]
        for i, (spec, bottom) in enumerate(zip(RINGS, tower_bottoms(float(z)), strict=True)):
            rings.append(
                scene.add(
                    ring_urdf(scene.assets, spec),
                    make_pose(float(x), float(y), bottom, yaw),
                    name=f"{colors[i]} ring",
                    category="ring",
                    concepts={"ring", colors[i]},
                    color=colors[i],
                    size=(2 * spec.outer, 2 * spec.outer, spec.height),
                )
            )
        moves = solve_hanoi(len(RINGS), START_PEG, GOAL_PEG, 3 - START_PEG - GOAL_PEG)
        for ring, _, peg in moves:
            px, py, pz = pegs[peg]
            scene.add_goal(
                Goal(
                    objects=(rings[ring],),
                    targets=(make_pose(float(px), float(py), float(pz)),),
                    symmetries=(0.0,),
                    pos_eps=ON_PEG_EPS,
                    share=1.0 / len(moves),
                    instruction=self.instruction(color=colors[ring], hanoi_loc=HANOI_LOCATIONS[peg]),
                    place_parts=(sites[peg],),
                )
            )
        scene.extras["pegs"] = pegs[:, :2]
        scene.extras["peg_top"] = float(pegs[0][2]) + STAND.peg_height
        scene.instruction = scene.goals[0].instruction or ""

    def make_primitive(self) -> MotionPrimitive:
        """Rings are sucked off and lowered onto stacks gently, so the rings below stay put."""
        return CarefulPickPlace(RING_MOTION)

    def progress(self, scene: Scene, goal_index: int) -> float | None:
        """1 when the move's ring sits on its peg: centre near the peg's axis and below its top."""
        goal = scene.goals[goal_index]
        (x, y, z), _ = scene.pose(goal.objects[0])
        (tx, ty, _), _ = goal.targets[0]
        on_axis = float(np.hypot(x - tx, y - ty)) <= goal.pos_eps
        return float(on_axis and z < scene.extras["peg_top"])

    def oracle(self, scene: Scene, privileged: Privileged) -> Action | None:
        """Move the current goal's ring (its pick mask) onto the named peg (its place mask).

        The ring is sucked near its outer rim, away from the peg it sits on, so the cup keeps clear
        of the peg's top.
        """
        if privileged.pick_target is None or privileged.place_target is None:
            return None
        if not privileged.pick_target.any() or not privileged.place_target.any():
            return None
        ring = _majority(privileged.segm[privileged.pick_target])
        site = _majority(privileged.segm[privileged.place_target])
        mask = privileged.segm == ring
        (cx, cy, _), _ = scene.pose(ring)
        pegs = np.asarray(scene.extras["pegs"])
        peg = pegs[int(np.argmin(np.hypot(pegs[:, 0] - cx, pegs[:, 1] - cy)))]
        return place_action(scene, ring, scene.pose(site), 0.0, grip_pixel(mask, peg))


def _majority(ids: np.ndarray) -> int:
    values, counts = np.unique(ids, return_counts=True)
    return int(values[int(np.argmax(counts))])


def grip_pixel(mask: np.ndarray, avoid: np.ndarray) -> tuple[int, int]:
    """The pixel of ``mask`` at least ``GRIP_BORDER`` pixels inside it that lies farthest from ``avoid`` (x, y)."""
    inside = distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]
    ok = inside >= min(GRIP_BORDER, float(inside.max()))
    rows, cols = np.nonzero(ok)
    xs, ys = ws.pix_to_xy(rows, cols)
    k = int(np.argmax(np.hypot(xs - avoid[0], ys - avoid[1])))
    return int(rows[k]), int(cols[k])
