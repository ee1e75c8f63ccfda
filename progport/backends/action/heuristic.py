"""The ``heuristic`` action backend: a geometric reference with no learning.

Pick at the most interior pixel of the pick mask's instances that are not in the place mask yet.
Place where the picked instance's footprint fits inside the place mask: for each of ``FIT_YAWS``
and the turns that align its edges with the target's, the footprint, turned about the pick point,
is slid over the place mask (one FFT correlation). ``fit_place`` takes the position and yaw where it
fits with the most clearance; where the objects still to place would cover more than half of the
free target (boxes that fill their container), ``snug_place`` takes the one that touches the most
wall and already-packed objects, inside the mask less its rim (if it fits there). Where it fits
nowhere, the most interior pixel of the place mask at yaw 0. For pushes, start behind the chosen
object on the line through the target's interior point and push through to that point. Instances
are connected components of a mask's support (``progport.dsl.objects.support``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage

from progport.backends.action.base import ACTION, ActionBackend, ActionRequest, ActionResult
from progport.backends.action.footprint import min_area_rectangle
from progport.backends.options import NoOptions
from progport.core import workspace
from progport.core.records import Action, SE2Pose
from progport.dsl.objects import RELATIVE, support
from progport.errors import ProgportError

PUSH_ACTIONS = frozenset({"push"})
PUSH_BACKOFF_M = 0.04  # how far behind the object the spatula starts
FIT_YAWS = tuple(np.deg2rad(np.arange(0.0, 180.0, 15.0)))  # turns tried to fit a footprint into its target
TIGHT_FILL = 0.5  # objects still to place covering more than this share of the free target: pack snugly
RIM_PX = 2  # pixels of a container's mask left out when packing snugly (its walls: 5 mm, 1.6 px)
CONTACT_PX = 2  # width of the ring around a footprint whose blocked pixels count as contact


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


def edge_angle(points: np.ndarray) -> float:
    """The direction in [0, 90) degrees (in radians) of the edges of the minimum-area rectangle around
    (N, 2) (row, col) pixels: how a box or block is turned, up to its 90-degree symmetry."""
    return min_area_rectangle(points)[0]


def aligning_yaws(offsets: np.ndarray, target: np.ndarray) -> tuple[float, ...]:
    """The two turns (mod 180 degrees) that make the footprint's edges parallel to the target's."""
    delta = edge_angle(np.argwhere(target)) - edge_angle(offsets)
    return tuple(float(np.mod(delta + k * np.pi / 2, np.pi)) for k in range(2))


def turned_kernel(offsets: np.ndarray, yaw: float, pad: int = 0) -> np.ndarray:
    """The footprint, turned by ``yaw`` about the pick point, as a square 0/1 kernel centred on it."""
    c, s = np.cos(yaw), np.sin(yaw)  # a turn by +yaw about world z: (x, y) = (col, row) directions
    rows = np.rint(s * offsets[:, 1] + c * offsets[:, 0]).astype(int)
    cols = np.rint(c * offsets[:, 1] - s * offsets[:, 0]).astype(int)
    reach = int(max(np.abs(rows).max(), np.abs(cols).max())) + pad
    kernel = np.zeros((2 * reach + 1, 2 * reach + 1), dtype=np.float32)
    kernel[reach + rows, reach + cols] = 1.0
    return kernel


def correlate(area: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """``out[q] = sum_s area[q + s] kernel[s]`` (a convolution with the flipped kernel, by FFT)."""
    from scipy.signal import fftconvolve

    return fftconvolve(area, kernel[::-1, ::-1], mode="same")


Fit = tuple[tuple[int, int], float, np.ndarray]  # the pick point's destination (row, col), yaw, score map


def best_fit(
    offsets: np.ndarray,
    area: np.ndarray,
    yaws: tuple[float, ...],
    score: Callable[[np.ndarray, np.ndarray], np.ndarray],
    pad: int = 0,
) -> Fit | None:
    """The yaw and position with the highest ``score(fits, kernel)`` among those where the footprint,
    turned by one of ``yaws``, lies wholly inside ``area``; None if it fits nowhere."""
    best: tuple[float, Fit] | None = None
    for yaw in yaws:
        kernel = turned_kernel(offsets, yaw, pad)
        fits = correlate(area.astype(np.float32), kernel) >= kernel.sum() - 0.5
        if not fits.any():
            continue
        scores = score(fits, kernel)
        top = float(scores.max())
        if best is None or top > best[0] + 1e-6:
            u, v = np.unravel_index(int(np.argmax(scores)), scores.shape)
            best = (top, ((int(u), int(v)), float(yaw), scores))
    return None if best is None else best[1]


def clearance(fits: np.ndarray) -> np.ndarray:
    """Distance of each position to where the footprint stops fitting."""
    return ndimage.distance_transform_edt(fits).astype(np.float32)


def fit_place(offsets: np.ndarray, target: np.ndarray, yaws: tuple[float, ...] = FIT_YAWS) -> Fit | None:
    """Where and at which yaw footprint ``offsets`` (about the pick point) lies wholly inside ``target``,
    with the most clearance over all yaws (the clearance map is the score); None if it fits nowhere."""
    return best_fit(offsets, target, yaws, lambda fits, _kernel: clearance(fits))


def snug_place(offsets: np.ndarray, target: np.ndarray, yaws: tuple[float, ...] = FIT_YAWS) -> Fit | None:
    """Like ``fit_place``, inside ``target`` less its rim, but where the footprint touches the most
    blocked pixels (walls, packed objects) in a ring around it: a first-fit packing that leaves the
    free space in one piece for the objects still to come (clearance breaks ties)."""
    inner = ndimage.binary_erosion(target, iterations=RIM_PX)
    blocked = (~inner).astype(np.float32)

    def contact(fits: np.ndarray, kernel: np.ndarray) -> np.ndarray:
        ring = ndimage.binary_dilation(kernel > 0, iterations=CONTACT_PX) & ~ndimage.binary_closing(
            kernel > 0
        )
        touching = correlate(blocked, ring.astype(np.float32)) / max(float(ring.sum()), 1.0)
        return np.where(fits, touching + 1e-3 * clearance(fits), 0.0).astype(np.float32)

    return best_fit(offsets, inner, yaws, contact, pad=CONTACT_PX)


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
        remaining = outside(request.pick_mask, request.place_mask)
        pick_scores = interior_score(remaining)
        if pick_scores.max() <= 0:  # everything is in place already: the executor still asks for a move
            pick_scores = interior_score(request.pick_mask)
        pick_u, pick_v = most_interior(pick_scores, "pick")
        offsets, target = footprint(request.pick_mask, (pick_u, pick_v)), support(request.place_mask)
        yaws = FIT_YAWS + aligning_yaws(offsets, target)
        tight = support(remaining).sum() > TIGHT_FILL * target.sum()  # the objects will fill the target
        fitted = snug_place(offsets, target, yaws) if tight else None
        if fitted is None:  # room to spare, or a hole of the object's own shape (no rim to leave out)
            fitted = fit_place(offsets, target, yaws)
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
