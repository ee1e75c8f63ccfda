"""The cliport baseline's model: sentence-conditioned shapes, learning, checkpoints, resume, batch checks."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from progport.backends.action.cliport import cliport_model_config, primitive_prototypes
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig, profile
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.model_io import load_model, save_model, summarize
from progport.backends.action.transporter.trainer import Trainer, train
from progport.errors import DataError
from progport.pipeline.config import BackendSection, check_grounding_section
from progport.testing.synthetic_transporter import SyntheticKitting

BASE = TransporterConfig(
    height=48, width=32, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)
TINY = cliport_model_config(BASE).replace(sentence_dim=8)
QUICK = TransporterTrainConfig(iterations=6, batch_size=2, checkpoint_every=3, log_every=2, seed=5)


@dataclass(frozen=True)
class SentenceKitting:
    """Synthetic kitting with uniform maps and a random unit 'sentence' per sample (the trainer's rng)."""

    config: TransporterConfig

    def __call__(self, rng: np.random.Generator, batch_size: int) -> TransporterBatch:
        batch = SyntheticKitting(self.config, distractors=1, use_maps=False)(rng, batch_size)
        text = rng.standard_normal((batch_size, self.config.sentence_dim)).astype(np.float32)
        text /= np.linalg.norm(text, axis=1, keepdims=True)
        return replace(batch, text=torch.from_numpy(text))


def test_the_baseline_is_the_profile_trunk_with_a_sentence_input() -> None:
    base = profile("cpu-small").model
    config = cliport_model_config(base)
    assert config.conditioning == "sentence" and config.text_dim == 384
    assert not config.mask_as_input and not config.pick_sees_goal
    assert not config.place_sees_pick and config.place_gate == "suction"  # CLIPort's place stream
    for same in ("height", "width", "widths", "n_rotations", "crop_size", "blocks_per_level"):
        assert getattr(config, same) == getattr(base, same), same
    assert base.text_dim == 0


@pytest.mark.parametrize("b", [1, 3])
def test_shapes_and_the_sentence_changes_the_output(tmp_path: Path, b: int) -> None:
    source = SentenceKitting(TINY)
    trainer = Trainer(
        TINY, QUICK.replace(iterations=4, augment=False), source, tmp_path / "r", progress=False
    )
    trainer.run()
    model = trainer.model.eval()
    batch = source(np.random.default_rng(1), b)
    with torch.no_grad():
        pick, place = model(batch)
        other_pick, _ = model(replace(batch, text=-batch.text))  # type: ignore[operator]
    assert pick.shape == (b, TINY.height, TINY.width)
    assert place.shape == (b, TINY.n_rotations, TINY.height, TINY.width)
    assert not torch.allclose(pick, other_pick)  # trained FiLM layers read the sentence


def test_batches_must_match_the_conditioning() -> None:
    batch = SentenceKitting(TINY)(np.random.default_rng(0), 2)
    batch.validate(TINY)
    with pytest.raises(DataError, match="'text' is missing"):
        replace(batch, text=None).validate(TINY)
    with pytest.raises(DataError, match="'text' has shape"):
        replace(batch, text=torch.zeros(2, 5)).validate(TINY)
    with pytest.raises(DataError, match="not conditioned on sentences"):
        batch.validate(BASE)


def test_loss_decreases_on_a_tiny_set(tmp_path: Path) -> None:
    config = TransporterTrainConfig(
        iterations=40, batch_size=4, lr=2e-3, log_every=5, checkpoint_every=40, augment=False
    )
    trainer = Trainer(TINY, config, SentenceKitting(TINY), tmp_path / "run", progress=False)
    trainer.run()
    losses = [row["loss"] for row in trainer.history]
    assert np.mean(losses[-2:]) < 0.75 * np.mean(losses[:2])


def test_checkpoint_round_trip_keeps_the_conditioning(tmp_path: Path) -> None:
    model = build_model(TINY).eval()
    with torch.no_grad():
        for parameter in model.parameters():  # FiLM starts at zero: make the sentence matter
            parameter.normal_(0.0, 0.1)
    prototypes = {"kits": {"primitive": "pick_place", "embedding": [1.0] + [0.0] * 7}}
    save_model(tmp_path / "m.safetensors", model, {"primitive_prototypes": prototypes})
    loaded, meta = load_model(tmp_path / "m.safetensors")
    assert loaded.config == TINY and meta["primitive_prototypes"] == prototypes
    batch = SentenceKitting(TINY)(np.random.default_rng(3), 2)
    with torch.no_grad():
        for a, b in zip(model(batch), loaded(batch), strict=True):
            assert torch.equal(a, b)
    assert summarize(loaded).parameters > 0  # `progport model info` on a cliport run


def test_resume_equals_uninterrupted(tmp_path: Path) -> None:
    source = SentenceKitting(TINY)
    train(TINY, QUICK, source, tmp_path / "straight", progress=False)
    train(TINY, QUICK.replace(iterations=4), source, tmp_path / "split", progress=False)
    result = train(TINY, QUICK, source, tmp_path / "split", resume=True, progress=False)
    assert result.iterations == 6
    straight = load_file(str(tmp_path / "straight" / "model.safetensors"))
    split = load_file(str(tmp_path / "split" / "model.safetensors"))
    assert straight.keys() == split.keys()
    for name in straight:
        assert torch.equal(straight[name], split[name]), name


def test_primitive_prototypes_are_unit_means_per_training_task() -> None:
    texts = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 3.0], [1.0, 1.0]], dtype=np.float32)
    table = primitive_prototypes(
        texts, ["push", "pick_place", "pick_place", "pick_place"], ["piles", "bowls", "bowls", "kits"]
    )
    assert table["piles"] == {"primitive": "push", "embedding": [1.0, 0.0]}
    assert table["bowls"] == {"primitive": "pick_place", "embedding": [0.0, 1.0]}
    assert table["kits"]["embedding"] == pytest.approx([0.707107, 0.707107])
    with pytest.raises(DataError, match="mixes primitives"):
        primitive_prototypes(texts[:2], ["push", "pick_place"], ["piles", "piles"])


def test_grounding_sections_follow_the_action() -> None:
    from progport.errors import ConfigError

    check_grounding_section("cliport", None)
    with pytest.raises(ConfigError, match="cliport"):
        check_grounding_section("cliport", BackendSection(name="gt"))
    with pytest.raises(ConfigError, match="grounding"):
        check_grounding_section("transporter", None)
