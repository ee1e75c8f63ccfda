"""``clip pretrain --resume`` checks the run before the corpus is read (issue 31). Before: other settings
were refused only after the whole corpus was in memory, as "saved with a different settings" (which
one, and what it was, unsaid); and ``--iters`` below the iterations done trained nothing and reported
the larger count as the run's iterations."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest
import torch
from cli_checks import refused

from progport.backends import sealed
from progport.backends.grounding.maskclip.pretraining.trainer import FORMAT, STATE_FILE
from progport.pipeline.clip.corpus_format import CorpusItem, shard_paths
from progport.pipeline.clip.pretrain import CONFIG_FILE, ClipPretrainRunConfig

CorpusMaker = Callable[..., list[list[CorpusItem]]]  # the fixture hand_corpus of tests/pipeline/conftest.py
SETTINGS = {"preset": "vit-tiny", "iterations": 5, "batch_size": 2, "learning_rate": 0.001}


@pytest.fixture
def run(tmp_path: Path, hand_corpus: CorpusMaker) -> Path:
    """A run folder that has done 3 of 5 iterations on a corpus whose first shard no longer reads: a
    resume that gets as far as reading the corpus says so, so a refusal before it comes before it."""
    corpus, out = tmp_path / "corpus", tmp_path / "run"
    hand_corpus(corpus, shards=3, per_shard=2)
    npz = shard_paths(corpus, 0)[0]
    npz.write_bytes(npz.read_bytes()[:-1] + b"?")
    out.mkdir()
    config = ClipPretrainRunConfig(corpus=corpus, out=out, settings=SETTINGS)
    (out / CONFIG_FILE).write_text(config.model_dump_json(indent=2) + "\n")
    sealed.write_tensors(out / STATE_FILE, {"model.w": torch.zeros(1)}, FORMAT, "training-state",
                         {"run": {"settings": config.settings.model_dump(mode="json")}, "iteration": 3})  # fmt: skip
    return out


def _resume(run: Path, *extra: str) -> list[str]:
    return ["clip", "pretrain", "--corpus", str(run.parent / "corpus"), "--out", str(run), "--model", "vit-tiny",
            "--batch", "2", "--lr", "0.001", "--iters", "5", "--threads", "1", "--resume", *extra]  # fmt: skip


def test_a_resume_with_other_settings_names_each_with_both_values_before_the_corpus_is_read(
    run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    saved = (run / CONFIG_FILE).read_bytes()
    line = refused(capsys, _resume(run, "--lr", "0.002"))
    assert (
        line == f"error: --resume: {run} was trained with --lr 0.001 (not 0.002); start a new --out instead"
    )
    line = refused(capsys, _resume(run, "--batch", "4", "--seed", "3", "--holdout", "2"))
    assert line == (f"error: --resume: {run} was trained with --holdout 1 (not 2) and --batch 2 (not 4) and "
                    "--seed 0 (not 3); start a new --out instead")  # fmt: skip
    assert (run / CONFIG_FILE).read_bytes() == saved
    # the same settings pass the check and go on to read the corpus (its damaged shard stops them there)
    refused(capsys, _resume(run), "does not match its checksum")


def test_a_resume_with_fewer_iters_than_the_run_has_done_is_refused_before_the_corpus_is_read(
    run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    line = refused(capsys, _resume(run, "--iters", "2"))
    assert (
        line == f"error: --resume: {run} has done 3 iterations, more than --iters 2 (give --iters 3 or more)"
    )
    refused(capsys, _resume(run, "--iters", "3"), "does not match its checksum")  # as many: finishes at once


def test_a_resume_of_a_run_whose_config_is_not_json_is_one_line(
    run: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    (run / CONFIG_FILE).write_text("{not json")
    refused(capsys, _resume(run), f"{run / CONFIG_FILE}: not a readable run configuration")
