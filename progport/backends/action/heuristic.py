"""The ``heuristic`` action backend: a geometric reference with no learning.

Pick at the most interior pixel of the pick mask's instances that are not in the place mask yet.
Place where the picked instance's footprint fits inside the place mask: for each of ``FIT_YAWS``
the footprint, turned about the pick point, is slid over the place mask (one FFT correlation), and
the place is the position and yaw where it fits with the most clearance (``fit_place``); where it
fits nowhere, the most interior pixel of the place mask at yaw 0. For pushes, start behind the
chosen object on the line through the target's interior point and push through to that point.
Instances are connected components of a mask's support (``progport.dsl.objects.support``).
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
FIT_YAWS = tuple(np.deg2rad(np.arange(0.0, 180.0, 15.0)))  # turns tried to fit a footprint into its target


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
    """(N,) whether each instance centre (row, col) lies in ``place``'s support (already placed)."""
    return support(place)[tuple(np.round(np.array(centres)).astype(int).T)]


def outside(mask: np.ndarray, place: np.ndarray) -> np.ndarray:
    """``mask`` without its instances whose centre lies in ``place``'s support (already placed objects)."""
    labels, count = ndimage.label(support(mask))
    if count == 0:
        return mask
    placed = 1 + np.flatnonzero(
        in_place(ndimage.center_of_mass(labels > 0, labels, range(1, count + 1)), place)
    )
    return np.where(np.isin(labels, placed), 0.0, mask).astype(mask.dtype)


def footprint(mask: np.ndarray, pick: tuple[int, int]) -> np.ndarray:
    """(N, 2) (row, col) offsets from ``pick`` of the pixels of the mask instance that holds it."""
    labels, _ = ndimage.label(support(mask))
    label = labels[pick]
    rows, cols = np.nonzero(labels == label) if label else (np.array([pick[0]]), np.array([pick[1]]))
    return np.stack([rows - pick[0], cols - pick[1]], axis=1)


def fit_place(
    offsets: np.ndarray, target: np.ndarray, yaws: tuple[float, ...] = FIT_YAWS
) -> tuple[tuple[int, int], float, np.ndarray] | None:
    """Where and at which yaw footprint ``offsets`` (about the pick point) lies wholly inside ``target``.

    Returns the pick point's destination (row, col) with the most clearance (distance to where the
    footprint stops fitting) over all yaws, that yaw and its clearance map; None if it fits nowhere.
    """
    from scipy.signal import fftconvolve

    best: tuple[float, tuple[int, int], float, np.ndarray] | None = None
    area = target.astype(np.float32)
    for yaw in yaws:
        c, s = np.cos(yaw), np.sin(yaw)  # a turn by +yaw about world z: (x, y) = (col, row) directions
        rows = np.rint(s * offsets[:, 1] + c * offsets[:, 0]).astype(int)
        cols = np.rint(c * offsets[:, 1] - s * offsets[:, 0]).astype(int)
        reach = int(max(np.abs(rows).max(), np.abs(cols).max()))
        kernel = np.zeros((2 * reach + 1, 2 * reach + 1), dtype=np.float32)
        kernel[reach + rows, reach + cols] = 1.0
        # inside[q] = sum_s target[q + s]: a correlation, i.e. a convolution with the flipped kernel
        inside = fftconvolve(area, kernel[::-1, ::-1], mode="same")
        fits = inside >= kernel.sum() - 0.5
        if not fits.any():
            continue
        clearance = ndimage.distance_transform_edt(fits).astype(np.float32)
        depth = float(clearance.max())
        if best is None or depth > best[0] + 1e-6:
            u, v = np.unravel_index(int(np.argmax(clearance)), clearance.shape)
            best = (depth, (int(u), int(v)), float(yaw), clearance)
    if best is None:
        return None
    _, pixel, yaw, clearance = best
    return pixel, yaw, clearance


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
        pick_scores = interior_score(outside(request.pick_mask, request.place_mask))
        if pick_scores.max() <= 0:  # everything is in place already: the executor still asks for a move
            pick_scores = interior_score(request.pick_mask)
        pick_u, pick_v = most_interior(pick_scores, "pick")
        fitted = fit_place(footprint(request.pick_mask, (pick_u, pick_v)), support(request.place_mask))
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
