"""The ``transporter`` action backend on synthetic observations: valid actions, scaling, errors."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from progport.backends.action.base import ACTION, ActionRequest, create_action
from progport.backends.action.transporter import preprocess
from progport.backends.action.transporter.backend import TransporterAction
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.inference import model_pixel_to_xy, refine_place
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.model_io import save_model
from progport.backends.action.transporter.preprocess import (
    full_to_model_pixel,
    grounding_maps,
    heightmap_input,
    map_input,
)
from progport.backends.action.transporter.samples import DemoStep, StepSource, batch_from_steps
from progport.core import workspace
from progport.core.records import Action, Observation, SE2Pose
from progport.errors import ConfigError, DataError

QUARTER = TransporterConfig(  # model at a quarter of the heightmap resolution
    height=80, width=40, n_rotations=6, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)


def _observation(seed: int) -> Observation:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 256, size=(320, 160, 3), dtype=np.uint8)
    height = np.zeros((320, 160), dtype=np.float32)
    height[100:120, 40:60] = 0.02
    return Observation(rgb=rgb, height=height, instruction="pack it")


def _masks() -> tuple[np.ndarray, np.ndarray]:
    pick = np.zeros((320, 160), np.float32)
    pick[100:120, 40:60] = 1.0
    place = np.zeros((320, 160), np.float32)
    place[200:240, 80:120] = 1.0
    return pick, place


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("ckpt") / "model.safetensors"
    save_model(path, build_model(QUARTER, seed=2), {"note": "random weights"})
    return path


def test_registered_as_transporter(checkpoint: Path) -> None:
    assert ACTION.get("transporter") is TransporterAction
    backend = create_action("transporter", {"checkpoint": str(checkpoint)})
    assert isinstance(backend, TransporterAction) and backend.metadata == {"note": "random weights"}


@pytest.mark.parametrize(
    "verb, primitive", [("pack", "pick_place"), ("push", "push"), ("fold", "pick_place")]
)
def test_act_returns_a_valid_action_inside_the_grounded_regions(
    checkpoint: Path, verb: str, primitive: str
) -> None:
    backend = TransporterAction.from_checkpoint(checkpoint)
    pick, place = _masks()
    result = backend.act(ActionRequest(_observation(0), pick, place, verb, "in"))
    action = result.action
    assert action.primitive == primitive
    if primitive == "push":  # a push may start up to push_reach (6 model px = 24 heightmap px) off its mask
        rows, cols = (4 * r for r in QUARTER.push_reach_pixels)
        pick = np.zeros_like(pick)
        pick[100 - rows : 120 + rows, 40 - cols : 60 + cols] = 1.0
    for pose, mask in ((action.pose0, pick), (action.pose1, place)):
        assert workspace.in_workspace(pose.x, pose.y)
        u, v = workspace.xy_to_pix(pose.x, pose.y)
        assert mask[int(u), int(v)] == 1.0  # the output fusion keeps the argmax on the grounded region
    assert action.pose0.yaw == 0.0
    assert -math.pi < action.pose1.yaw <= math.pi
    # sub-pixel decoding: within half a bin of a bin's yaw, and exactly a bin's yaw without it
    bins = [2 * math.pi * r / 6 for r in range(6)]
    gap = min(abs(math.remainder(action.pose1.yaw - b, 2 * math.pi)) for b in bins)
    assert gap <= math.pi / 6 + 1e-9
    plain = create_action("transporter", {"checkpoint": str(checkpoint), "subpixel": False})
    argmax = plain.act(ActionRequest(_observation(0), *_masks(), verb, "in")).action
    assert any(math.isclose(math.remainder(argmax.pose1.yaw - b, 2 * math.pi), 0, abs_tol=1e-9) for b in bins)
    assert argmax.pose0 == action.pose0  # the pick is the argmax pixel either way
    step = 4 * workspace.PIXEL_SIZE  # one model pixel: the refined place stays within it of the argmax
    assert abs(argmax.pose1.x - action.pose1.x) <= step and abs(argmax.pose1.y - action.pose1.y) <= step
    assert result.pick_scores.shape == (320, 160) and result.pick_scores.dtype == np.float32
    assert result.place_scores.shape == (6, 320, 160)
    # probabilities per model pixel, each repeated over the 4 x 4 heightmap pixels it covers
    assert result.pick_scores.sum() == pytest.approx(16.0, rel=1e-4)
    assert result.place_scores.sum() == pytest.approx(16.0, rel=1e-4)


def test_batched_requests_match_single_requests(checkpoint: Path) -> None:
    backend = TransporterAction.from_checkpoint(checkpoint)
    pick, place = _masks()
    requests = [ActionRequest(_observation(s), pick, place, "put", "in") for s in (1, 2, 3)]
    batched = backend.act_batch(requests)
    for request, result in zip(requests, batched, strict=True):
        single = backend.act(request)
        assert (
            single.action.pose0 == result.action.pose0 and single.action.primitive == result.action.primitive
        )
        a, b = single.action.pose1, result.action.pose1  # refined from logits equal up to float rounding
        assert (a.x, a.y, a.yaw) == pytest.approx((b.x, b.y, b.yaw), abs=1e-5)
        np.testing.assert_allclose(single.place_scores, result.place_scores, rtol=1e-4, atol=1e-9)


def test_pixel_scaling_between_model_and_heightmap() -> None:
    # model pixel (0, 0) at quarter resolution covers heightmap pixels 0..3: its centre is at 1.5
    x, y = model_pixel_to_xy((0, 0), QUARTER)
    assert x == pytest.approx(workspace.X_MIN + 2 * workspace.PIXEL_SIZE)
    assert y == pytest.approx(workspace.Y_MIN + 2 * workspace.PIXEL_SIZE)
    full = TransporterConfig()
    fx, fy = model_pixel_to_xy((7, 3), full)
    ex, ey = workspace.pix_to_xy(7, 3)
    assert (fx, fy) == pytest.approx((float(ex), float(ey)))
    assert full_to_model_pixel([[319, 159], [4, 7]], QUARTER).tolist() == [[79, 39], [1, 1]]


def test_inputs_are_normalised_and_resized() -> None:
    obs = _observation(4)
    image = heightmap_input(obs.rgb[None], obs.height[None], QUARTER)
    assert image.shape == (1, 6, 80, 40)
    colour = (obs.rgb[:4, :4, 0].astype(np.float64) / 255.0).mean()
    assert image[0, 0, 0, 0].item() == pytest.approx(
        (colour - preprocess.COLOR_MEAN) / preprocess.COLOR_STD, rel=1e-5
    )
    raised = (0.02 - preprocess.HEIGHT_MEAN) / preprocess.HEIGHT_STD
    assert torch.allclose(image[0, 3:, 26, 11], torch.full((3,), raised))
    pick, _ = _masks()
    resized = map_input(pick[None], QUARTER)
    assert resized.shape == (1, 1, 80, 40) and resized[0, 0, 27, 12] == 1.0 and resized[0, 0, 60, 30] == 0.0
    with pytest.raises(DataError, match=r"rgb has shape \(1, 100, 160, 3\)"):
        heightmap_input(obs.rgb[None, :100], obs.height[None], QUARTER)


def test_push_pick_maps_are_dilated_by_the_push_reach_and_others_are_not() -> None:
    pick, place = _masks()
    assert QUARTER.push_reach_pixels == (6, 6)  # 8 cm at 12.5 mm per model pixel
    maps, places = grounding_maps(np.stack([pick, pick]), np.stack([place, place]), ["push", "pack"], QUARTER)
    plain = map_input(pick[None], QUARTER)[0, 0]
    torch.testing.assert_close(maps[1, 0], plain)
    torch.testing.assert_close(places, map_input(np.stack([place, place]), QUARTER))
    grown = maps[0, 0] > 0.5
    rows, cols = torch.nonzero(plain > 0.5, as_tuple=True)
    assert grown.sum() > (plain > 0.5).sum()
    expected = torch.zeros_like(grown)
    expected[int(rows.min()) - 6 : int(rows.max()) + 7, int(cols.min()) - 6 : int(cols.max()) + 7] = True
    assert torch.equal(grown, expected)
    none = QUARTER.replace(push_reach=0.0)
    torch.testing.assert_close(grounding_maps(pick[None], place[None], ["push"], none)[0][0, 0], plain)
    with pytest.raises(ConfigError, match="push_reach"):
        QUARTER.replace(push_reach=-0.01)
    with pytest.raises(DataError, match="1 action words for 2 grounding maps"):
        grounding_maps(np.stack([pick, pick]), np.stack([place, place]), ["push"], QUARTER)


def test_poses_on_the_far_workspace_edge_belong_to_the_last_pixel() -> None:
    pick, place = _masks()
    edge = Action(SE2Pose(workspace.X_MAX, workspace.Y_MAX, 0.0), SE2Pose(0.5, 0.0, 0.0), "push")
    step = DemoStep(_observation(9), pick, place, edge, "push", "into")
    batch = batch_from_steps([step], QUARTER)
    assert batch.pick_pixel.tolist() == [[79, 39]]
    off = Action(SE2Pose(workspace.X_MAX + 0.01, 0.0, 0.0), SE2Pose(0.5, 0.0, 0.0), "push")
    with pytest.raises(DataError, match=r"expert pose0 \(0\.760, 0\.000\) lies outside"):
        batch_from_steps([DemoStep(_observation(9), pick, place, off, "push", "into")], QUARTER)


def test_missing_or_absent_checkpoints_are_config_errors(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="checkpoint not found"):
        TransporterAction.from_checkpoint(tmp_path / "nowhere")
    from progport.backends.action.transporter.backend import default_checkpoint

    if default_checkpoint() is None:
        with pytest.raises(ConfigError, match="needs a checkpoint"):
            TransporterAction()


def test_expert_steps_become_batches_the_backend_reproduces(checkpoint: Path) -> None:
    pick, place = _masks()
    x0, y0 = workspace.pix_to_xy(110, 50)
    x1, y1 = workspace.pix_to_xy(221, 97)
    expert = Action(
        SE2Pose(float(x0), float(y0), 0.3), SE2Pose(float(x1), float(y1), 0.3 + 2 * math.pi / 6 * 5)
    )
    steps = [DemoStep(_observation(s), pick, place, expert, "pack", "in") for s in (0, 1)]
    batch = batch_from_steps(steps, QUARTER)
    assert batch.pick_pixel.tolist() == [[27, 12]] * 2 and batch.place_pixel.tolist() == [[55, 24]] * 2
    assert batch.place_rotation_bin.tolist() == [5, 5]
    assert batch.action_id.tolist() == [QUARTER.action_id("pack")] * 2
    drawn = StepSource(steps, QUARTER)(np.random.default_rng(0), 3)
    assert drawn.size == 3
    off = Action(SE2Pose(2.0, 0.0), expert.pose1)
    with pytest.raises(DataError, match=r"expert pose0 \(2\.000, 0\.000\) lies outside"):
        batch_from_steps([DemoStep(_observation(0), pick, place, off, "pack", "in")], QUARTER)


def test_refined_place_is_the_local_mean_and_the_parabola_vertex() -> None:
    logits = torch.full((6, 10, 8), -20.0)
    logits[2, 4, 3] = 0.0
    assert refine_place(logits, (4, 3), 2) == pytest.approx(
        (4.0, 3.0, 2.0), abs=1e-6
    )  # a lone peak stays put
    logits[2, 5, 3] = 0.0  # an equal neighbour below: half a pixel down
    row, col, _ = refine_place(logits, (4, 3), 2)
    assert (row, col) == pytest.approx((4.5, 3.0), abs=1e-6)
    # logits -(r - 2.3)^2 over the bins at the maximum's pixel: the parabola's vertex is bin 2.3
    for r in range(6):
        logits[r, 4, 3] = -((r - 2.3) ** 2)
    assert refine_place(logits, (4, 3), 2)[2] == pytest.approx(2.3, abs=1e-6)
    # the bins are circular: at bin 0 the neighbours are bins 5 and 1; the shift is at most half a bin
    for r, value in enumerate([0.0, -4.0, -9.0, -9.0, -9.0, -0.1]):
        logits[r, 0, 0] = value
    assert -0.5 <= refine_place(logits, (0, 0), 0)[2] < 0.0
    logits[:, 0, 0] = torch.tensor([0.0, 1.0, -9.0, -9.0, -9.0, -9.0])  # not a maximum: clipped to half a bin
    assert refine_place(logits, (0, 0), 0)[2] == pytest.approx(0.5)
    logits[:, 0, 0] = 0.0  # flat: no shift
    assert refine_place(logits, (0, 0), 0)[2] == 0.0


def test_refined_place_builds_its_grids_on_the_logits_device() -> None:
    """The pixel grids were CPU tensors multiplied with the logits' window: ``act --device cuda`` crashed.

    A meta tensor stands in for another device where there is no GPU: the sums must not mix devices
    (they stop only where a value is read out of a meta tensor, which holds none).
    """
    with pytest.raises(RuntimeError) as raised:
        refine_place(torch.zeros(6, 10, 8, device="meta"), (4, 3), 2)
    assert "device" not in str(raised.value), raised.value


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
def test_refined_place_on_cuda_equals_the_cpu() -> None:
    logits = torch.randn(6, 10, 8, generator=torch.Generator().manual_seed(0))
    assert refine_place(logits.cuda(), (4, 3), 2) == pytest.approx(refine_place(logits, (4, 3), 2), abs=1e-9)
