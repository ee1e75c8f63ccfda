"""One process: bf16 autocast trains (also on the CPU), and DataLoader workers change no batch, also across a resume."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.backends.action.transporter.model_io import read_tensors
from progport.backends.action.transporter.trainer import Trainer
from progport.errors import ConfigError
from progport.pipeline.training.run import precision_for
from progport.pipeline.training.sample_bank import SampleBank
from progport.testing.ddp import TINY
from progport.testing.synthetic_transporter import SyntheticKitting

CONFIG = TransporterConfig(**TINY)
SCHEDULE = TransporterTrainConfig(iterations=6, batch_size=4, checkpoint_every=3, log_every=1, seed=3, lr=2e-3)


@pytest.fixture(scope="module")
def bank() -> SampleBank:
    return SampleBank(CONFIG, SyntheticKitting(CONFIG)(np.random.default_rng(0), 16))


def _losses(trainer: Trainer) -> list[float]:
    return [row["loss"] for row in trainer.history]


def test_loader_workers_give_the_same_batches_and_resume_exactly(bank: SampleBank, tmp_path: Path) -> None:
    plain = Trainer(CONFIG, SCHEDULE, bank, tmp_path / "a", progress=False)
    plain.run()
    loaded = Trainer(CONFIG, SCHEDULE, bank, tmp_path / "b", progress=False, loader_workers=1)
    loaded.run()
    assert _losses(loaded) == _losses(plain)
    # The loader draws ahead of training: the checkpoint must hold the generator of the last batch used.
    Trainer(
        CONFIG, SCHEDULE.replace(iterations=3), bank, tmp_path / "c", progress=False, loader_workers=1
    ).run()
    resumed = Trainer(CONFIG, SCHEDULE, bank, tmp_path / "c", progress=False, loader_workers=1, resume=True)
    resumed.run()
    assert _losses(resumed) == _losses(plain)


@pytest.mark.parametrize("correlation", ["conv", "fft"])
def test_bf16_autocast_trains_and_keeps_float32_weights(
    bank: SampleBank, tmp_path: Path, correlation: str
) -> None:
    config = CONFIG.replace(correlation=correlation)
    source = SampleBank(config, bank.data)
    reference = Trainer(config, SCHEDULE, source, tmp_path / "fp32", progress=False)
    reference.run()
    half = Trainer(config, SCHEDULE, source, tmp_path / "bf16", progress=False, precision="bf16")
    half.run()
    assert all(np.isfinite(_losses(half)))
    assert _losses(half)[0] == pytest.approx(_losses(reference)[0], rel=0.02)  # bf16: ~3 significant digits
    tensors, _ = read_tensors(tmp_path / "bf16" / "model.safetensors", "model")
    assert {t.dtype for t in tensors.values() if t.is_floating_point()} == {torch.float32}


def test_precision_choices(bank: SampleBank, tmp_path: Path) -> None:
    assert precision_for("auto", "cpu") == "fp32" and precision_for("bf16", "cpu") == "bf16"
    with pytest.raises(ConfigError, match="unknown precision 'fp8'"):
        Trainer(CONFIG, SCHEDULE, bank, tmp_path, progress=False, precision="fp8")
