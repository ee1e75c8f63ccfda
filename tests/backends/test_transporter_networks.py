"""Q_pick / Q_place: shapes at several batch sizes, correlation modes, equivariance, fusion gating, FiLM."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import (
    PROFILES,
    TransporterConfig,
    TransporterTrainConfig,
    profile,
)
from progport.backends.action.transporter.inference import argmax_place, bin_to_yaw, yaw_to_bin
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.networks import DecoderStage, FiLM
from progport.backends.action.transporter.pick import goal_channels
from progport.backends.action.transporter.place import (
    correlate_conv,
    correlate_fft,
    instance_offset,
    pick_channels,
    rotated_crops,
    rotated_offsets,
    shifted_gates,
)
from progport.errors import ConfigError
from progport.testing.synthetic_transporter import SyntheticKitting

TINY = TransporterConfig(
    height=32, width=16, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)


def random_batch(config: TransporterConfig, b: int, seed: int = 0) -> TransporterBatch:
    g = torch.Generator().manual_seed(seed)
    h, w = config.height, config.width
    return TransporterBatch(
        image=torch.randn(b, 6, h, w, generator=g),
        pick_map=torch.rand(b, 1, h, w, generator=g),
        place_map=torch.rand(b, 1, h, w, generator=g),
        action_id=torch.randint(0, len(config.actions) + 1, (b,), generator=g),
        relation_id=torch.randint(0, len(config.relations) + 1, (b,), generator=g),
        pick_pixel=torch.stack(
            [torch.randint(0, h, (b,), generator=g), torch.randint(0, w, (b,), generator=g)], 1
        ),
        place_pixel=torch.stack(
            [torch.randint(0, h, (b,), generator=g), torch.randint(0, w, (b,), generator=g)], 1
        ),
        place_rotation_bin=torch.randint(0, config.n_rotations, (b,), generator=g),
    ).validate(config)


@pytest.mark.parametrize("norm", ["group", "batch"])
@pytest.mark.parametrize("b", [1, 2, 5])
def test_output_shapes_at_several_batch_sizes(norm: str, b: int) -> None:
    config = TINY.replace(norm=norm, widths=(8, 16, 16))
    model = build_model(config)
    pick, place = model(random_batch(config, b))
    assert pick.shape == (b, config.height, config.width)
    assert place.shape == (b, config.n_rotations, config.height, config.width)
    assert torch.isfinite(pick).all() and torch.isfinite(place).all()


def test_batched_equals_one_by_one_in_eval_mode() -> None:
    model = build_model(TINY).eval()
    batch = random_batch(TINY, 3, seed=4)
    with torch.no_grad():
        pick, place = model(batch)
        for i in range(3):
            one_pick, one_place = model(batch.take(i, i + 1))
            torch.testing.assert_close(one_pick[0], pick[i], atol=1e-5, rtol=1e-5)
            torch.testing.assert_close(one_place[0], place[i], atol=1e-5, rtol=1e-5)


@settings(max_examples=15, deadline=None)
@given(
    b=st.integers(1, 3),
    r=st.integers(1, 4),
    d=st.integers(1, 3),
    size=st.integers(1, 9),
    h=st.integers(4, 20),
    w=st.integers(4, 20),
    seed=st.integers(0, 1000),
)
def test_fft_correlation_equals_grouped_conv(
    b: int, r: int, d: int, size: int, h: int, w: int, seed: int
) -> None:
    g = torch.Generator().manual_seed(seed)
    key = torch.randn(b, d, h, w, generator=g, dtype=torch.float64)
    kernels = torch.randn(b * r, d, size, size, generator=g, dtype=torch.float64)
    direct = correlate_conv(key, kernels)
    assert direct.shape == (b, r, h, w)
    torch.testing.assert_close(correlate_fft(key, kernels), direct, atol=1e-9, rtol=1e-9)


def test_correlation_peaks_where_the_kernel_matches() -> None:
    key = torch.zeros(1, 1, 20, 20)
    key[0, 0, 12, 5] = 1.0
    key[0, 0, 13, 5] = 2.0
    kernel = torch.zeros(1, 1, 4, 4)  # crop offsets -2..1: the match is at offsets 0 and +1 rows
    kernel[0, 0, 2, 2] = 1.0
    kernel[0, 0, 3, 2] = 2.0
    out = correlate_conv(key, kernel)
    assert torch.nonzero(out[0, 0] == out.max()).tolist() == [[12, 5]]


def test_rotated_crop_turns_content_counter_clockwise() -> None:
    image = torch.zeros(1, 1, 16, 16)
    image[0, 0, 8, 11] = 1.0  # three columns to the right (+x) of the pick pixel (8, 8)
    crops = rotated_crops(image, torch.tensor([[8, 8]]), 4, 8)[:, 0]
    # Crop centre sits at (4, 4); +90 degrees about z turns +x into +y (rows).
    positions = [tuple(torch.nonzero(c > 0.5)[0].tolist()) for c in crops]
    assert positions == [(4, 7), (7, 4), (4, 1), (1, 4)]


def _scene(h: int, w: int, blobs: list[tuple[int, int, int]], seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    image = torch.full((1, 6, h, w), -1.0)
    for u, v, s in blobs:
        image[0, :, u : u + s, v : v + s] = torch.randn(6, s, s, generator=g)
    return image


@pytest.mark.parametrize("shift", [(8, 0), (0, -8), (-4, 4)])
def test_place_module_is_equivariant_to_translating_the_scene(shift: tuple[int, int]) -> None:
    # Objects stay far enough from the border that padding and GroupNorm statistics are unchanged;
    # shifts are multiples of the encoder stride (4), where a strided FCN is exactly equivariant.
    size = 96
    # (place_sees_pick off: its goal channels are measured from the place map, which stays put here)
    config = TINY.replace(
        height=size, width=size, widths=(8, 8, 8), crop_size=8, mask_as_input=False, place_sees_pick=False
    )
    model = build_model(config, seed=3).eval()
    blobs = [(44, 42, 4), (49, 52, 3), (42, 51, 2)]
    du, dv = shift
    pick = torch.tensor([[46, 44]])
    ones = torch.ones(1, 1, size, size)
    ids = torch.tensor([1])
    with torch.no_grad():
        base = model.place(_scene(size, size, blobs, 0), ones, ones, ids, ids, pick)
        moved_blobs = [(u + du, v + dv, s) for u, v, s in blobs]
        moved_scene = _scene(size, size, moved_blobs, 0)
        moved = model.place(moved_scene, ones, ones, ids, ids, pick + torch.tensor(shift))
    lo, hi = 36, 60  # interior window around the objects, away from border and crop effects
    expected = base[0][:, lo:hi, lo:hi]
    actual = moved[0][:, lo + du : hi + du, lo + dv : hi + dv]
    torch.testing.assert_close(actual, expected, atol=1e-4, rtol=1e-4)
    assert expected.std() > 1e-3  # the comparison is not between constant maps


def test_zero_grounding_map_gates_decoder_features_and_output() -> None:
    # the paper's fusion (Eq. 4) at the suction point; the object gate shifts the map (tests below)
    config = TINY.replace(height=32, width=32, widths=(8, 8, 8), crop_size=8, place_gate="suction")
    model = build_model(config, seed=1).eval()
    batch = random_batch(config, 2, seed=2)
    place_map = torch.ones(2, 1, 32, 32)
    place_map[..., :16] = 0.0  # the left half holds no place target
    gated: list[torch.Tensor] = []
    hooks = [
        m.register_forward_hook(lambda _m, _i, out: gated.append(out))
        for m in model.place.key.modules()
        if isinstance(m, DecoderStage)
    ]
    with torch.no_grad():
        logits = model.place(
            batch.image, batch.pick_map, place_map, batch.action_id, batch.relation_id, batch.pick_pixel
        )
    for hook in hooks:
        hook.remove()
    assert len(gated) == 2
    for features in gated:
        quarter = features.shape[-1] // 4  # well inside the zeroed half at this layer's resolution
        assert torch.count_nonzero(features[..., :quarter]) == 0
        assert torch.count_nonzero(features[..., -quarter:]) > 0
    pixel, _ = argmax_place(logits)
    assert (pixel[:, 1] >= 16).all()
    gap = logits[..., 16:].amax(dim=(1, 2, 3)) - logits[..., :16].amax(dim=(1, 2, 3))
    assert (gap > math.log(1.0 / config.mask_floor) - 2.0).all()


def _ring(h: int, w: int, centre: tuple[int, int], outer: float, inner: float) -> torch.Tensor:
    rows, cols = torch.meshgrid(torch.arange(h), torch.arange(w), indexing="ij")
    radius = torch.hypot(rows - centre[0] + 0.0, cols - centre[1] + 0.0)
    return ((radius <= outer) & (radius >= inner)).float()[None, None]


def test_instance_offset_points_from_the_pick_pixel_to_its_instance_centre() -> None:
    # Two rings in one pick map: the offset is to the centre of the ring under the pick pixel only.
    pick_map = _ring(40, 40, (10, 10), 5.0, 2.0) + _ring(40, 40, (28, 30), 5.0, 2.0)
    pixels = torch.tensor([[10, 14], [24, 30], [0, 39]])  # on ring 1's rim, on ring 2's, off both
    offsets = instance_offset(pick_map.expand(3, -1, -1, -1), pixels, reach=12)
    torch.testing.assert_close(offsets, torch.tensor([[0.0, -4.0], [4.0, 0.0], [0.0, 0.0]]))


def test_rotated_offsets_turn_as_the_query_crop_turns_its_content() -> None:
    # Where the crop of bin r shows the instance's centre is where the rotated offset says it is.
    pick_map = torch.zeros(1, 1, 32, 32)
    pick_map[0, 0, 17, 19] = 1.0  # the centre, 1 row down and 3 columns right of the pick pixel
    offset = torch.tensor([[1.0, 3.0]])
    crops = rotated_crops(pick_map, torch.tensor([[16, 16]]), 4, 16)[:, 0]
    seen = [torch.nonzero(c > 0.5)[0].float() - 8.0 for c in crops]
    torch.testing.assert_close(torch.stack(seen), rotated_offsets(offset, 4)[0])


def test_object_gates_shift_the_place_map_so_the_centre_lands_inside() -> None:
    place_map = torch.zeros(1, 1, 24, 24)
    place_map[0, 0, 12, 12] = 1.0  # a one-pixel peg
    gates = shifted_gates(place_map, torch.tensor([[0.0, -4.0]]), 4)  # centre 4 columns left of the pick
    # bin 0: the pick point must go 4 columns right of the peg; bin 1 (+90 deg): 4 rows below it
    peaks = [tuple(torch.nonzero(g > 0.99)[0].tolist()) for g in gates[0]]
    assert peaks == [(12, 16), (16, 12), (12, 8), (8, 12)]
    torch.testing.assert_close(shifted_gates(place_map, torch.zeros(1, 2), 4), place_map.expand(1, 4, -1, -1))


def test_object_gating_follows_the_action_kind() -> None:
    config = TINY.replace(height=32, width=32, widths=(8, 8, 8), crop_size=24, place_gate="object")
    assert config.object_gated_ids == (True, True, True, False, True, False, True)  # push, align: no
    model = build_model(config, seed=4).eval()
    pick_map = _ring(32, 32, (10, 10), 4.0, 1.5).expand(2, -1, -1, -1)
    place_map = torch.rand(2, 1, 32, 32, generator=torch.Generator().manual_seed(0))
    ids = torch.tensor([config.action_id("move"), config.action_id("align")])
    pixels = torch.tensor([[10, 14], [10, 14]])
    gate = model.place.gate(pick_map, place_map, ids, pixels)
    assert gate.shape == (2, 4, 32, 32)
    torch.testing.assert_close(gate[0, 0, :, 8:], place_map[0, 0, :, 4:-4])  # shifted by the 4 columns
    torch.testing.assert_close(gate[1], place_map[1].expand(4, -1, -1))  # align gates its bead, unshifted
    plain = build_model(config.replace(place_gate="suction"), seed=4).eval()
    assert plain.place.gate(pick_map, place_map, ids, pixels) is place_map
    assert TransporterConfig.from_saved({}, "old").place_gate == "suction"  # checkpoints made before it


def test_pick_output_follows_the_pick_map() -> None:
    model = build_model(TINY, seed=5).eval()
    batch = random_batch(TINY, 4, seed=6)
    pick_map = torch.zeros(4, 1, TINY.height, TINY.width)
    targets = [(3, 4), (20, 10), (31, 15), (0, 0)]
    for i, (u, v) in enumerate(targets):
        pick_map[i, 0, u, v] = 1.0
    with torch.no_grad():
        logits = model.pick(batch.image, pick_map, batch.place_map, batch.action_id, batch.relation_id)
    flat = logits.flatten(1).argmax(1)
    assert [(int(f) // TINY.width, int(f) % TINY.width) for f in flat] == targets


def test_goal_channels_measure_offsets_from_the_place_map_centroid() -> None:
    place = torch.zeros(3, 1, 16, 8)
    place[0, 0, 2:4, 1:3] = 1.0  # centroid (2.5, 1.5)
    place[1, 0, 10, 6] = 0.5  # a soft single pixel: centroid (10, 6)
    goal = goal_channels(place)  # sample 2 is empty: offsets from the image centre (7.5, 3.5)
    assert goal.shape == (3, 4, 16, 8)
    torch.testing.assert_close(goal[:, 0], place[:, 0])
    for i, (r, c) in enumerate([(2.5, 1.5), (10.0, 6.0), (7.5, 3.5)]):
        torch.testing.assert_close(goal[i, 1, 0, 0], torch.tensor(-r / 16))
        torch.testing.assert_close(goal[i, 2, 0, 0], torch.tensor(-c / 16))
        torch.testing.assert_close(goal[i, 3, 0, 0], torch.tensor(math.hypot(r, c) / 16))
    # Translating the goal translates the channels: the offset field is the same relative to it.
    moved = goal_channels(torch.roll(place[:1], shifts=(5, 2), dims=(2, 3)))
    torch.testing.assert_close(moved[0, 1:, 5:, 2:], goal[0, 1:, :-5, :-2])


def test_the_pick_stream_sees_the_goal_only_when_configured() -> None:
    batch = random_batch(TINY, 1, seed=9)
    ones = torch.ones_like(batch.pick_map)
    left, right = torch.zeros_like(ones), torch.zeros_like(ones)
    left[..., :4], right[..., -4:] = 1.0, 1.0
    for config, differs in ((TINY, True), (TINY.replace(pick_sees_goal=False), False)):
        model = build_model(config, seed=10).eval()
        with torch.no_grad():
            a = model.pick(batch.image, ones, left, batch.action_id, batch.relation_id)
            b = model.pick(batch.image, ones, right, batch.action_id, batch.relation_id)
        assert bool((a - b).abs().max() > 1e-4) is differs


def test_the_place_key_sees_the_pick_only_when_configured() -> None:
    """Uniform inputs make every interior crop alike: only the pick-relative channels tell two picks apart."""
    config = TINY.replace(height=48, width=48, crop_size=8)
    ones = torch.ones(1, 1, 48, 48)
    image = torch.zeros(1, 6, 48, 48)
    ids = torch.tensor([1]), torch.tensor([1])
    for cfg, differs in ((config, True), (config.replace(place_sees_pick=False), False)):
        model = build_model(cfg, seed=12).eval()
        with torch.no_grad():
            a = model.place(image, ones, ones, *ids, torch.tensor([[20, 20]]))
            b = model.place(image, ones, ones, *ids, torch.tensor([[26, 22]]))
        assert bool((a - b).abs().max() > 1e-5) is differs


def test_pick_channels_are_offsets_from_the_pick() -> None:
    channels = pick_channels(torch.tensor([[2, 3]]), 6, 8)
    assert channels.shape == (1, 3, 6, 8) and channels[0, :, 2, 3].abs().max() == 0.0
    torch.testing.assert_close(channels[0, :2, 5, 7], torch.tensor([3 / 8, 4 / 8]))
    torch.testing.assert_close(channels[0, 2, 5, 7], torch.tensor(5 / 8))


def test_constants_condition_the_output_through_film() -> None:
    model = build_model(TINY, seed=7).eval()
    for module in model.modules():
        if isinstance(module, FiLM):
            torch.nn.init.normal_(module.linear.weight, std=0.5)
    batch = random_batch(TINY, 1, seed=8)
    ones = torch.ones_like(batch.pick_map)
    with torch.no_grad():
        a = model.pick(batch.image, ones, ones, torch.tensor([TINY.action_id("pack")]), torch.tensor([1]))
        b = model.pick(batch.image, ones, ones, torch.tensor([TINY.action_id("push")]), torch.tensor([1]))
    assert (a - b).abs().max() > 1e-3
    assert TINY.action_id("juggle") == 0 and TINY.relation_id("beneath") == 0


def test_profiles_are_valid_and_cpu_small_is_smaller() -> None:
    assert set(PROFILES.names()) == {"paper", "cpu-small"}
    paper, small = profile("paper"), profile("cpu-small")
    assert (paper.model.height, paper.model.width, paper.model.n_rotations) == (320, 160, 36)
    assert paper.model.crop_size == 64 and paper.train.lr == 2e-4 and paper.train.iterations == 200_000
    assert small.model.scale == (2.0, 2.0)
    assert sum(p.numel() for p in build_model(small.model).parameters()) < 0.1 * sum(
        p.numel() for p in build_model(paper.model).parameters()
    )
    # the synthetic task fits every profile's geometry
    sample = SyntheticKitting(small.model)(np.random.default_rng(0), 1)
    sample.validate(small.model)


def test_bad_configs_name_the_field() -> None:
    with pytest.raises(ConfigError, match="height=30 must be divisible"):
        TINY.replace(height=30, widths=(8, 16, 16))
    with pytest.raises(ConfigError, match="n_rotations"):
        TransporterConfig.from_dict({"n_rotations": 0}, source="profile.json")
    with pytest.raises(ConfigError, match=r"profile\.json: colour"):
        TransporterConfig.from_dict({"colour": 1}, source="profile.json")
    with pytest.raises(ConfigError, match="lr"):
        TransporterTrainConfig(lr=1e-3).replace(lr=-1.0)
    with pytest.raises(ConfigError, match="did you mean 'cpu-small'"):
        profile("cpu-smal")


@given(r=st.integers(0, 71), n=st.sampled_from([1, 4, 24, 36]))
def test_rotation_bins_and_yaws_round_trip(r: int, n: int) -> None:
    yaw = bin_to_yaw(r, n)
    assert -math.pi < yaw <= math.pi
    assert yaw_to_bin(yaw, n) == r % n
    assert yaw_to_bin(yaw + 2 * math.pi, n) == r % n
