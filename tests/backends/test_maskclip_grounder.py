"""MaskCLIPGrounder and the ``maskclip`` backend on tiny random CLIPs: shapes, ranges, caches, prompts, algebra."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np
import open_clip
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from safetensors.torch import save_file

from progport.backends.grounding import GROUNDING, create_grounding
from progport.backends.grounding.maskclip.backend import MaskCLIPGrounding  # importing registers "maskclip"
from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, MaskCLIPConfig
from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder
from progport.backends.grounding.maskclip.normalise import NORMALISERS
from progport.backends.grounding.maskclip.preprocess import to_clip_input, to_heightmap
from progport.backends.grounding.maskclip.prompts import TEMPLATE_SETS, prompt_ensemble
from progport.core import workspace as ws
from progport.core.records import Observation
from progport.errors import ConfigError, DataError
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

HEIGHTMAP = (ws.HEIGHT, ws.WIDTH)


def heightmap_rgb(seed: int) -> np.ndarray:
    """A random colour heightmap with a few flat-coloured blocks on a grey table."""
    rng = np.random.default_rng(seed)
    rgb = np.full((*HEIGHTMAP, 3), 90, np.uint8)
    for _ in range(4):
        u, v = rng.integers(0, ws.HEIGHT - 30), rng.integers(0, ws.WIDTH - 30)
        rgb[u : u + 25, v : v + 25] = rng.integers(0, 256, 3, dtype=np.uint8)
    return rgb


def grounder(kind: str = "vit", **options: Any) -> MaskCLIPGrounder:
    config = MaskCLIPConfig(architecture=tiny_architecture(kind), templates="simple", **options)
    model = tiny_clip(kind, seed=0)
    return MaskCLIPGrounder(model, open_clip.get_tokenizer("ViT-B-16-quickgelu"), config)


def text_tower(g: MaskCLIPGrounder) -> torch.nn.Module:
    """The token embedding runs once per text-encoder call: a count of text forwards."""
    model: Any = g.model
    return model.token_embedding


class ForwardCounter:
    """Counts real forward passes of a module through a forward hook."""

    def __init__(self, module: torch.nn.Module) -> None:
        self.calls = 0
        module.register_forward_hook(self.hook)

    def hook(self, *_: object) -> None:
        self.calls += 1


@pytest.mark.parametrize("kind", ["vit", "resnet"])
@pytest.mark.parametrize("normalisation", ["softmax", "minmax"])
def test_output_shape_dtype_and_range(kind: str, normalisation: str) -> None:
    g = grounder(kind, normalisation=normalisation)
    mask = g.ground(heightmap_rgb(0), "blue")
    assert mask.shape == HEIGHTMAP and mask.dtype == np.float32
    assert mask.min() >= 0.0 and mask.max() <= 1.0 and np.isfinite(mask).all()
    assert mask.std() > 0  # a real map, not a constant
    if normalisation == "minmax":
        assert mask.min() == pytest.approx(0.0, abs=1e-6) and mask.max() == pytest.approx(1.0, abs=1e-6)


def test_softmax_is_probability_against_backgrounds() -> None:
    g = grounder(backgrounds=("table", "background"))
    rgb = heightmap_rgb(1)
    scores = to_heightmap(g.cosine([rgb], g.contrast_set("blue")), HEIGHTMAP)
    probabilities = (scores * g.logit_scale).softmax(dim=1)
    assert torch.allclose(torch.from_numpy(g.ground(rgb, "blue")), probabilities[0, 0], atol=1e-6)
    assert g.contrast_set("table") == ["table", "background"]  # a concept is never its own background
    assert g.logit_scale == pytest.approx(1 / 0.07, rel=1e-5)  # the tiny model's learned scale
    assert grounder(temperature=0.5).logit_scale == 2.0


def test_image_and_text_caches_skip_recomputation() -> None:
    g = grounder()
    images, texts = ForwardCounter(g.encoder), ForwardCounter(text_tower(g))
    first, second = heightmap_rgb(2), heightmap_rgb(3)
    mask = g.ground(first, "blue")
    assert (images.calls, texts.calls) == (1, 1)  # concept and backgrounds in one text batch
    assert np.array_equal(g.ground(first.copy(), "blue"), mask)
    assert (images.calls, texts.calls) == (1, 1)
    g.ground(first, "red")
    assert (images.calls, texts.calls) == (1, 2)
    g.ground(second, "red")
    assert (images.calls, texts.calls) == (2, 2)
    g.clear_caches()
    g.ground(second, "red")
    assert (images.calls, texts.calls) == (3, 3)


def test_cache_capacity_evicts_least_recent() -> None:
    g = grounder(image_cache_size=1, text_cache_size=0)
    images, texts = ForwardCounter(g.encoder), ForwardCounter(text_tower(g))
    a, b = heightmap_rgb(4), heightmap_rgb(5)
    for rgb in (a, a, b, a):
        g.ground(rgb, "blue")
    assert images.calls == 3 and texts.calls == 4


def test_batch_equals_single_and_duplicates_share_one_forward() -> None:
    g = grounder("resnet")
    counter = ForwardCounter(g.encoder)
    a, b = heightmap_rgb(6), heightmap_rgb(7)
    batch = g.ground_batch([a, b, a], "hexagon")
    assert counter.calls == 1 and batch.shape == (3, *HEIGHTMAP)
    fresh = grounder("resnet")
    assert np.allclose(batch[0], fresh.ground(a, "hexagon"), atol=1e-5)
    assert np.allclose(batch[1], fresh.ground(b, "hexagon"), atol=1e-5)
    assert np.array_equal(batch[0], batch[2])


def test_heightmap_is_transposed_for_clip_and_back() -> None:
    rgb = np.zeros((*HEIGHTMAP, 3), np.uint8)
    rgb[10, 20] = (255, 0, 0)
    image = to_clip_input([rgb], (160, 320), mean=(0.0, 0.0, 0.0), std=(1.0, 1.0, 1.0))
    assert image.shape == (1, 3, 160, 320)
    assert image[0, 0, 20, 10] == 1.0 and image[0, 0].sum() == 1.0
    grid = torch.arange(200.0).reshape(1, 1, 10, 20)
    assert torch.equal(to_heightmap(grid, (20, 10))[0, 0], grid[0, 0].T)
    assert to_heightmap(grid, HEIGHTMAP).shape == (1, 1, *HEIGHTMAP)


def test_larger_clip_input_gives_a_finer_grid() -> None:
    g = grounder(image_size=(320, 640))
    assert g.image_features([heightmap_rgb(8)]).shape == (1, 32, 20, 40)
    assert g.ground(heightmap_rgb(8), "bowl").shape == HEIGHTMAP
    with pytest.raises(ConfigError, match="multiple of 32"):
        grounder("resnet", image_size=(160, 336))


def test_bad_inputs_are_clear_errors() -> None:
    g = grounder()
    with pytest.raises(DataError, match=r"\(H, W, 3\) uint8"):
        g.ground(np.zeros((*HEIGHTMAP, 3), np.float32), "blue")
    with pytest.raises(DataError, match="one shape"):
        g.ground_batch([heightmap_rgb(0), heightmap_rgb(0)[:160]], "blue")
    with pytest.raises(ConfigError, match="empty concept"):
        g.ground(heightmap_rgb(0), " _ ")


def test_prompt_ensemble_matches_open_clip_zero_shot_builder() -> None:
    model = tiny_clip("vit", seed=1)
    tokenizer = open_clip.get_tokenizer("ViT-B-16-quickgelu")
    templates = TEMPLATE_SETS.get("maskclip85")
    ours = prompt_ensemble(model.encode_text, tokenizer, ["blue", "letter_r"], templates)
    reference = open_clip.build_zero_shot_classifier(model, tokenizer, ["blue", "letter r"], templates).T
    assert ours.shape == (2, 32) and torch.allclose(ours, reference, atol=1e-5)
    assert torch.allclose(ours.norm(dim=1), torch.ones(2), atol=1e-6)


def test_template_sets() -> None:
    openai = TEMPLATE_SETS.get("openai80")
    assert openai == tuple(t("{}") for t in open_clip.OPENAI_IMAGENET_TEMPLATES)
    maskclip = TEMPLATE_SETS.get("maskclip85")
    assert len(maskclip) == len(set(maskclip)) == 85 and maskclip[:80] == openai
    assert all(t.count("{}") == 1 for t in maskclip)


masks = arrays(np.float32, (4, 6), elements=st.floats(0.0, 1.0, width=32))


@settings(max_examples=60, deadline=None)
@given(masks, masks, masks)
def test_mask_algebra_on_arbitrary_masks(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
    """Check 9: min/max are commutative, associative, idempotent; min <= each mask <= max."""
    check_lattice(a, b, c)


def test_mask_algebra_on_grounded_maps() -> None:
    g = grounder()
    rgb = heightmap_rgb(9)
    a, b, c = (g.ground(rgb, concept) for concept in ("blue", "hexagon", "box"))
    check_lattice(a, b, c)
    assert np.minimum(a, b).min() >= 0.0 and np.maximum(a, b).max() <= 1.0


def check_lattice(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> None:
    lo, hi = np.minimum, np.maximum
    assert np.array_equal(lo(a, b), lo(b, a)) and np.array_equal(hi(a, b), hi(b, a))
    assert np.array_equal(lo(lo(a, b), c), lo(a, lo(b, c))) and np.array_equal(
        hi(hi(a, b), c), hi(a, hi(b, c))
    )
    assert np.array_equal(lo(a, a), a) and np.array_equal(hi(a, a), a)
    assert (lo(a, b) <= a).all() and (lo(a, b) <= b).all() and (a <= hi(a, b)).all() and (b <= hi(a, b)).all()


@settings(max_examples=40, deadline=None)
@given(arrays(np.float32, (1, 3, 4, 5), elements=st.floats(-1.0, 1.0, width=32)), st.floats(1.0, 100.0))
def test_normalisers_stay_in_unit_interval(scores: np.ndarray, scale: float) -> None:
    tensor = torch.from_numpy(scores)
    for name in NORMALISERS.names():
        out = NORMALISERS.get(name)(tensor, scale)
        assert out.shape == (1, 4, 5) and (out >= 0).all() and (out <= 1).all()
    softmax = NORMALISERS.get("softmax")(tensor, scale)
    concept_wins = tensor[:, 0] >= tensor[:, 1:].amax(dim=1)
    assert ((softmax >= 1 / 3 - 1e-6) | ~concept_wins).all()  # the best-scoring class gets at least 1/3


def test_backend_from_registry_on_an_observation(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "tiny.safetensors"
    save_file(tiny_clip("vit", seed=0).state_dict(), str(path))
    rgb = heightmap_rgb(10)
    obs = Observation(
        rgb=rgb,
        height=np.zeros(HEIGHTMAP, np.float32),
        instruction="pack the blue hexagon in the brown box",
    )
    backend_class = GROUNDING.get("maskclip")
    assert issubclass(backend_class, MaskCLIPGrounding)
    backend = create_grounding(
        "maskclip", {"architecture": tiny_architecture("vit"), "clip_checkpoint": path, "templates": "simple"}
    )
    assert isinstance(backend, MaskCLIPGrounding)
    mask = backend.ground(obs, "hexagon")
    assert mask.shape == HEIGHTMAP and mask.dtype == np.float32 and 0 <= mask.min() <= mask.max() <= 1
    assert np.allclose(mask, grounder().ground(rgb, "hexagon"), atol=1e-6)  # same weights, same map
    monkeypatch.setenv(CHECKPOINT_ENV, str(path))
    config = MaskCLIPConfig(architecture=tiny_architecture("vit"), templates="simple")
    assert np.array_equal(create_grounding("maskclip", config).ground(obs, "hexagon"), mask)  # type: ignore[arg-type, call-arg]


def test_backend_without_weights_uses_the_builtin_stand_in_with_a_notice(
    monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture
) -> None:
    monkeypatch.delenv(CHECKPOINT_ENV, raising=False)
    with caplog.at_level(logging.WARNING):
        backend = create_grounding("maskclip", {"device": "cpu"})  # what the CLI passes without weights
    assert isinstance(backend, MaskCLIPGrounding)
    assert "using the builtin stand-in" in caplog.text
    with pytest.raises(ConfigError, match=r"grounding backend 'maskclip'.*unknown option 'colour'"):
        create_grounding("maskclip", {"colour": "blue"})
