"""RGB-D segments of an observation, and soft masks snapped to them (pixels only: no simulator data).

Neighbouring pixels belong to one segment when their heights differ by at most ``height_step`` and
their colours by at most ``colour_step``: a block's top, a box's floor, a letter on the table. A
network's soft mask, blurred by its coarse output, averaged over each segment gets the image's own
edges back, so blocks 1 cm apart in a box stay separate instances.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from progport.core.records import Observation


@dataclass(frozen=True)
class SegmentSettings:
    """When neighbours join one segment, and how large a segment may be to be snapped to."""

    height_step: float = 0.006  # metres: a jump above this separates (objects are 5 mm and more tall)
    colour_step: float = 60.0  # sum of |d R| + |d G| + |d B| (0-765) that separates
    largest: float = 0.25  # share of the image above which a segment (the table) keeps the raw mask
    halo: int = 2  # pixels of such a segment this close to a smaller one take 0 (blur over an edge)


def rgbd_segments(obs: Observation, settings: SegmentSettings = SegmentSettings()) -> np.ndarray:
    """(H, W) int labels 0..N-1 of the 4-connected segments of similar height and colour."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    height = np.nan_to_num(obs.height.astype(np.float32))
    colour = obs.rgb.astype(np.float32)
    rows, cols = height.shape
    index = np.arange(rows * cols).reshape(rows, cols)
    ends: list[tuple[np.ndarray, np.ndarray]] = []
    for a, b in ((np.s_[1:, :], np.s_[:-1, :]), (np.s_[:, 1:], np.s_[:, :-1])):  # down and right
        joined = (np.abs(height[a] - height[b]) <= settings.height_step) & (
            np.abs(colour[a] - colour[b]).sum(-1) <= settings.colour_step
        )
        ends.append((index[a][joined], index[b][joined]))
    first = np.concatenate([e[0] for e in ends])
    second = np.concatenate([e[1] for e in ends])
    graph = coo_matrix((np.ones(len(first), np.int8), (first, second)), shape=(rows * cols, rows * cols))
    _, labels = connected_components(graph, directed=False)
    return labels.reshape(rows, cols).astype(np.int32)


def snap(masks: np.ndarray, labels: np.ndarray, settings: SegmentSettings = SegmentSettings()) -> np.ndarray:
    """(K, H, W) soft masks averaged over each segment of ``labels``; segments larger than
    ``settings.largest`` of the image keep the raw values (a thin object merged into the table is not lost)
    except within ``settings.halo`` pixels of a smaller segment, which take 0: there the raw values are
    the coarse mask's blur spilling over an object's edge, and would grow every object by a rim."""
    from scipy import ndimage

    count = int(labels.max()) + 1
    sizes = np.bincount(labels.ravel(), minlength=count)
    large = (sizes > settings.largest * labels.size)[labels]
    near = (
        ndimage.binary_dilation(~large, iterations=settings.halo) if settings.halo else np.zeros_like(large)
    )
    halo = large & near  # (iterations=0 would dilate until nothing changes)
    raw = large & ~halo
    flat = labels.ravel()
    snapped = np.empty_like(masks)
    for k, mask in enumerate(masks):
        means = (np.bincount(flat, weights=mask.ravel(), minlength=count) / np.maximum(sizes, 1)).astype(
            masks.dtype
        )
        snapped[k] = np.where(raw, mask, np.where(halo, 0.0, means[labels]))
    return snapped
