"""Footprint geometry shared by the action backends: minimum-area rectangles, and how round a footprint is."""

from __future__ import annotations

import numpy as np

# discs fill 0.75-0.77 of their minimum-area rectangle at full resolution, boxes at any turn 0.83-1
ROUND_FILL = 0.78  # at or below: round, the whole corner margin
SQUARE_FILL = 0.82  # at or above: rectangular, no margin
CORNER_REACH = float(np.sqrt(2.0) - 1.0)  # how far a disc's bounding box sticks out past it, x its radius


def min_area_rectangle(points: np.ndarray) -> tuple[float, float, float]:
    """(direction in [0, 90) degrees, in radians, of its edges; area; perimeter) of the minimum-area
    rectangle around (N, 2) (row, col) points; (0, 0, 0) when they span no area (fewer than 3, or a line)."""
    from scipy.spatial import ConvexHull, QhullError

    xy = points[:, ::-1].astype(np.float64)  # (col, row)
    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        return 0.0, 0.0, 0.0
    edges = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    best, smallest, perimeter = 0.0, np.inf, 0.0
    for angle in np.unique(np.round(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2), 4)):
        c, s = np.cos(angle), np.sin(angle)
        length, width = np.ptp(hull @ np.array([c, s])), np.ptp(hull @ np.array([-s, c]))
        if length * width < smallest:
            best, smallest, perimeter = float(angle), float(length * width), float(2 * (length + width))
    return best, smallest, perimeter


def rectangle_fill(mask: np.ndarray) -> float:
    """Share of its minimum-area rectangle that a 0/1 footprint covers: 0.83-1 for a rectangle at any
    turn, about pi/4 for a disc (0 for an empty mask). The rectangle's pixel count is its area around the
    pixel centres plus half its perimeter plus 1 (Pick's theorem), so that staircase edges count as full."""
    cells = np.argwhere(mask > 0.5)
    if len(cells) == 0:
        return 0.0
    _, area, perimeter = min_area_rectangle(cells)
    return min(1.0, len(cells) / (area + perimeter / 2.0 + 1.0))


def corner_margin(mask: np.ndarray) -> float:
    """How far (x its radius) the bounding box of the object(s) in a full-resolution 0/1 mask may stick out
    past the footprint: ``CORNER_REACH`` for round footprints, 0 for rectangles, linear between."""
    from scipy import ndimage

    labels, count = ndimage.label(mask > 0.5)
    sizes = np.bincount(labels.ravel(), minlength=count + 1)
    fills = [rectangle_fill(labels == k) for k in range(1, count + 1) if sizes[k] >= 3]
    if not fills:
        return 0.0
    roundness = (SQUARE_FILL - float(np.mean(fills))) / (SQUARE_FILL - ROUND_FILL)
    return CORNER_REACH * min(1.0, max(0.0, roundness))
