"""A synthetic kitting task drawn straight at model resolution: a sanity check and benchmark input.

Each scene holds one red L-shaped piece, coloured distractor squares and a brown L-shaped hole whose
orientation differs from the piece's by a random rotation bin. The expert picks the piece at its
corner cell and places that cell on the hole's corner with the bin's rotation, so pick, place and
rotation are all learnable from pixels (and checkable by the tests), with no simulator.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import torch

from progport.backends.action.transporter import preprocess
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.core.vocabulary import COLORS

TABLE_RGB = (0.18, 0.18, 0.2)
PIECE_HEIGHT = 0.02  # metres
HOLE_DEPTH = 0.0  # the hole is drawn as a brown outline at table height


def _l_shape(du: np.ndarray, dv: np.ndarray, arm: float, thick: float) -> np.ndarray:
    """Canonical L (corner at the origin, arms along +v and +u), on pixel offsets (du, dv)."""
    half = thick / 2.0
    horizontal = (np.abs(du) <= half) & (dv >= -half) & (dv <= arm)
    vertical = (np.abs(dv) <= half) & (du >= -half) & (du <= arm)
    return horizontal | vertical


def _rotated(
    rows: np.ndarray, cols: np.ndarray, centre: tuple[float, float], angle: float
) -> tuple[np.ndarray, np.ndarray]:
    """Offsets of every pixel from ``centre`` expressed in a frame turned by ``angle`` (the shape's frame)."""
    du, dv = rows - centre[0], cols - centre[1]
    cos, sin = math.cos(angle), math.sin(angle)
    # Inverse rotation in (col, row) = (x, y): the shape is turned counter-clockwise by ``angle``.
    return -sin * dv + cos * du, cos * dv + sin * du


@dataclass(frozen=True)
class SyntheticKitting:
    """Sample source ``(rng, batch_size) -> TransporterBatch`` for ``config``'s resolution and rotations."""

    config: TransporterConfig
    distractors: int = 3
    use_maps: bool = True  # False: all-ones grounding maps, so the model must find the piece by colour

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        scenes = [self.scene(rng) for _ in range(batch_size)]
        stack = {key: np.stack([s[key] for s in scenes]) for key in scenes[0]}
        ids = np.full(batch_size, self.config.action_id("pack"), dtype=np.int64)
        rel = np.full(batch_size, self.config.relation_id("in"), dtype=np.int64)
        return TransporterBatch(
            image=torch.from_numpy(stack["image"]),
            pick_map=torch.from_numpy(stack["pick_map"]),
            place_map=torch.from_numpy(stack["place_map"]),
            action_id=torch.from_numpy(ids),
            relation_id=torch.from_numpy(rel),
            pick_pixel=torch.from_numpy(stack["pick_pixel"]),
            place_pixel=torch.from_numpy(stack["place_pixel"]),
            place_rotation_bin=torch.from_numpy(stack["rotation_bin"]),
        )

    def scene(self, rng: np.random.Generator) -> dict[str, npt.NDArray[np.generic]]:
        """One scene as numpy arrays: image (6, H, W), maps (1, H, W), pixels (2,), rotation bin ()."""
        cfg = self.config
        h, w = cfg.height, cfg.width
        arm = max(3.0, w / 10.0)
        thick = max(2.0, arm / 2.5)
        margin = math.ceil(arm + thick)
        rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
        rgb = np.empty((3, h, w), dtype=np.float64)
        rgb[:] = np.asarray(TABLE_RGB)[:, None, None]
        height = np.zeros((h, w), dtype=np.float64)

        centres = _separated_points(rng, 2 + self.distractors, h, w, margin, min_gap=2.5 * margin)
        piece_yaw = rng.uniform(0.0, 2.0 * math.pi)
        rotation_bin = int(rng.integers(cfg.n_rotations))
        hole_yaw = piece_yaw + 2.0 * math.pi * rotation_bin / cfg.n_rotations

        hole = _l_shape(*_rotated(rows, cols, centres[1], hole_yaw), arm + 1.0, thick + 1.0)
        rim = _l_shape(*_rotated(rows, cols, centres[1], hole_yaw), arm + 2.5, thick + 3.0) & ~hole
        rgb[:, rim] = (np.asarray(COLORS["brown"]) / 255.0)[:, None]
        height[rim] = 0.01
        piece = _l_shape(*_rotated(rows, cols, centres[0], piece_yaw), arm, thick)
        rgb[:, piece] = (np.asarray(COLORS["red"]) / 255.0)[:, None]
        height[piece] = PIECE_HEIGHT
        others = [c for c in COLORS if c not in ("red", "brown")]
        for centre in centres[2:]:
            name = others[int(rng.integers(len(others)))]
            square = (np.abs(rows - centre[0]) <= thick) & (np.abs(cols - centre[1]) <= thick)
            rgb[:, square] = (np.asarray(COLORS[name]) / 255.0)[:, None]
            height[square] = PIECE_HEIGHT

        colour = (rgb - preprocess.COLOR_MEAN) / preprocess.COLOR_STD
        depth = (height - preprocess.HEIGHT_MEAN) / preprocess.HEIGHT_STD
        image = np.concatenate([colour, np.repeat(depth[None], 3, axis=0)]).astype(np.float32)
        if self.use_maps:
            pick_map = piece.astype(np.float32)[None]
            place_map = (hole | rim).astype(np.float32)[None]
        else:
            pick_map = np.ones((1, h, w), dtype=np.float32)
            place_map = np.ones((1, h, w), dtype=np.float32)
        return {
            "image": image,
            "pick_map": pick_map,
            "place_map": place_map,
            "pick_pixel": np.floor(centres[0]).astype(np.int64),
            "place_pixel": np.floor(centres[1]).astype(np.int64),
            "rotation_bin": np.asarray(rotation_bin, dtype=np.int64),
        }


def _separated_points(
    rng: np.random.Generator, count: int, h: int, w: int, margin: int, min_gap: float
) -> list[tuple[float, float]]:
    """``count`` pixel centres at least ``margin`` from the border and (where room allows) ``min_gap`` apart."""
    points: list[tuple[float, float]] = []
    for _ in range(count):
        for attempt in range(100):
            u = float(rng.integers(margin, h - margin)) + 0.5
            v = float(rng.integers(margin, w - margin)) + 0.5
            if attempt == 99 or all(math.hypot(u - a, v - b) >= min_gap for a, b in points):
                break
        points.append((u, v))
    return points


class SignallingSource:
    """Synthetic kitting batches that send this process ``signum`` while drawing batch number ``at``.

    SIGINT is what Ctrl-C sends, SIGTERM what ``timeout``, Slurm and ``docker stop`` send.
    """

    def __init__(self, config: TransporterConfig, at: int, signum: int) -> None:
        self.inner = SyntheticKitting(config, distractors=1)
        self.at, self.signum = at, signum
        self.calls = 0

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        self.calls += 1
        if self.calls == self.at:
            os.kill(os.getpid(), self.signum)
        return self.inner(rng, batch_size)
