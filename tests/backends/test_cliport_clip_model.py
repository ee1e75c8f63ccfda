"""cliport-clip: CLIP sentence embeddings and relevance maps on a tiny random open_clip model, the model
they feed, learning, checkpoints (CLIP identity included) and the refusals."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from progport.backends.action.base import ActionRequest, create_action
from progport.backends.action.cliport import ENCODER_KEY, PROTOTYPES_KEY, cliport_model_config
from progport.backends.action.cliport_clip import (
    CLIP_CONFIG_KEY,
    ClipTowers,
    cliport_clip_model_config,
)
from progport.backends.action.transporter.backend import checkpoint_action
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig, profile
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.model_io import load_model, save_model
from progport.backends.action.transporter.preprocess import map_input
from progport.backends.action.transporter.trainer import Trainer
from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.core import workspace
from progport.core.records import Action, Observation, PrimitiveName, Privileged, SE2Pose
from progport.errors import ConfigError, DataError
from progport.pipeline.training.run import TrainRunConfig
from progport.pipeline.training.sample_bank import RecordedStep, SampleBank, build_sentence_bank
from progport.testing.synthetic_transporter import SyntheticKitting
from progport.testing.tiny_clip import tiny_architecture, tiny_clip

BASE = TransporterConfig(
    height=48, width=32, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)
SENTENCES = ("pack the red block in the brown box", "push the pile of blue blocks into the green zone")
PRIMITIVES: tuple[PrimitiveName, ...] = ("pick_place", "push")  # of SENTENCES
FULL = (workspace.HEIGHT, workspace.WIDTH)


@pytest.fixture(scope="module")
def clip_files(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two tiny random CLIPs of one architecture (self-describing safetensors files)."""
    folder = tmp_path_factory.mktemp("clip")
    paths = folder / "tiny0.safetensors", folder / "tiny1.safetensors"
    for seed, path in enumerate(paths):
        save_clip_checkpoint(tiny_clip("vit", seed=seed), path, tiny_architecture("vit"))
    return paths


@pytest.fixture(scope="module")
def towers(clip_files: tuple[Path, Path]) -> ClipTowers:
    return ClipTowers.load(MaskCLIPConfig(checkpoint=clip_files[0]))


@pytest.fixture(scope="module")
def tiny(towers: ClipTowers) -> TransporterConfig:
    return cliport_clip_model_config(BASE, towers.dim)


def rgbs(n: int, seed: int = 0) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (*FULL, 3), dtype=np.uint8) for _ in range(n)]


def clip_batch(config: TransporterConfig, towers: ClipTowers, n: int, seed: int) -> TransporterBatch:
    """Synthetic kitting scenes with CLIP sentence embeddings and their relevance maps as both maps."""
    rng = np.random.default_rng(seed)
    batch = SyntheticKitting(config, distractors=1, use_maps=False)(rng, n)
    text = towers.encode([SENTENCES[i % 2] for i in range(n)])
    maps = map_input(towers.relevance(rgbs(n, seed), text), config)
    return replace(batch, pick_map=maps, place_map=maps.clone(), text=torch.from_numpy(text))


def test_the_variant_is_cliports_trunk_with_clip_inputs() -> None:
    base = profile("cpu-small").model
    config = cliport_clip_model_config(base, 512)
    assert config.conditioning == "clip-sentence" and config.text_dim == 512
    assert config.mask_as_input and config.fuse_query and not config.pick_sees_goal
    assert not config.place_sees_pick and config.place_gate == "suction"
    assert config.push_reach == base.push_reach > 0
    minilm = cliport_model_config(base)
    for same in ("height", "width", "widths", "n_rotations", "crop_size", "blocks_per_level", "correlation"):
        assert getattr(config, same) == getattr(minilm, same), same


def test_sentences_and_relevance_maps(towers: ClipTowers) -> None:
    text = towers.encode([*SENTENCES, SENTENCES[0]])
    assert text.shape == (3, towers.dim) == (3, 32) and text.dtype == np.float32
    assert np.allclose(np.linalg.norm(text, axis=1), 1.0, atol=1e-5)
    assert np.array_equal(text[0], text[2]) and not np.allclose(text[0], text[1])
    images = rgbs(2)
    maps = towers.relevance([images[0], images[0]], text[:2])
    assert maps.shape == (2, *FULL) and maps.dtype == np.float32
    assert maps.min() >= 0.0 and maps.max() <= 1.0 and maps[0].std() > 0
    assert not np.allclose(maps[0], maps[1])  # the sentence changes the map
    # A concept's prompt-ensembled embedding as the query gives exactly MaskCLIP's mask of it.
    concept = towers.grounder.text_embeddings(["red block"])
    via_query = towers.grounder.query_maps(images[:1], concept)
    assert np.allclose(via_query, towers.grounder.ground_batch(images[:1], "red block"), atol=1e-6)


@pytest.mark.parametrize("b", [1, 3])
def test_shapes_and_the_relevance_map_is_read(towers: ClipTowers, tiny: TransporterConfig, b: int) -> None:
    model = build_model(tiny).eval()
    batch = clip_batch(tiny, towers, b, seed=b).validate(tiny)
    assert batch.pick_map.shape == (b, 1, tiny.height, tiny.width) and batch.text.shape == (b, 32)  # type: ignore[union-attr]
    flat = replace(
        batch, pick_map=torch.ones_like(batch.pick_map), place_map=torch.ones_like(batch.place_map)
    )
    with torch.no_grad():
        pick, place = model(batch)
        flat_pick, flat_place = model(flat)
    assert pick.shape == (b, tiny.height, tiny.width)
    assert place.shape == (b, tiny.n_rotations, tiny.height, tiny.width)
    assert not torch.allclose(pick, flat_pick) and not torch.allclose(place, flat_place)


def test_loss_decreases_on_a_tiny_set(towers: ClipTowers, tiny: TransporterConfig, tmp_path: Path) -> None:
    bank = SampleBank(tiny, clip_batch(tiny, towers, 8, seed=0))
    config = TransporterTrainConfig(
        iterations=40, batch_size=4, lr=2e-3, log_every=5, checkpoint_every=40, augment=False
    )
    trainer = Trainer(tiny, config, bank, tmp_path / "run", progress=False)
    trainer.run()
    losses = [row["loss"] for row in trainer.history]
    assert np.mean(losses[-2:]) < 0.75 * np.mean(losses[:2])


def test_the_sample_bank_holds_relevance_maps_and_dilates_push_starts(
    towers: ClipTowers, tiny: TransporterConfig
) -> None:
    images = rgbs(2, seed=7)
    here, nothing = SE2Pose(0.5, 0.0), Privileged(np.zeros(FULL, np.int32))  # the bank never reads it
    steps = [
        RecordedStep(Observation(rgb, np.zeros(FULL, np.float32), text), nothing, Action(here, here, kind))
        for rgb, text, kind in zip(images, SENTENCES, PRIMITIVES, strict=True)
    ]
    embeddings = dict(zip(SENTENCES, towers.encode(list(SENTENCES)), strict=True))
    bank = build_sentence_bank(steps, tiny, embeddings, towers.relevance)
    expected = map_input(towers.relevance(images, np.stack([embeddings[s] for s in SENTENCES])), tiny)
    data = bank.data
    assert torch.allclose(data.place_map.float(), expected, atol=1e-3)
    assert torch.equal(data.pick_map[0], data.place_map[0])  # pick-and-place: the map itself
    assert (data.pick_map[1] >= data.place_map[1]).all() and not torch.equal(
        data.pick_map[1], data.place_map[1]
    )
    assert torch.allclose(data.text, torch.from_numpy(np.stack([embeddings[s] for s in SENTENCES])))  # type: ignore[arg-type]


def save_run(path: Path, config: TransporterConfig, towers: ClipTowers) -> None:
    model = build_model(config).eval()
    with torch.no_grad():
        for parameter in model.parameters():  # FiLM starts at zero: make the sentence matter
            parameter.normal_(0.0, 0.1)
    pick_place = towers.encode([SENTENCES[0]])[0].round(6).tolist()
    metadata = {
        ENCODER_KEY: towers.identity,
        CLIP_CONFIG_KEY: towers.recorded_config(),
        PROTOTYPES_KEY: {"kits": {"primitive": "pick_place", "embedding": pick_place}},
    }
    save_model(path, model, metadata)


def test_checkpoint_round_trip_and_acting(
    towers: ClipTowers, tiny: TransporterConfig, clip_files: tuple[Path, Path], tmp_path: Path
) -> None:
    path = tmp_path / "m.safetensors"
    save_run(path, tiny, towers)
    loaded, meta = load_model(path)
    assert loaded.config == tiny and meta[ENCODER_KEY] == towers.identity
    assert (
        meta[ENCODER_KEY]["weights_sha256"] == towers.identity["weights_sha256"]
        and len(towers.identity["weights_sha256"]) == 64
    )
    assert meta[CLIP_CONFIG_KEY]["templates"] == "maskclip85" and checkpoint_action(path) == "cliport-clip"
    action = create_action("cliport-clip", {"checkpoint": path, "clip_checkpoint": clip_files[0]})
    obs = Observation(rgbs(1, seed=3)[0], np.zeros(FULL, np.float32), SENTENCES[0])
    result = action.act(ActionRequest.sentence_only(obs))
    assert result.pick_scores.shape == FULL and result.action.primitive == "pick_place"
    reworded = action.act(ActionRequest.sentence_only(replace(obs, instruction=SENTENCES[1])))
    assert not np.array_equal(reworded.pick_scores, result.pick_scores)


def test_other_weights_and_other_backends_are_refused(
    towers: ClipTowers, tiny: TransporterConfig, clip_files: tuple[Path, Path], tmp_path: Path
) -> None:
    path = tmp_path / "m.safetensors"
    save_run(path, tiny, towers)
    with pytest.raises(DataError, match=r"trained with CLIP weights sha256 .* give the CLIP checkpoint"):
        create_action("cliport-clip", {"checkpoint": path, "clip_checkpoint": clip_files[1]})
    with pytest.raises(ConfigError, match="use --action cliport-clip, not --action cliport"):
        create_action("cliport", {"checkpoint": path})
    with pytest.raises(ConfigError, match="needs CLIP weights"):
        ClipTowers.load(MaskCLIPConfig(), environ={})
    minilm = tmp_path / "minilm.safetensors"
    save_model(minilm, build_model(cliport_model_config(BASE)), {})
    with pytest.raises(ConfigError, match="use --action cliport, not --action cliport-clip"):
        create_action("cliport-clip", {"checkpoint": minilm, "clip_checkpoint": clip_files[0]})
    bare = tmp_path / "bare.safetensors"
    save_model(bare, build_model(tiny), {ENCODER_KEY: towers.identity})
    with pytest.raises(DataError, match="not a cliport-clip checkpoint"):
        create_action("cliport-clip", {"checkpoint": bare, "clip_checkpoint": clip_files[0]})


def test_run_configs_give_clip_towers_to_cliport_clip_only(clip_files: tuple[Path, Path]) -> None:
    common = {"tasks": ("packing-shapes",), "out": Path("r"), "grounding": None}
    config = TrainRunConfig.build(**common, action="cliport-clip", clip={"checkpoint": str(clip_files[0])})
    assert config.clip_config("cpu").checkpoint == clip_files[0]
    with pytest.raises(ConfigError, match="apply to --action cliport-clip"):
        TrainRunConfig.build(**common, action="cliport", clip={})
    with pytest.raises(ConfigError, match="templates"):
        TrainRunConfig.build(**common, action="cliport-clip", clip={"templates": "nonsense"})
