"""The ``heuristic`` action backend: perfect-grounding, naive-action reference with no learning.

Pick at the most interior pixel of the pick mask, place at the most interior pixel of the place mask,
yaw 0. For pushes, start behind the chosen object on the line through the target's interior point
and push through to that point. Instances are connected components of a mask's support (``progport.dsl.objects.support``).
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage

from progport.backends.action.base import ACTION, ActionBackend, ActionRequest, ActionResult
from progport.backends.options import NoOptions
from progport.core import workspace
from progport.core.records import Action, SE2Pose
from progport.dsl.objects import RELATIVE, support
from progport.errors import ProgportError

PUSH_ACTIONS = frozenset({"push"})
PUSH_BACKOFF_M = 0.04  # how far behind the object the spatula starts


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
        pick_scores = interior_score(request.pick_mask)
        pick_u, pick_v = most_interior(request.pick_mask, "pick")
        action = Action(pixel_pose(pick_u, pick_v), pixel_pose(place_u, place_v), "pick_place")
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
        inside = support(request.place_mask)[tuple(np.round(np.array(centres)).astype(int).T)]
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
