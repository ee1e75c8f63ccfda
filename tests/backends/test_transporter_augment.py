"""SE(2) augmentation: targets move with the scene, seeded determinism, bins unchanged, identity at sigma 0."""

from __future__ import annotations

import numpy as np
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.backends.action.transporter.augment import augment, move_pixels
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.testing.synthetic_transporter import SyntheticKitting

CONFIG = TransporterConfig(
    height=64, width=32, n_rotations=8, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)


def _marked_batch(seed: int, b: int = 6) -> TransporterBatch:
    """Synthetic scenes whose channel 0 marks the pick pixel (+1 blob) and channel 1 the place pixel."""
    batch = SyntheticKitting(CONFIG)(np.random.default_rng(seed), b)
    image = torch.zeros_like(batch.image)
    for i in range(b):
        for channel, (u, v) in ((0, batch.pick_pixel[i]), (1, batch.place_pixel[i])):
            image[i, channel, u - 1 : u + 2, v - 1 : v + 2] = 1.0
    return TransporterBatch(**{**batch.__dict__, "image": image})


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_targets_move_with_the_image_and_maps(seed: int) -> None:
    batch = _marked_batch(seed)
    out = augment(batch, torch.Generator().manual_seed(seed), TransporterTrainConfig(rotation_sigma_deg=60.0))
    for i in range(batch.size):
        u, v = out.pick_pixel[i].tolist()
        assert out.image[i, 0, u, v] > 0.5
        u, v = out.place_pixel[i].tolist()
        assert out.image[i, 1, u, v] > 0.5
        # the pick map (the piece's mask) still covers the moved pick pixel
        u, v = out.pick_pixel[i].tolist()
        assert out.pick_map[i, 0, max(u - 1, 0) : u + 2, max(v - 1, 0) : v + 2].max() > 0.4
    assert torch.equal(out.place_rotation_bin, batch.place_rotation_bin)
    assert torch.equal(out.action_id, batch.action_id)
    out.validate(CONFIG)


def test_augmentation_is_seeded_by_the_generator_alone() -> None:
    batch = _marked_batch(3)
    config = TransporterTrainConfig()
    a = augment(batch, torch.Generator().manual_seed(5), config)
    b = augment(batch, torch.Generator().manual_seed(5), config)
    c = augment(batch, torch.Generator().manual_seed(6), config)
    assert torch.equal(a.image, b.image) and torch.equal(a.pick_pixel, b.pick_pixel)
    assert not torch.equal(a.image, c.image)
    assert not torch.equal(a.pick_pixel, batch.pick_pixel)  # something really moved


def test_zero_sigma_is_the_identity() -> None:
    batch = SyntheticKitting(CONFIG)(np.random.default_rng(1), 3)
    out = augment(
        batch, torch.Generator().manual_seed(0), TransporterTrainConfig(rotation_sigma_deg=0.0, translation_sigma=0.0)
    )
    torch.testing.assert_close(out.image, batch.image, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(out.place_map, batch.place_map, atol=1e-5, rtol=1e-5)
    assert torch.equal(out.pick_pixel, batch.pick_pixel) and torch.equal(out.place_pixel, batch.place_pixel)


def test_targets_stay_inside_the_margin_even_for_huge_perturbations() -> None:
    batch = SyntheticKitting(CONFIG)(np.random.default_rng(2), 16)
    config = TransporterTrainConfig(rotation_sigma_deg=180.0, translation_sigma=1.0, augment_margin=3)  # the largest allowed
    out = augment(batch, torch.Generator().manual_seed(1), config)
    for pixels in (out.pick_pixel, out.place_pixel):
        assert (pixels[:, 0] >= 3).all() and (pixels[:, 0] < CONFIG.height - 3).all()
        assert (pixels[:, 1] >= 3).all() and (pixels[:, 1] < CONFIG.width - 3).all()


def test_quarter_turn_moves_pixels_counter_clockwise_about_the_centre() -> None:
    # In (col, row) = world (x, y), +90 degrees turns +x into +y: a pixel right of centre moves below it.
    # Pixel (32, 26) has its centre at (x, y) = (26.5, 32.5), offset (10.5, 0.5) from the centre (16, 32);
    # turned, the offset is (-0.5, 10.5): centre (15.5, 42.5), i.e. pixel (42, 15).
    moved = move_pixels(torch.tensor([[32, 26]]), torch.tensor([np.pi / 2]), torch.zeros(1, 2), 64, 32)
    assert moved.tolist() == [[42, 15]]
