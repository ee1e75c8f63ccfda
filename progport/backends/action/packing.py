"""Where a footprint fits inside a target mask, and a snug packing that plans for the objects to come.

A footprint is the (N, 2) (row, col) offsets of an object's pixels from its pick point; turned by a
yaw about that point it becomes a square 0/1 kernel, and one FFT correlation of the kernel with the
target tells every position where it lies wholly inside. ``fit_place`` takes the most clearance;
``snug_place`` the most contact with walls and packed objects; ``plan_place`` the snug placement
after which the objects still to place fit too (a greedy look-ahead). The heuristic action's geometry.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from scipy import ndimage

from progport.backends.action.footprint import min_area_rectangle

FIT_YAWS = tuple(np.deg2rad(np.arange(0.0, 180.0, 15.0)))  # turns tried to fit a footprint into its target
RIM_PX = 2  # pixels of a container's mask left out when packing snugly (its walls: 5 mm, 1.6 px)
CONTACT_PX = 2  # width of the ring around a footprint whose blocked pixels count as contact
PER_YAW = 4  # snug placements per yaw that the plan tries (the best local maxima of the contact)
CANDIDATES = 16  # snug placements of the object to pick that the plan tries, best contact first

Fit = tuple[tuple[int, int], float, np.ndarray]  # the pick point's destination (row, col), yaw, score map
Score = Callable[[np.ndarray, np.ndarray], np.ndarray]  # (fits, kernel) -> score map over positions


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


def landed(kernel: np.ndarray, at: tuple[int, int], shape: tuple[int, ...]) -> np.ndarray:
    """The (H, W) pixels that ``kernel`` covers with its centre at ``at`` (clipped to the image)."""
    reach = kernel.shape[0] // 2
    rows, cols = np.nonzero(kernel)
    rows, cols = rows - reach + at[0], cols - reach + at[1]
    keep = (rows >= 0) & (rows < shape[0]) & (cols >= 0) & (cols < shape[1])
    out = np.zeros(shape[:2], dtype=bool)
    out[rows[keep], cols[keep]] = True
    return out


def placements(
    offsets: np.ndarray, area: np.ndarray, yaws: tuple[float, ...], score: Score, pad: int = 0
) -> Iterator[tuple[float, np.ndarray, np.ndarray]]:
    """(yaw, kernel, score map) for each of ``yaws`` at which the footprint lies wholly inside
    ``area`` somewhere (the score map is 0 where it does not fit)."""
    values = area.astype(np.float32)
    for yaw in yaws:
        kernel = turned_kernel(offsets, yaw, pad)
        fits = correlate(values, kernel) >= kernel.sum() - 0.5
        if fits.any():
            yield float(yaw), kernel, score(fits, kernel)


def best_fit(
    offsets: np.ndarray, area: np.ndarray, yaws: tuple[float, ...], score: Score, pad: int = 0
) -> Fit | None:
    """The yaw and position with the highest ``score(fits, kernel)`` among those where the footprint,
    turned by one of ``yaws``, lies wholly inside ``area``; None if it fits nowhere."""
    best: tuple[float, Fit] | None = None
    for yaw, _, scores in placements(offsets, area, yaws, score, pad):
        top = float(scores.max())
        if best is None or top > best[0] + 1e-6:
            u, v = np.unravel_index(int(np.argmax(scores)), scores.shape)
            best = (top, ((int(u), int(v)), yaw, scores))
    return None if best is None else best[1]


def clearance(fits: np.ndarray) -> np.ndarray:
    """Distance of each position to where the footprint stops fitting."""
    return ndimage.distance_transform_edt(fits).astype(np.float32)


def fit_place(offsets: np.ndarray, target: np.ndarray, yaws: tuple[float, ...] = FIT_YAWS) -> Fit | None:
    """Where and at which yaw footprint ``offsets`` (about the pick point) lies wholly inside ``target``,
    with the most clearance over all yaws (the clearance map is the score); None if it fits nowhere."""
    return best_fit(offsets, target, yaws, lambda fits, _kernel: clearance(fits))


def contact_score(free: np.ndarray) -> Score:
    """Score of each fitting position: the share of blocked pixels (not ``free``) in a ring around the
    footprint, so it hugs walls and packed objects (clearance breaks ties)."""
    blocked = (~free).astype(np.float32)

    def contact(fits: np.ndarray, kernel: np.ndarray) -> np.ndarray:
        ring = ndimage.binary_dilation(kernel > 0, iterations=CONTACT_PX) & ~ndimage.binary_closing(
            kernel > 0
        )
        touching = correlate(blocked, ring.astype(np.float32)) / max(float(ring.sum()), 1.0)
        return np.where(fits, touching + 1e-3 * clearance(fits), 0.0).astype(np.float32)

    return contact


def inner_area(target: np.ndarray) -> np.ndarray:
    """``target`` less its rim of ``RIM_PX`` pixels (a container's walls)."""
    return ndimage.binary_erosion(target, iterations=RIM_PX)


def snug_place(offsets: np.ndarray, target: np.ndarray, yaws: tuple[float, ...] = FIT_YAWS) -> Fit | None:
    """Like ``fit_place``, inside ``target`` less its rim, but where the footprint touches the most
    blocked pixels (walls, packed objects) in a ring around it: a first-fit packing that leaves the
    free space in one piece for the objects still to come (clearance breaks ties)."""
    inner = inner_area(target)
    return best_fit(offsets, inner, yaws, contact_score(inner), pad=CONTACT_PX)


def local_maxima(scores: np.ndarray, count: int) -> list[tuple[int, int]]:
    """Up to ``count`` positive local maxima of ``scores`` (5x5 neighbourhoods), highest first."""
    peaks = (scores > 0) & (scores >= ndimage.maximum_filter(scores, size=5))
    rows, cols = np.nonzero(peaks)
    order = np.argsort(-scores[rows, cols], kind="stable")[:count]
    return [(int(rows[k]), int(cols[k])) for k in order]


def taken(kernel: np.ndarray, at: tuple[int, int], shape: tuple[int, ...]) -> np.ndarray:
    """The pixels a packed object takes from the free target: its footprint and ``RIM_PX`` around it,
    as the rim left out of the next step's target (the free target less its rim) does."""
    return ndimage.binary_dilation(landed(kernel, at, shape), iterations=RIM_PX)


def packs(others: list[np.ndarray], free: np.ndarray, frame: np.ndarray) -> int:
    """Pixels of ``others`` (footprints, largest first) that a greedy snug packing gets into ``free``
    (a target less its rim), each turned to align with ``frame`` (the container)."""
    placed = 0
    for offsets in sorted(others, key=len, reverse=True):
        found = best_fit(offsets, free, aligning_yaws(offsets, frame), contact_score(free), pad=CONTACT_PX)
        if found is not None:
            at, yaw, _ = found
            free = free & ~taken(turned_kernel(offsets, yaw), at, free.shape)
            placed += len(offsets)
    return placed


def plan_place(
    offsets: np.ndarray,
    others: list[np.ndarray],
    target: np.ndarray,
    yaws: tuple[float, ...] = FIT_YAWS,
    frame: np.ndarray | None = None,
) -> Fit | None:
    """The snug placement of ``offsets`` (inside ``target`` less its rim) after which a greedy snug
    packing of ``others``, aligned with ``frame`` (default ``target``: the container whose edges they
    follow), gets the most of them in; more contact breaks ties. None if it fits nowhere."""
    if not others:
        return snug_place(offsets, target, yaws)
    inner = inner_area(target)
    score = contact_score(inner)
    tried: list[tuple[float, tuple[int, int], float, np.ndarray, np.ndarray]] = []
    for yaw, kernel, scores in placements(offsets, inner, yaws, score, pad=CONTACT_PX):
        tried += [(float(scores[at]), at, yaw, kernel, scores) for at in local_maxima(scores, PER_YAW)]
    tried.sort(key=lambda t: -t[0])
    frame = target if frame is None else frame
    everything = sum(len(o) for o in others)
    best: tuple[tuple[int, float], Fit] | None = None
    for contact, at, yaw, kernel, scores in tried[:CANDIDATES]:
        key = (packs(others, inner & ~taken(kernel, at, inner.shape), frame), contact)
        if best is None or key > best[0]:
            best = (key, (at, yaw, scores))
        if key[0] == everything:
            break  # the first (most contact) after which all the others fit
    return None if best is None else best[1]
