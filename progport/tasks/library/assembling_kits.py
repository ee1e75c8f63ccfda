"""assembling-kits: put five shapes, one instruction at a time, into the matching holes of a kit."""

from __future__ import annotations

import itertools
import math
from collections import defaultdict

from progport.core.vocabulary import colors_for
from progport.tasks import instructions
from progport.tasks.assets import kit as kit_assets
from progport.tasks.assets import shapes
from progport.tasks.base import Goal, Task, register_task
from progport.tasks.geometry import make_pose, quat_yaw
from progport.tasks.instructions import LOCATIONS
from progport.tasks.library import _kitting as kt
from progport.tasks.scene import PlacementError, Scene

N_SHAPES = len(kit_assets.SLOTS)
MAX_REPEATS = len(LOCATIONS)  # a shape may fill at most 3 holes: left / middle / right name them
LOC_MARGIN = 0.03  # world-y gap between same-shape holes so their left-to-right order is clear
KIT_TRIES = 50
KIT_FOOTPRINT = (*kit_assets.KIT_SIZE, kit_assets.KIT_HEIGHT)


@register_task
class AssemblingKits(Task):
    """Put each shape into its hole of the kit, following one instruction per step.

    Task Description: a kit (0.28 x 0.2 m plate) with five shaped recesses and five shapes that fit
    them (shapes may repeat); "put the {color} {shape} in the {loc}{shape} hole", where {loc} is
    "left " / "middle " / "right " (world y order of that shape's holes) only when the shape repeats.
    Randomizations: the shapes (split shapes, with replacement, at most 3 alike), their colours
    (split colours; colour + shape unique), the kit's pose, each hole's yaw, shape poses, the order.
    Success: 0.2 per shape placed on its hole within 1 cm and 15 degrees (modulo its symmetry).
    """

    id = "assembling-kits"
    template = "put the {color} {shape} in the {loc}{shape} hole"
    words = ("put", "the", "in", "hole")
    max_steps = N_SHAPES

    @classmethod
    def slot_values(cls, split: str) -> dict[str, tuple[str, ...]]:
        """{loc} is "" (a unique shape) or "left " / "middle " / "right " (one of a repeated shape's holes)."""
        locs = ("", *(f"{loc} " for loc in LOCATIONS))
        return instructions.slot_values(cls.template, split, own={"loc": locs})

    def build(self, scene: Scene) -> None:
        rng = scene.rng
        names = self._sample_names(scene)
        kit_pose = scene.random_pose(KIT_FOOTPRINT, z=0.0, margin=kt.PLACE_MARGIN, reserve=False)
        holes, kx, ky, kyaw = [], kit_pose[0][0], kit_pose[0][1], quat_yaw(kit_pose[1])
        for _ in range(KIT_TRIES):
            yaws = [round(float(y), 6) for y in rng.uniform(0.0, 2 * math.pi, N_SHAPES)]
            holes = [kit_assets.KitHole(n, i, y) for i, (n, y) in enumerate(zip(names, yaws, strict=True))]
            locs = self._hole_locations(holes, (kx, ky, kyaw))
            if locs is not None:
                break
            kyaw = float(rng.uniform(0.0, 2 * math.pi))
        else:
            raise PlacementError("no kit yaw orders the repeated shapes' holes clearly left to right")
        kit_pose = make_pose(kx, ky, 0.0, kyaw)
        scene.reserve(kit_pose, KIT_FOOTPRINT)
        kit = scene.add(
            kit_assets.kit_urdf(scene.assets, holes),
            kit_pose,
            name="kit",
            category="kit",
            concepts={"kit"},
            size=KIT_FOOTPRINT,
            fixed=True,
        )
        # Only touching contacts reach the solver: shapes resting 2.5 mm from the recess walls would
        # otherwise add dozens of idle contact constraints per step.
        scene.client.changeDynamics(kit, -1, contactProcessingThreshold=0.0)
        colors = self._sample_colors(scene, names)
        objs = [kt.place_shape(scene, n, c) for n, c in zip(names, colors, strict=True)]
        parts = [self._add_hole(scene, kit, (kx, ky, kyaw), h) for h in holes]
        order = [int(i) for i in rng.permutation(N_SHAPES)]
        for i in order:
            hx, hy, hyaw = kit_assets.world_pose((kx, ky, kyaw), holes[i])
            target = make_pose(hx, hy, kit_assets.BASE_HEIGHT + shapes.SHAPE_HEIGHT / 2, hyaw)
            text = self.instruction(color=colors[i], shape=names[i], loc=locs[i])
            scene.add_goal(
                Goal(
                    objects=(objs[i],),
                    targets=(target,),
                    symmetries=(shapes.symmetry(names[i]),),
                    share=1.0 / N_SHAPES,
                    instruction=text,
                    place_parts=(parts[i],),
                )
            )
        scene.instruction = scene.goals[0].instruction or ""

    @staticmethod
    def _sample_names(scene: Scene) -> list[str]:
        pool = kt.shapes_of(scene)
        while True:
            names = [str(n) for n in scene.rng.choice(pool, N_SHAPES)]
            if max(names.count(n) for n in names) <= MAX_REPEATS:
                return names

    @staticmethod
    def _sample_colors(scene: Scene, names: list[str]) -> list[str]:
        palette = list(colors_for(scene.split))
        colors: list[str] = []
        for name in names:
            used = {c for n, c in zip(names, colors, strict=False) if n == name}
            colors.append(str(scene.rng.choice([c for c in palette if c not in used])))
        return colors

    @staticmethod
    def _hole_locations(
        holes: list[kit_assets.KitHole], kit_pose: tuple[float, float, float]
    ) -> list[str] | None:
        """The "{loc} " word per hole ("" for unique shapes); None if some same-shape holes are too close in y."""
        groups: dict[str, list[int]] = defaultdict(list)
        for i, h in enumerate(holes):
            groups[h.shape].append(i)
        locs = [""] * len(holes)
        for members in groups.values():
            if len(members) == 1:
                continue
            by_y = sorted(members, key=lambda i: kit_assets.world_pose(kit_pose, holes[i])[1])
            ys = [kit_assets.world_pose(kit_pose, holes[i])[1] for i in by_y]
            if min(b - a for a, b in itertools.pairwise(ys)) < LOC_MARGIN:
                return None
            words = ("left", "right") if len(by_y) == 2 else LOCATIONS
            for i, word in zip(by_y, words, strict=True):
                locs[i] = f"{word} "
        return locs

    @staticmethod
    def _add_hole(
        scene: Scene, kit: int, kit_pose: tuple[float, float, float], hole: kit_assets.KitHole
    ) -> int:
        x, y, yaw = kit_assets.world_pose(kit_pose, hole)
        spec = shapes.spec(hole.shape)
        return scene.add_virtual(
            kt.keyhole(kit_assets.hole_footprint(kit_pose, hole)),
            name=f"{hole.shape} hole",
            category="hole",
            concepts=spec.words | {"hole"},
            shape=hole.shape,
            size=(2 * shapes.SHAPE_RADIUS, 2 * shapes.SHAPE_RADIUS, kit_assets.TOP_HEIGHT),
            pose=make_pose(x, y, kit_assets.BASE_HEIGHT, yaw),
            host=kit,
        )
