"""The CLIPort tabletop workspace and the pixel <-> world mapping of its top-down heightmap.

Single source of truth for bounds and resolution (Ravens defined them twice, with different values).
Heightmap rows run along world y, columns along world x: pixel (u, v) covers
x = X_MIN + (v + 0.5) * PIXEL_SIZE, y = Y_MIN + (u + 0.5) * PIXEL_SIZE.
"""

from __future__ import annotations

from typing import Final

import numpy as np
import numpy.typing as npt

X_MIN: Final = 0.25
X_MAX: Final = 0.75
Y_MIN: Final = -0.5
Y_MAX: Final = 0.5
Z_MIN: Final = 0.0
Z_MAX: Final = 0.28
PIXEL_SIZE: Final = 0.003125
HEIGHT: Final = 320  # rows (y)
WIDTH: Final = 160  # columns (x)
# Bound on heights given as input (metres above or below the table): a real heightmap of the workspace
# is well within it; larger values are millimetres or a sensor's no-data code (and float16 copies of
# heights, the learned grounding's input, overflow at 65504).
MAX_HEIGHT_M: Final = 10.0
BOUNDS: Final = np.array([[X_MIN, X_MAX], [Y_MIN, Y_MAX], [Z_MIN, Z_MAX]], dtype=np.float64)


def pix_to_xy(u: npt.ArrayLike, v: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """World (x, y) of the centres of pixels (row u, column v)."""
    u_arr = np.asarray(u, dtype=np.float64)
    v_arr = np.asarray(v, dtype=np.float64)
    return X_MIN + (v_arr + 0.5) * PIXEL_SIZE, Y_MIN + (u_arr + 0.5) * PIXEL_SIZE


def xy_to_pix(x: npt.ArrayLike, y: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (row u, column v) containing world (x, y); may fall outside the image."""
    x_arr = np.asarray(x, dtype=np.float64)
    y_arr = np.asarray(y, dtype=np.float64)
    u = np.floor((y_arr - Y_MIN) / PIXEL_SIZE).astype(np.int64)
    v = np.floor((x_arr - X_MIN) / PIXEL_SIZE).astype(np.int64)
    return u, v


def in_workspace(x: float, y: float) -> bool:
    """Whether world (x, y) lies inside the workspace rectangle."""
    return bool(X_MIN <= x <= X_MAX and Y_MIN <= y <= Y_MAX)


# Spatial words are meant as seen by a person standing across the table from the robot (the view
# of CLIPort's front camera): "left" is -y, "right" is +y, "front" is +x (far from the robot base),
# "back" is -x. Pictures show the heightmap transposed (x down, y right) so they match that view.
DIRECTIONS: Final[dict[str, tuple[float, float]]] = {
    "left": (0.0, -1.0),
    "right": (0.0, 1.0),
    "front": (1.0, 0.0),
    "back": (-1.0, 0.0),
}
