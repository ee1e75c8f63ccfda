"""A simulated scene seen by CLIPort's three oblique cameras, as a real robot's files would hold it.

Tests and the docs' error measurement render a task's scene from ``REALSENSE_VIEWS``, write each
view as ``progport heightmap`` reads it (RGB PNG, depth .npy in metres, camera JSON) and compare the
fused heightmap with the benchmark's own.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image

from progport.core.heightmap import CameraView
from progport.tasks.camera import REALSENSE_VIEWS, render_view, view_of
from progport.tasks.frames import Lighting


@dataclass(frozen=True)
class HeightError:
    """A heightmap against a reference: mean and max absolute error (mm), share of cells within 5 mm."""

    mean_mm: float
    max_mm: float
    within_5mm: float

    @classmethod
    def between(cls, height: np.ndarray, reference: np.ndarray) -> HeightError:
        err = np.abs(height.astype(np.float64) - reference.astype(np.float64)) * 1000.0
        return cls(float(err.mean()), float(err.max()), float((err <= 5.0).mean()))


def oblique_views(client: Any, lighting: Lighting) -> list[CameraView]:
    """The scene in ``client`` from CLIPort's three RealSense-like cameras, as calibrated views."""
    return [view_of(*render_view(client, cam, lighting.kwargs()), cam) for cam in REALSENSE_VIEWS]


def write_views(views: list[CameraView], folder: Path) -> list[str]:
    """Write each view as view<i>.png, view<i>.npy and camera<i>.json; the ``progport heightmap`` flags."""
    folder.mkdir(parents=True, exist_ok=True)
    args: list[str] = []
    for i, view in enumerate(views):
        rgb, depth, camera = folder / f"view{i}.png", folder / f"view{i}.npy", folder / f"camera{i}.json"
        Image.fromarray(view.rgb).save(rgb)
        np.save(depth, view.depth)
        k = view.intrinsics
        fields = {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy}
        camera.write_text(json.dumps({**fields, "camera_to_world": view.camera_to_world.tolist()}))
        args += [
            "--rgb",
            str(rgb),
            "--depth",
            str(depth),
            "--intrinsics",
            str(camera),
            "--extrinsics",
            str(camera),
        ]
    return args
