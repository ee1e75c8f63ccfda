"""The ``heuristic`` action backend: a geometric reference with no learning.

Pick at the most interior pixel of the pick mask's instances that are not inside the place mask yet
(``progport.dsl.objects.is_inside``, the executor's test); when all are, re-seat the one that juts
out of the target most. Place where the picked footprint fits inside the free target (the place
mask's support, and the pixels the picked object covers there): where the objects still to place
would cover more than half of it (boxes that fill their container), ``plan_place``, snug against
walls and packed objects and leaving room for the rest; else ``fit_place``, with the most clearance,
inside the target less its rim, else anywhere in it (a hole of the object's own shape); failing all,
on top of the packed objects inside the target's whole region (stacked, but inside), else the most
interior pixel of the place mask at yaw 0 (``progport.backends.action.packing`` has the geometry).
For pushes, start behind the chosen object on the line through the target's interior point and push
through to that point. Instances are connected components of a mask's support.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from progport.backends.action.base import ACTION, ActionBackend, ActionRequest, ActionResult
from progport.backends.action.packing import (
    FIT_YAWS,
    Fit,
    aligning_yaws,
    fit_place,
    inner_area,
    plan_place,
)
from progport.backends.options import NoOptions
from progport.core import workspace
from progport.core.records import Action, SE2Pose
from progport.dsl.objects import (
    RELATIVE,
    Instance,
    ObjectSet,
    components,
    inside_region,
    is_inside,
    support,
)
from progport.errors import ProgportError

PUSH_ACTIONS = frozenset({"push"})
PUSH_BACKOFF_M = 0.04  # how far behind the object the spatula starts
TIGHT_FILL = 0.5  # objects still to place covering more than this share of the free target: pack snugly
WINDOW_PX = 4  # pixels around the target's region that the fits look at (beyond it nothing fits)


def interior_score(mask: np.ndarray) -> np.ndarray:
    """Distance of each mask pixel to the mask's border (0 outside): higher is more interior."""
    binary = support(mask)
    if not binary.any():
        return np.zeros(mask.shape, dtype=np.float32)
    return ndimage.distance_transform_edt(binary).astype(np.float32)


def most_interior(mask: np.ndarray, what: str) -> tuple[int, int]:
    """(row, col) of the most interior pixel of ``mask``; raises if the mask is empty."""
    score = interior_score(mask)
    if score.max() <= 0:
        raise ProgportError(
            f"heuristic action: the {what} mask is empty (no pixel reaches {RELATIVE} of a peak)"
        )
    u, v = np.unravel_index(int(np.argmax(score)), score.shape)
    return int(u), int(v)


def in_place(centres: list[tuple[float, float]], place: np.ndarray) -> np.ndarray:
    """(N,) whether each instance centre (row, col) lies in ``place``'s support (already pushed there)."""
    return support(place)[tuple(np.round(np.array(centres)).astype(int).T)]


def footprint(mask: np.ndarray, pick: tuple[int, int]) -> np.ndarray:
    """(N, 2) (row, col) offsets from ``pick`` of the pixels of the mask instance that holds it."""
    labels, _ = ndimage.label(support(mask))
    label = labels[pick]
    rows, cols = np.nonzero(labels == label) if label else (np.array([pick[0]]), np.array([pick[1]]))
    return np.stack([rows - pick[0], cols - pick[1]], axis=1)


def pixel_pose(u: int, v: int, yaw: float = 0.0) -> SE2Pose:
    """World pose of a heightmap pixel."""
    x, y = workspace.pix_to_xy(u, v)
    return SE2Pose(float(x), float(y), yaw)


def clamp_to_workspace(xy: np.ndarray, margin: float = 0.005) -> np.ndarray:
    """``xy`` moved inside the workspace rectangle (pushes that would start off the table start at its edge)."""
    return np.array(
        [
            np.clip(xy[0], workspace.X_MIN + margin, workspace.X_MAX - margin),
            np.clip(xy[1], workspace.Y_MIN + margin, workspace.Y_MAX - margin),
        ]
    )


@ACTION.register("heuristic")
class HeuristicAction(ActionBackend):
    """No learning: interior points of the grounding masks."""

    name = "heuristic"
    Options = NoOptions

    def __init__(self, options: NoOptions | None = None) -> None:
        self.options = options or NoOptions()

    def act(self, request: ActionRequest) -> ActionResult:
        place_scores = interior_score(request.place_mask)
        place_u, place_v = most_interior(request.place_mask, "place")
        if request.action in PUSH_ACTIONS:
            return self._push(request, place_scores, (place_u, place_v))
        place = ObjectSet(request.place_mask)
        region = inside_region(place)
        instances = _instances(request.pick_mask)
        waiting = [inst for inst in instances if not is_inside(inst, region)]
        free = support(request.place_mask)
        reseat = not waiting
        if reseat:  # all inside: re-seat the one that juts out of the target most
            waiting = [max(instances, key=lambda inst: int((inst.mask & ~region).sum()))]
            free = free | (waiting[0].mask & region)  # where it lies now is free once it is lifted
        pick_scores = interior_score(np.logical_or.reduce([inst.mask for inst in waiting]).astype(np.float32))
        pick_u, pick_v = most_interior(pick_scores, "pick")  # the thickest first: large objects pack first
        offsets = footprint(request.pick_mask, (pick_u, pick_v))
        others = [_centred(inst) for inst in waiting if not inst.mask[pick_u, pick_v]]
        fitted = place_fit(offsets, others, free, region, reseat)
        if fitted is not None:
            (place_u, place_v), yaw, place_scores = fitted
        else:
            yaw = 0.0
        action = Action(pixel_pose(pick_u, pick_v), pixel_pose(place_u, place_v, yaw), "pick_place")
        return ActionResult(action, pick_scores, place_scores)

    def _push(
        self, request: ActionRequest, place_scores: np.ndarray, target: tuple[int, int]
    ) -> ActionResult:
        """Push the instance farthest from the target, from behind it, through the target point."""
        binary = support(request.pick_mask)
        labels, count = ndimage.label(binary)
        if count == 0:
            raise ProgportError("heuristic action: the pick mask is empty (nothing to push)")
        target_xy = np.array(workspace.pix_to_xy(*target), dtype=np.float64)
        centres = ndimage.center_of_mass(binary, labels, range(1, count + 1))
        centres_xy = np.array([workspace.pix_to_xy(u, v) for u, v in centres], dtype=np.float64)
        # Only instances outside the target region still need pushing.
        inside = in_place(centres, request.place_mask)
        candidates = np.flatnonzero(~inside) if (~inside).any() else np.arange(count)
        dists = np.linalg.norm(centres_xy[candidates] - target_xy, axis=1)
        chosen = centres_xy[candidates[int(np.argmax(dists))]]
        direction = target_xy - chosen
        norm = float(np.linalg.norm(direction))
        unit = direction / norm if norm > 1e-9 else np.array([1.0, 0.0])
        start = clamp_to_workspace(chosen - PUSH_BACKOFF_M * unit)
        yaw = float(np.arctan2(unit[1], unit[0]))
        action = Action(
            SE2Pose(float(start[0]), float(start[1]), yaw),
            SE2Pose(float(target_xy[0]), float(target_xy[1]), yaw),
            "push",
        )
        pick_scores = binary.astype(np.float32)
        return ActionResult(action, pick_scores, place_scores)


def _instances(mask: np.ndarray) -> list[Instance]:
    """The mask's instances; its smaller components too when it has no other (a thin object grounded
    weakly is still an object to pick). Raises if the mask is empty."""
    objects = ObjectSet(mask)
    if objects.instances:
        return list(objects.instances)
    most_interior(mask, "pick")  # raises the empty-mask error
    return list(components(objects.support, min_pixels=1))


def _centred(instance: Instance) -> np.ndarray:
    """(N, 2) (row, col) offsets of an instance's pixels from its centre pixel (its footprint)."""
    pixels = np.argwhere(instance.mask)
    return pixels - np.rint(pixels.mean(axis=0)).astype(int)


def place_fit(
    offsets: np.ndarray, others: list[np.ndarray], free: np.ndarray, region: np.ndarray, reseat: bool = False
) -> Fit | None:
    """Where footprint ``offsets`` goes: planned snugly when it and ``others`` fill the ``free`` target;
    else with the most clearance wholly inside the target less its rim; else anywhere in the target (a
    hole of the object's own shape; not to ``reseat`` an object that juts out, which would put it back);
    else on top of the packed objects inside ``region`` less its rim (stacked, but inside: stacking
    can hide what is below, so it comes last). Fits run in a window around ``region``."""
    rows, cols = np.nonzero(ndimage.binary_dilation(region, iterations=WINDOW_PX) | free)
    if not len(rows):
        return None
    window = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    target, inside = free[window], region[window]
    yaws = FIT_YAWS + aligning_yaws(offsets, inside)  # edges parallel to the container's
    tight = len(offsets) + sum(len(o) for o in others) > TIGHT_FILL * target.sum()
    fitted = plan_place(offsets, others, target, yaws, frame=inside) if tight else None
    areas = (
        (inner_area(target), inner_area(inside))
        if reseat
        else (inner_area(target), target, inner_area(inside))
    )
    for area in areas:
        if fitted is None:
            fitted = fit_place(offsets, area, yaws)
    if fitted is None:
        return None
    (u, v), yaw, scores = fitted
    full = np.zeros(free.shape, dtype=np.float32)
    full[window] = scores
    return (u + window[0].start, v + window[1].start), yaw, full
