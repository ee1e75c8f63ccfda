"""A finished run whose ``model.safetensors`` write never happened (kill or full disk between the
checkpoint's two writes) gets its model back from the checkpoint on ``--resume`` (issue 27, item 1)."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.backends.action.transporter.model_io import MODEL_FILE, load_model
from progport.backends.action.transporter.train_state import STATE_FILE
from progport.backends.action.transporter.trainer import train
from progport.testing.synthetic_transporter import SyntheticKitting

TINY = TransporterConfig(
    height=48, width=32, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)
QUICK = TransporterTrainConfig(iterations=4, batch_size=2, checkpoint_every=2, log_every=2, seed=3)


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A finished 4-iteration run, and the model file it had after 2 iterations."""
    root = tmp_path_factory.mktemp("recovery")
    train(
        TINY, QUICK.replace(iterations=2), SyntheticKitting(TINY, distractors=1), root / "two", progress=False
    )
    train(TINY, QUICK, SyntheticKitting(TINY, distractors=1), root / "four", progress=False)
    return root / "four", root / "two" / MODEL_FILE


def _resume(run: Path) -> Path:
    result = train(TINY, QUICK, SyntheticKitting(TINY, distractors=1), run, resume=True, progress=False)
    return result.model_path


def _same_weights(a: Path, b: Path) -> bool:
    first, _ = load_model(a)
    second, _ = load_model(b)
    return all(
        torch.equal(x, y)
        for x, y in zip(first.state_dict().values(), second.state_dict().values(), strict=True)
    )


def test_a_missing_model_is_written_from_the_final_checkpoint(
    runs: tuple[Path, Path], tmp_path: Path
) -> None:
    finished, _ = runs
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    (run / MODEL_FILE).unlink()
    path = _resume(run)
    assert path == run / MODEL_FILE and path.is_file()
    _, metadata = load_model(path)
    assert metadata["iteration"] == 4
    assert _same_weights(path, finished / MODEL_FILE)
    assert (run / STATE_FILE).read_bytes() == (finished / STATE_FILE).read_bytes()  # the state untouched


def test_a_stale_model_from_an_earlier_checkpoint_is_rewritten(
    runs: tuple[Path, Path], tmp_path: Path
) -> None:
    """The kill came after the last state write: the model on disk is the previous checkpoint's."""
    finished, two = runs
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    shutil.copyfile(two, run / MODEL_FILE)
    assert load_model(run / MODEL_FILE)[1]["iteration"] == 2
    path = _resume(run)
    assert load_model(path)[1]["iteration"] == 4
    assert _same_weights(path, finished / MODEL_FILE)


def test_a_current_model_is_left_as_it_is(runs: tuple[Path, Path], tmp_path: Path) -> None:
    finished, _ = runs
    run = tmp_path / "run"
    shutil.copytree(finished, run)
    before = (run / MODEL_FILE).stat().st_mtime_ns
    _resume(run)
    assert (run / MODEL_FILE).stat().st_mtime_ns == before
