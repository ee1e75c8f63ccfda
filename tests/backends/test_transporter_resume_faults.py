"""Resume after damage: a torn last metrics.csv line is repaired, SIGTERM checkpoints like Ctrl-C."""

from __future__ import annotations

import csv
import shutil
import signal
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.backends.action.transporter.metrics import read_metrics
from progport.backends.action.transporter.model_io import load_model
from progport.backends.action.transporter.trainer import train
from progport.errors import DataError
from progport.signals import Terminated
from progport.testing.synthetic_transporter import SignallingSource, SyntheticKitting

TINY = TransporterConfig(
    height=48, width=32, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)
QUICK = TransporterTrainConfig(iterations=6, batch_size=2, checkpoint_every=3, log_every=2, seed=11)


def _rows(run: Path) -> list[dict[str, str]]:
    with (run / "metrics.csv").open(newline="") as handle:
        return [{k: v for k, v in row.items() if k != "elapsed_s"} for row in csv.DictReader(handle)]


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A straight 6-iteration run and a run stopped after 4 (checkpoint at 4, metrics rows 2 and 4)."""
    root = tmp_path_factory.mktemp("runs")
    train(TINY, QUICK, SyntheticKitting(TINY, distractors=1), root / "straight", progress=False)
    train(
        TINY,
        QUICK.replace(iterations=4),
        SyntheticKitting(TINY, distractors=1),
        root / "four",
        progress=False,
    )
    return root / "straight", root / "four"


def _resume(run: Path) -> None:
    train(TINY, QUICK, SyntheticKitting(TINY, distractors=1), run, resume=True, progress=False)


def test_a_torn_last_line_is_dropped_and_the_file_repaired(runs: tuple[Path, Path], tmp_path: Path) -> None:
    """As a crash while appending row 6 leaves it: part of the line, no newline."""
    straight, four = runs
    run = tmp_path / "run"
    shutil.copytree(four, run)
    metrics = run / "metrics.csv"
    assert metrics.read_text().endswith("\n")  # rows are whole lines
    with metrics.open("a") as handle:
        handle.write("6,7.1132")
    assert [row["iteration"] for row in read_metrics(metrics)] == [2.0, 4.0]
    _resume(run)
    assert _rows(run) == _rows(straight)
    text = metrics.read_text()
    assert text.endswith("\n") and text.count("\n") == 4  # header and rows 2, 4, 6


def test_a_torn_row_inside_the_checkpoint_leaves_a_gap_not_a_crash(
    runs: tuple[Path, Path], tmp_path: Path
) -> None:
    """Only external damage can tear a row the checkpoint covers (rows are fsynced before it)."""
    _, four = runs
    run = tmp_path / "run"
    shutil.copytree(four, run)
    metrics = run / "metrics.csv"
    metrics.write_bytes(metrics.read_bytes()[:-3])  # inside row 4's last number: it must not be kept
    _resume(run)
    assert [row["iteration"] for row in _rows(run)] == ["2", "6"]


def test_other_damage_is_one_clear_line(runs: tuple[Path, Path], tmp_path: Path) -> None:
    _, four = runs
    run = tmp_path / "run"
    shutil.copytree(four, run)
    metrics = run / "metrics.csv"
    lines = metrics.read_text().splitlines(keepends=True)
    metrics.write_text(lines[0] + "2,abc,1,1,1,1\n" + "".join(lines[2:]))
    with pytest.raises(DataError, match=r"metrics\.csv:2: malformed metrics row '2,abc,1,1,1,1'") as err:
        _resume(run)
    assert str(metrics) in str(err.value)
    metrics.write_text("iteration,loss\n")
    with pytest.raises(DataError, match=r"metrics\.csv:1: not a metrics header"):
        _resume(run)
    metrics.write_bytes(b"\xff\n")
    with pytest.raises(DataError, match="unreadable metrics file"):
        _resume(run)


def test_sigterm_checkpoints_the_finished_iteration_and_resume_continues_exactly(
    runs: tuple[Path, Path], tmp_path: Path
) -> None:
    straight, _ = runs
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Terminated):
        train(
            TINY,
            QUICK,
            SignallingSource(TINY, at=2, signum=signal.SIGTERM),
            tmp_path / "split",
            progress=False,
        )
    assert signal.getsignal(signal.SIGTERM) == before
    _, meta = load_model(tmp_path / "split")
    assert meta["iteration"] == 2
    _resume(tmp_path / "split")
    a, b = load_file(straight / "model.safetensors"), load_file(tmp_path / "split" / "model.safetensors")
    assert a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)
    assert _rows(tmp_path / "split") == _rows(straight)
