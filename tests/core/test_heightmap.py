"""``progport.core.heightmap``: calibrated RGB-D views -> the benchmark's heightmap (issue 30, item 2).

Synthetic cameras check the geometry and the fusion rules; a task scene rendered from CLIPort's
three oblique cameras checks that the library gives the benchmark's own heightmap, byte for byte.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING

import numpy as np
import pytest

from progport.core import workspace as ws
from progport.core.heightmap import CameraView, Intrinsics, fuse, fuse_heightmap, grid_shape, splat_view
from progport.errors import DataError

if TYPE_CHECKING:
    from progport.tasks.env import TabletopEnv

DOWN = np.array([[1.0, 0, 0, 0.5], [0, -1.0, 0, 0.0], [0, 0, -1.0, 1.0], [0, 0, 0, 1.0]])
"""A camera 1 m above the workspace centre looking straight down (image x along +x, image y along -y)."""
K = Intrinsics(fx=200.0, fy=200.0, cx=100.0, cy=80.0)


def _view(depth: np.ndarray, colour: tuple[int, int, int] = (200, 100, 50)) -> CameraView:
    rgb = np.broadcast_to(np.array(colour, dtype=np.uint8), (*depth.shape, 3)).copy()
    return CameraView(rgb, depth, K, DOWN)


def test_a_box_seen_from_above_lands_at_its_pixels_and_height() -> None:
    depth = np.full((160, 200), 1.0)
    depth[70:90, 90:110] = 0.9  # a 10 cm tall patch under the image centre
    view = _view(depth)
    view.rgb[70:90, 90:110] = (10, 220, 30)
    colour, height = fuse_heightmap([view])
    assert colour.shape == (320, 160, 3) and colour.dtype == np.uint8
    assert height.shape == (320, 160) and height.dtype == np.float32
    u, v = ws.xy_to_pix(0.5, 0.0)  # under the camera: the patch
    assert height[u, v] == pytest.approx(0.1, abs=1e-6)
    assert colour[u, v].tolist() == [10, 220, 30]
    u, v = ws.xy_to_pix(0.3, -0.15)  # the table, 1 m below the camera
    assert height[u, v] == 0.0 and colour[u, v].tolist() == [200, 100, 50]
    u, v = ws.xy_to_pix(0.3, 0.45)  # outside the camera's view: no point, black at height 0
    assert height[u, v] == 0.0 and colour[u, v].tolist() == [0, 0, 0]


def test_image_rows_run_along_minus_y_for_this_camera_and_columns_along_x() -> None:
    depth = np.full((160, 200), 1.0)
    depth[10, 150] = 0.8  # image right (+x), image top (+y, the camera's y points to world -y)
    _, height = fuse_heightmap([_view(depth)])
    x = 0.5 + (150 - K.cx) * 0.8 / K.fx
    y = -((10 - K.cy) * 0.8 / K.fy)
    u, v = ws.xy_to_pix(x, y)
    assert height[u, v] == pytest.approx(0.2, abs=1e-6)
    assert np.count_nonzero(height) == 1


def test_the_highest_point_of_a_cell_wins_and_missing_depth_is_dropped() -> None:
    depth = np.full((160, 200), np.nan)  # NaN and 0: no reading
    depth[0, 0] = 0.0
    # two pixels whose points fall in one cell: the higher (0.07 m) first in the image, the lower (0.05 m) last
    depth[80, 100], depth[80, 101] = 0.93, 0.95
    rgb = np.zeros((160, 200, 3), np.uint8)
    rgb[80, 100], rgb[80, 101] = (4, 5, 6), (1, 2, 3)
    fine = Intrinsics(fx=2000.0, fy=2000.0, cx=100.0, cy=80.0)  # 0.5 mm between pixels: one cell
    height, colour = splat_view(CameraView(rgb, depth, fine, DOWN))
    assert np.count_nonzero(colour.sum(axis=2)) == 1
    u, v = np.argwhere(colour.sum(axis=2) > 0)[0]
    assert height[u, v] == pytest.approx(0.07, abs=1e-6) and colour[u, v].tolist() == [4, 5, 6]


def test_views_fuse_with_height_max_and_colour_mean_over_the_views_that_saw_the_cell() -> None:
    h1, h2 = np.zeros((2, 2), np.float32), np.zeros((2, 2), np.float32)
    h1[0, 0], h2[0, 0] = 0.02, 0.05
    c1, c2 = np.zeros((2, 2, 3), np.uint8), np.zeros((2, 2, 3), np.uint8)
    c1[0, 0], c2[0, 0] = (100, 0, 0), (201, 0, 0)
    c1[1, 1] = (50, 60, 70)  # seen by the first view only: its colour, not halved
    colour, height = fuse([h1, h2], [c1, c2])
    assert height[0, 0] == pytest.approx(0.05)
    assert colour[0, 0].tolist() == [150, 0, 0]  # round(150.5) to even, as CLIPort's np.round
    assert colour[1, 1].tolist() == [50, 60, 70] and colour[0, 1].tolist() == [0, 0, 0]


def test_bounds_and_pixel_size_set_the_grid_and_the_table_height() -> None:
    assert grid_shape(ws.BOUNDS, ws.PIXEL_SIZE) == (ws.HEIGHT, ws.WIDTH)
    bounds = [[0.4, 0.6], [-0.1, 0.1], [0.5, 0.8]]  # a raised table at z = 0.5
    depth = np.full((160, 200), 0.5)
    colour, height = fuse_heightmap([_view(depth)], bounds, 0.01)
    assert height.shape == (20, 20) and colour.shape == (20, 20, 3)
    assert np.all(height == 0.0) and np.all(colour.sum(axis=2) > 0)  # z 0.5 is the table: height 0


@pytest.mark.parametrize(
    ("pose", "message"),
    [
        (np.eye(3), "4x4"),
        (np.diag([1.0, 1.0, 1.0, 2.0]), "last row"),
        (np.diag([2.0, 1.0, 1.0, 1.0]), "not a rotation"),
        (np.diag([-1.0, 1.0, 1.0, 1.0]), "not a rotation"),  # a mirror
        (np.full((4, 4), np.nan), "finite"),
    ],
)
def test_a_pose_that_is_not_rigid_is_refused(pose: np.ndarray, message: str) -> None:
    with pytest.raises(DataError, match=message):
        CameraView(np.zeros((2, 2, 3), np.uint8), np.ones((2, 2)), K, pose)


def test_bad_inputs_are_refused_with_what_was_wrong() -> None:
    rgb = np.zeros((2, 2, 3), np.uint8)
    with pytest.raises(DataError, match="expected float metres"):
        CameraView(rgb, np.ones((2, 3)), K, DOWN)
    with pytest.raises(DataError, match="uint8"):
        CameraView(rgb.astype(np.float32), np.ones((2, 2)), K, DOWN)
    with pytest.raises(DataError, match="positive"):
        Intrinsics(0.0, 1.0, 0.0, 0.0)
    assert Intrinsics.from_matrix([[450, 0, 320], [0, 451, 240], [0, 0, 1]]) == Intrinsics(450, 451, 320, 240)
    with pytest.raises(DataError, match="at least one"):
        fuse_heightmap([])
    with pytest.raises(DataError, match="min < max"):
        grid_shape([[0.75, 0.25], [-0.5, 0.5], [0.0, 0.28]], 0.003125)
    with pytest.raises(DataError, match="at most"):
        grid_shape(ws.BOUNDS, 1e-6)
    with pytest.raises(DataError, match="positive"):
        grid_shape(ws.BOUNDS, float("nan"))


# ----- against the simulator ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def scene(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TabletopEnv]:
    from progport.tasks.env import TabletopEnv

    env = TabletopEnv(
        "put-blocks-in-bowls", renderer="cliport", cache_dir=str(tmp_path_factory.mktemp("cache"))
    )
    env.reset(seed=3)
    yield env
    env.close()


def test_the_oblique_cameras_fuse_into_the_benchmarks_own_heightmap_byte_for_byte(scene: TabletopEnv) -> None:
    from progport.testing.camera_views import oblique_views

    env = scene
    assert env.frame is not None
    views = oblique_views(env.world.client, env.renderer.lighting)
    colour, height = fuse_heightmap(views)
    assert colour.tobytes() == env.frame.rgb.tobytes()
    assert height.tobytes() == env.frame.height.tobytes()


def test_the_fused_heightmap_stays_close_to_the_top_down_one(scene: TabletopEnv) -> None:
    """The measured gap reported in docs/real-robot.md ("Camera to heightmap")."""
    from progport.tasks.render import FastRenderer
    from progport.testing.camera_views import HeightError, oblique_views

    env = scene
    views = oblique_views(env.world.client, env.renderer.lighting)
    _, height = fuse_heightmap(views)
    fast = FastRenderer(env.renderer.lighting).render(env.world.client)
    error = HeightError.between(height, fast.height)
    print(error)  # the numbers in the docs: pytest -s
    assert error.mean_mm < 3.0 and error.within_5mm > 0.95
