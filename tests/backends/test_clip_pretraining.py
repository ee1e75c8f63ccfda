"""The stand-in CLIP's pretraining parts: shared trunk, losses, resumable trainer, export, builtin weights."""

from __future__ import annotations

import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import open_clip
import pytest
import torch
from safetensors.torch import load_file

from progport.backends import sealed
from progport.backends.grounding.maskclip.builtin import FILE_NAME, RECORD_NAME
from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.backends.grounding.maskclip.dense_vit import DenseViT
from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder
from progport.backends.grounding.maskclip.loading import resolve_weights
from progport.backends.grounding.maskclip.pretraining.losses import (
    Regions,
    cell_regions,
    patch_loss,
    pooled_regions,
    region_loss,
)
from progport.backends.grounding.maskclip.pretraining.presets import PRESETS
from progport.backends.grounding.maskclip.pretraining.towers import SharedTrunk
from progport.backends.grounding.maskclip.pretraining.trainer import (
    FORMAT,
    MODEL_FILE,
    STATE_FILE,
    ClipPretrainer,
    PretrainBatch,
    PretrainSettings,
)
from progport.errors import ConfigError, DataError

SIDE = 32


def tiny_model(seed: int = 0) -> open_clip.CLIP:
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return open_clip.CLIP(**PRESETS.get("vit-tiny").build_config(SIDE)).eval()


def test_the_shared_trunk_gives_clips_embedding_and_maskclips_dense_map_exactly() -> None:
    model = tiny_model()
    images = torch.randn(2, 3, SIDE, SIDE)
    with torch.no_grad():
        out = SharedTrunk(model)(images)
        assert torch.equal(out.pooled, model.encode_image(images))
        assert torch.equal(out.dense, DenseViT(model.visual)(images))


def _regions(allowed: list[list[bool]]) -> Regions:
    return Regions(
        image=torch.tensor([0, 0]),
        object_id=torch.tensor([1, 2]),
        caption=torch.tensor([0, 1]),
        allowed=torch.tensor(allowed),
    )


def test_a_region_is_pooled_over_its_own_mask_only() -> None:
    dense = torch.zeros(1, 2, 2, 2)
    dense[0, 0, :, 0] = 1.0  # left column points along channel 0
    dense[0, 1, :, 1] = 1.0  # right column along channel 1
    masks = torch.zeros(1, 8, 8, dtype=torch.long)
    masks[0, :, :4], masks[0, :, 4:] = 1, 2
    features = pooled_regions(dense, masks, _regions([[True, True], [True, True]]))
    assert torch.allclose(features, torch.eye(2), atol=1e-6)


def test_captions_also_true_of_a_region_are_left_out_of_its_softmax() -> None:
    dense = torch.randn(1, 4, 2, 2)
    masks = torch.zeros(1, 8, 8, dtype=torch.long)
    masks[0, :, :4], masks[0, :, 4:] = 1, 2
    captions = torch.nn.functional.normalize(torch.randn(2, 4), dim=-1)
    scale = torch.tensor(10.0)
    both = region_loss(dense, masks, _regions([[True, True], [True, True]]), captions, scale)
    only_own = region_loss(dense, masks, _regions([[True, False], [False, True]]), captions, scale)
    assert float(only_own) == pytest.approx(0.0, abs=1e-6)  # nothing left to contrast with
    assert float(both) > 0.0


def test_each_grid_cell_is_owned_by_the_region_covering_most_of_it() -> None:
    masks = torch.zeros(1, 8, 8, dtype=torch.long)
    masks[0, :4, :4] = 1  # exactly the top-left cell of a 2 x 2 grid
    masks[0, 4:, 4:6] = 2  # half of the bottom-right cell
    regions = Regions(
        image=torch.tensor([0, 0, 0]), object_id=torch.tensor([0, 1, 2]),
        caption=torch.tensor([0, 1, 2]), allowed=torch.ones(3, 3, dtype=torch.bool),
    )  # fmt: skip
    index, share = cell_regions(masks, regions, (2, 2))
    assert index.tolist() == [[[1, 0], [0, 0]]]  # a tie at one half goes to the lower id (background)
    assert share.tolist() == [[[1.0, 1.0], [1.0, 0.5]]]


def test_the_patch_term_is_low_when_every_cell_points_at_its_own_caption() -> None:
    masks = torch.zeros(1, 8, 8, dtype=torch.long)
    masks[0, :4, :4] = 1
    regions = Regions(
        image=torch.tensor([0, 0]), object_id=torch.tensor([0, 1]),
        caption=torch.tensor([0, 1]), allowed=torch.ones(2, 2, dtype=torch.bool),
    )  # fmt: skip
    captions = torch.eye(2)
    right = torch.zeros(1, 2, 2, 2)
    right[0, 1, 0, 0] = 1.0  # the object's cell along caption 1
    right[0, 0] = 1.0 - right[0, 1]  # the background cells along caption 0
    wrong = right.flip(1)
    scale = torch.tensor(20.0)
    assert float(patch_loss(right, masks, regions, captions, scale)) < 1e-6
    assert float(patch_loss(wrong, masks, regions, captions, scale)) > 10.0


def test_a_state_saved_before_a_setting_existed_resumes_with_its_default() -> None:
    from progport.backends.grounding.maskclip.pretraining.trainer import comparable

    old = PretrainSettings().model_dump(mode="json")
    old.pop("patch_weight")
    assert comparable(old) == comparable(PretrainSettings().model_dump(mode="json"))


def batch_source(iteration: int) -> PretrainBatch:
    """A deterministic batch: two squares of two colours on grey, captioned by colour."""
    rng = np.random.default_rng([7, iteration])
    images = torch.full((4, 3, SIDE, SIDE), -0.5)
    masks = torch.zeros(4, SIDE, SIDE, dtype=torch.long)
    for b in range(4):
        row = int(rng.integers(0, SIDE - 12))
        images[b, 0, row : row + 10, 2:12] = 1.5
        masks[b, row : row + 10, 2:12] = 1
        images[b, 2, row : row + 10, 18:28] = 1.5
        masks[b, row : row + 10, 18:28] = 2
    context = PRESETS.get("vit-tiny").architecture["text_cfg"]["context_length"]
    tokenizer = open_clip.SimpleTokenizer(context_length=context)
    regions = Regions(
        image=torch.tensor([b for b in range(4) for _ in range(3)]),
        object_id=torch.tensor([0, 1, 2] * 4),
        caption=torch.tensor([0, 1, 2] * 4),
        allowed=torch.ones(12, 3, dtype=torch.bool),
    )
    return PretrainBatch(
        images=images,
        masks=masks,
        captions=tokenizer([f"a red square and a blue square, {b}" for b in range(4)]),
        region_captions=tokenizer(["background", "red square", "blue square"]),
        regions=regions,
    )


def trainer(out: Path, iterations: int = 4) -> ClipPretrainer:
    settings = PretrainSettings(
        preset="vit-tiny", iterations=iterations, batch_size=4, warmup=1, save_every=2, patch_weight=0.5,
        region_weight=0.5,
    )
    return ClipPretrainer(settings, SIDE, batch_source, out, progress=False, metadata={"corpus": "squares"})


def test_a_resumed_run_ends_with_the_same_weights_as_an_uninterrupted_one(tmp_path: Path) -> None:
    straight = trainer(tmp_path / "straight")
    straight.run()
    first = trainer(tmp_path / "split")
    first.run(until=2)
    second = trainer(tmp_path / "split")
    second.resume()
    assert second.iteration == 2
    second.run()
    a = load_file(str(tmp_path / "straight" / MODEL_FILE))
    b = load_file(str(tmp_path / "split" / MODEL_FILE))
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert second.losses == straight.losses


def test_resuming_with_other_settings_is_refused(tmp_path: Path) -> None:
    trainer(tmp_path).run(until=2)
    other = ClipPretrainer(
        PretrainSettings(preset="vit-tiny", iterations=4, batch_size=4, learning_rate=1e-2),
        SIDE, batch_source, tmp_path, progress=False, metadata={"corpus": "squares"},
    )  # fmt: skip
    with pytest.raises(ConfigError, match="saved with a different settings"):
        other.resume()


def test_resuming_for_fewer_iterations_than_done_is_refused(tmp_path: Path) -> None:
    # Issue 31: run() trained nothing and reported the 2 iterations done as the run's count for 1 asked.
    trainer(tmp_path).run(until=2)
    with pytest.raises(ConfigError, match="has done 2 iterations, more than the 1 asked for"):
        trainer(tmp_path, iterations=1).resume()
    same = trainer(tmp_path, iterations=2)
    same.resume()
    assert same.run().iterations == 2  # as many as done: finishes at once


def test_a_damaged_state_file_is_refused(tmp_path: Path) -> None:
    trainer(tmp_path).run(until=2)
    state = tmp_path / STATE_FILE
    assert sealed.read_header(state, FORMAT, "training-state")["iteration"] == 2  # the header alone
    data = bytearray(state.read_bytes())
    data[-3] ^= 0xFF
    state.write_bytes(bytes(data))
    with pytest.raises(DataError, match=STATE_FILE):
        trainer(tmp_path).resume()
    with pytest.raises(DataError, match=STATE_FILE):
        sealed.read_header(state, FORMAT, "training-state")


def test_the_half_precision_export_loads_through_maskclip_like_any_clip_file(tmp_path: Path) -> None:
    run = trainer(tmp_path / "run", iterations=2)
    run.run()
    full = tmp_path / "run" / MODEL_FILE
    half_run = trainer(tmp_path / "half", iterations=2)
    half_run.run(dtype=torch.float16)
    half = tmp_path / "half" / MODEL_FILE
    assert half.stat().st_size < 0.6 * full.stat().st_size
    heightmap = np.random.default_rng(0).integers(0, 255, (32, 64, 3), dtype=np.uint8)
    maps = [
        MaskCLIPGrounder.from_config(MaskCLIPConfig(checkpoint=path, image_size=(32, 64))).ground(heightmap, "red")
        for path in (full, half)
    ]
    assert np.abs(maps[0] - maps[1]).max() < 0.02


def _ship(directory: Path, model: Path) -> None:
    directory.mkdir()
    (directory / FILE_NAME).write_bytes(model.read_bytes())
    record = {"sha256": hashlib.sha256(model.read_bytes()).hexdigest(), "bytes": model.stat().st_size}
    (directory / RECORD_NAME).write_text(json.dumps(record))


def test_without_weights_maskclip_falls_back_to_the_builtin_stand_in_with_a_notice(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    trainer(tmp_path / "run", iterations=1).run()
    shipped = tmp_path / "weights"
    _ship(shipped, tmp_path / "run" / MODEL_FILE)
    with caplog.at_level(logging.WARNING):
        source = resolve_weights(MaskCLIPConfig(), environ={}, builtin=shipped)
    assert source.value == str(shipped / FILE_NAME)
    assert "using the builtin stand-in" in caplog.text
    named = resolve_weights(MaskCLIPConfig(checkpoint="builtin"), environ={}, builtin=shipped)
    assert named.value == str(shipped / FILE_NAME) and "builtin" in named.origin
    user = tmp_path / "run" / MODEL_FILE
    assert resolve_weights(MaskCLIPConfig(checkpoint=user), environ={}, builtin=shipped).value == str(user)


def test_a_damaged_or_missing_builtin_stand_in_is_one_clear_error(tmp_path: Path) -> None:
    trainer(tmp_path / "run", iterations=1).run()
    shipped = tmp_path / "weights"
    _ship(shipped, tmp_path / "run" / MODEL_FILE)
    with (shipped / FILE_NAME).open("r+b") as handle:
        handle.seek(-5, 2)
        handle.write(b"\x00\x01\x02\x03\x04")
    with pytest.raises(DataError, match="does not match its recorded SHA-256"):
        resolve_weights(MaskCLIPConfig(), environ={}, builtin=shipped)
    with pytest.raises(DataError, match="has no builtin CLIP stand-in"):
        resolve_weights(MaskCLIPConfig(checkpoint="builtin"), environ={}, builtin=tmp_path / "none")
    with pytest.raises(ConfigError, match="MaskCLIP needs CLIP weights"):
        resolve_weights(MaskCLIPConfig(), environ={}, builtin=tmp_path / "none")


def test_the_memory_estimate_grows_with_the_batch_and_refuses_what_cannot_fit() -> None:
    preset = PRESETS.get("vit-s8")
    small, big = preset.training_bytes(8, 96), preset.training_bytes(64, 96)
    assert 0 < small < big
    assert preset.training_bytes(1024, 224) > 24 * 2**30  # the pipeline refuses this on a 24 GB machine
