"""``progport heightmap``'s work: read calibrated RGB-D views from files, fuse them, write the heightmap.

Every input is read and checked before anything is written (one ``DataError`` naming the file and
the field); the outputs (``rgb.png``, ``depth.npy``: the files ``progport act --rgb --depth`` reads,
then ``heightmap.json`` saying what was written) are written atomically inside the locked folder.

Camera files are JSON (docs/real-robot.md, "Camera to heightmap"): intrinsics
``{"fx": 450, "fy": 450, "cx": 320, "cy": 240}`` (pixels; or ``"K"``, a 3x3 matrix) and extrinsics
``{"camera_to_world": [[r, r, r, tx], [r, r, r, ty], [r, r, r, tz], [0, 0, 0, 1]]}`` (row-major,
metres, OpenCV camera axes); one file may hold both.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from progport.core import workspace as ws
from progport.core.heightmap import CameraView, Intrinsics, check_pose, fuse_heightmap, grid_shape
from progport.errors import ConfigError, DataError
from progport.io.arrays import map_npy

MAX_CAMERA_FILE: Final = 1 << 20  # bytes: a camera file is a few hundred
MAX_IMAGE_PIXELS: Final = 4096 * 4096
MAX_DEPTH_M: Final = 20.0  # beyond it the values are millimetres or a sensor's no-data code
OUTPUTS: Final = ("rgb.png", "depth.npy", "heightmap.json")


@dataclass(frozen=True)
class HeightmapJob:
    """What to fuse: one path per view in each of ``rgb``, ``depth``, ``extrinsics`` (``intrinsics``:
    one per view, or one for all), the grid and ``depth_scale`` (metres per depth unit)."""

    rgb: tuple[Path, ...]
    depth: tuple[Path, ...]
    intrinsics: tuple[Path, ...]
    extrinsics: tuple[Path, ...]
    out: Path
    bounds: tuple[tuple[float, float], ...] = (
        (ws.X_MIN, ws.X_MAX),
        (ws.Y_MIN, ws.Y_MAX),
        (ws.Z_MIN, ws.Z_MAX),
    )
    pixel_size: float = ws.PIXEL_SIZE
    depth_scale: float = 1.0

    def __post_init__(self) -> None:
        n = len(self.rgb)
        if n == 0:
            raise ConfigError("--rgb: give at least one view (--rgb, --depth, --intrinsics, --extrinsics)")
        counts = {"--depth": len(self.depth), "--extrinsics": len(self.extrinsics)}
        counts["--intrinsics"] = n if len(self.intrinsics) == 1 else len(self.intrinsics)
        for flag, count in counts.items():
            if count != n:
                raise ConfigError(f"{flag} given {count} times for {n} --rgb views; give one per view")
        if not math.isfinite(self.depth_scale) or self.depth_scale <= 0:
            raise ConfigError(
                f"--depth-scale {self.depth_scale}: must be a positive number of metres per unit"
            )
        try:
            grid_shape(self.bounds, self.pixel_size)
        except DataError as err:
            raise ConfigError(f"--bounds/--pixel-size: {err}") from None

    def camera_files(self) -> list[tuple[Path, Path]]:
        """(intrinsics, extrinsics) file of each view."""
        intrinsics = self.intrinsics * len(self.rgb) if len(self.intrinsics) == 1 else self.intrinsics
        return list(zip(intrinsics, self.extrinsics, strict=True))


def read_views(job: HeightmapJob) -> list[CameraView]:
    """Every view of ``job``, read and checked (DataError naming the flag, the file and the field)."""
    views = []
    for rgb, depth, (k_path, t_path) in zip(job.rgb, job.depth, job.camera_files(), strict=True):
        metres = read_depth(depth, job.depth_scale)
        image = read_image(rgb, metres.shape, depth)
        views.append(CameraView(image, metres, read_intrinsics(k_path), read_extrinsics(t_path)))
    return views


def read_depth(path: Path, scale: float) -> np.ndarray:
    """``path``'s (h, w) depth array in metres (its values times ``scale``); dtype and shape are read
    from the .npy header first. 0, negative and NaN mean no reading; +-inf and huge values are refused."""
    where = f"--depth {path}"
    array = map_npy(path, where, "fiu", "depth must be real numbers")
    if array.ndim != 2 or array.size == 0 or array.size > MAX_IMAGE_PIXELS:
        raise DataError(f"{where}: depth has shape {array.shape}; expected (rows, cols) of one image")
    metres = np.array(array, dtype=np.float64) * scale
    if np.isinf(metres).any():
        raise DataError(
            f"{where}: {int(np.isinf(metres).sum())} depths are infinite; use 0 or NaN for no reading"
        )
    top = float(np.nanmax(metres)) if not np.isnan(metres).all() else 0.0
    if top > MAX_DEPTH_M:
        raise DataError(
            f"{where}: depths reach {top:g} m (over {MAX_DEPTH_M:g}); give metres, or --depth-scale "
            "0.001 for millimetres"
        )
    return metres


def read_image(path: Path, shape: tuple[int, int], depth: Path) -> np.ndarray:
    """``path`` as (h, w, 3) uint8 (``progport.io.images``), refused unless the size is the depth's."""
    from PIL import Image, UnidentifiedImageError

    from progport.io.images import read_rgb

    try:
        with Image.open(path) as image:
            width, height = image.size
    except (OSError, UnidentifiedImageError, Image.DecompressionBombError, ValueError):
        width, height = shape[1], shape[0]  # read_rgb below says what is wrong with the file
    if (height, width) != shape:
        raise DataError(
            f"--rgb {path}: image is {width}x{height} pixels but --depth {depth} is {shape[1]}x{shape[0]}; "
            "a view's colour and depth images must be the same size (registered to each other)"
        )
    return np.asarray(read_rgb(path, shape, "--rgb"))


def read_intrinsics(path: Path) -> Intrinsics:
    """Intrinsics from ``path``: fields fx, fy, cx, cy (pixels), or K (3x3)."""
    where = f"--intrinsics {path}"
    fields = _camera_json(path, where)
    if "K" in fields and not any(key in fields for key in ("fx", "fy", "cx", "cy")):
        matrix = _matrix(fields["K"], 3, f"{where}: field 'K'")
        try:
            return Intrinsics.from_matrix(matrix)
        except DataError as err:
            raise DataError(f"{where}: field 'K': {err}") from None
    values = {key: _number(fields, key, where) for key in ("fx", "fy", "cx", "cy")}
    for key in ("fx", "fy"):
        if values[key] <= 0:
            raise DataError(
                f"{where}: field {key!r} must be a positive focal length in pixels, found {values[key]:g}"
            )
    return Intrinsics(**values)


def read_extrinsics(path: Path) -> np.ndarray:
    """The 4x4 camera-to-world pose in ``path``'s field camera_to_world (row-major, metres)."""
    where = f"--extrinsics {path}"
    fields = _camera_json(path, where)
    if "camera_to_world" not in fields:
        raise DataError(f"{where}: field 'camera_to_world' missing (a 4x4 row-major matrix, metres)")
    pose = _matrix(fields["camera_to_world"], 4, f"{where}: field 'camera_to_world'")
    check_pose(pose, f"{where}: field 'camera_to_world'")
    return pose


def _camera_json(path: Path, where: str) -> dict[str, Any]:
    from progport.io.jsonfile import loads

    try:
        size = path.stat().st_size
        if size > MAX_CAMERA_FILE:
            raise DataError(f"{where}: {size} bytes; a camera file is a small JSON object")
        text = path.read_bytes()
    except OSError as err:
        raise DataError(f"{where}: cannot read ({err.strerror or err})") from None
    try:
        value = loads(text, where)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise DataError(f"{where}: not valid JSON ({err})") from None
    if not isinstance(value, dict):
        raise DataError(f"{where}: expected a JSON object with the camera's fields")
    return value


def _number(fields: dict[str, Any], key: str, where: str) -> float:
    if key not in fields:
        raise DataError(f"{where}: field {key!r} missing")
    value = fields[key]
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise DataError(f"{where}: field {key!r} must be a finite number, found {json.dumps(value)[:40]}")
    return float(value)


def _matrix(value: Any, n: int, where: str) -> np.ndarray:
    rows_ok = (
        isinstance(value, list)
        and len(value) == n
        and all(isinstance(row, list) and len(row) == n for row in value)
    )
    cells = [cell for row in value for cell in row] if rows_ok else []
    if not rows_ok or any(isinstance(c, bool) or not isinstance(c, int | float) for c in cells):
        raise DataError(f"{where}: expected {n} rows of {n} numbers")
    matrix = np.asarray(value, dtype=np.float64)
    if not np.isfinite(matrix).all():
        raise DataError(f"{where}: numbers must be finite")
    return matrix


def write_heightmap(job: HeightmapJob, views: Sequence[CameraView]) -> dict[str, Any]:
    """Fuse ``views`` and write the outputs into the locked ``job.out``; the summary written last."""
    from PIL import Image

    from progport.io.atomic import atomic_write_bytes, atomic_write_text
    from progport.io.jsonfile import dumps
    from progport.io.lock import folder_lock

    colour, height = fuse_heightmap(views, job.bounds, job.pixel_size)
    seen = colour.sum(axis=2) > 0
    summary = {
        "rgb": str(job.out / "rgb.png"),
        "depth": str(job.out / "depth.npy"),
        "shape": list(height.shape),
        "bounds": [list(pair) for pair in job.bounds],
        "pixel_size": job.pixel_size,
        "views": len(views),
        "coverage": round(float(seen.mean()), 6),
        "max_height": round(float(height.max()), 6),
        "inputs": [
            {"rgb": str(r), "depth": str(d), "intrinsics": str(k), "extrinsics": str(t)}
            for r, d, (k, t) in zip(job.rgb, job.depth, job.camera_files(), strict=True)
        ],
    }
    png, npy = io.BytesIO(), io.BytesIO()
    Image.fromarray(colour).save(png, format="PNG")
    np.save(npy, height, allow_pickle=False)
    with folder_lock(job.out, "heightmap"):
        atomic_write_bytes(job.out / "rgb.png", png.getvalue())
        atomic_write_bytes(job.out / "depth.npy", npy.getvalue())
        atomic_write_text(job.out / "heightmap.json", dumps(summary, indent=2) + "\n")
    return summary
