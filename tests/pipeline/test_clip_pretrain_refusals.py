"""``clip pretrain`` refuses a wrong ``--out`` or ``--device`` before reading the corpus, and a refused
resume leaves the run as it was (issue 27, round 3, part B). Before: ``--out`` set to the corpus folder
trained into it, a grounding run's folder was said to hold "a clip pretraining run", ``--device tpu``
was refused only after the corpus was read (leaving ``--out`` with a clip-config.json), and a resume
refused for other settings had already rewritten the run's clip-config.json with them."""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from progport.backends import sealed
from progport.pipeline.clip.corpus_format import CorpusItem

CorpusMaker = Callable[..., list[list[CorpusItem]]]  # the fixture hand_corpus of tests/pipeline/conftest.py


def cli(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", "clip", *args],
        capture_output=True, text=True, timeout=300, check=False, cwd=cwd,
    )  # fmt: skip


def _one_line(done: subprocess.CompletedProcess[str], text: str) -> None:
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [f"error: {text}"], done.stderr


@pytest.mark.slow  # five CLI starts (torch, open_clip imports): about 20 s
def test_a_corpus_folder_another_runs_folder_or_a_bad_device_is_refused_before_work(
    tmp_path: Path, hand_corpus: CorpusMaker
) -> None:
    corpus = tmp_path / "corpus"
    hand_corpus(corpus, shards=3, per_shard=2)  # the refusals come before any image is read
    other = tmp_path / "grounding-run"
    other.mkdir()
    sealed.write_tensors(other / "training-state.safetensors", {"w": torch.zeros(1)}, "progport-grounding",
                         "training-state", {})  # fmt: skip
    run = ["pretrain", "--corpus", str(corpus), "--model", "vit-tiny", "--iters", "1", "--batch", "2"]
    _one_line(cli(*run, "--out", str(corpus), cwd=tmp_path),
              f"--out {corpus} is a corpus folder; give the run a folder of its own")  # fmt: skip
    for resume in ((), ("--resume",)):
        _one_line(cli(*run, "--out", str(other), *resume, cwd=tmp_path),
                  f"--out {other} holds another kind of run (training-state.safetensors is progport-grounding); "
                  "choose another --out")  # fmt: skip
    _one_line(cli(*run, "--out", "new", "--device", "tpu", cwd=tmp_path),
              "unknown device 'tpu' (valid: auto, cpu, cuda, cuda:N)")  # fmt: skip
    assert not (tmp_path / "new").exists()
    assert sorted(p.name for p in corpus.iterdir()) == ["manifest.json", "shards"]


@pytest.mark.slow
def test_a_refused_resume_keeps_the_runs_config(tmp_path: Path) -> None:
    done = cli("corpus", "--out", "corpus", "--n", "48", "--size", "64", "--shard-size", "16", "--json", cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    run = ["pretrain", "--corpus", "corpus", "--out", "run", "--model", "vit-tiny", "--threads", "1"]
    first = cli(*run, "--iters", "2", "--batch", "4", cwd=tmp_path)
    assert first.returncode == 0, first.stderr
    config = (tmp_path / "run" / "clip-config.json").read_bytes()
    refused = cli(*run, "--iters", "3", "--batch", "8", "--resume", cwd=tmp_path)
    assert refused.returncode == 2 and refused.stderr.splitlines() == [
        "error: --resume: run was trained with --batch 4 (not 8); start a new --out instead"  # before the corpus
    ], refused.stderr
    assert (tmp_path / "run" / "clip-config.json").read_bytes() == config


def test_grounding_train_refuses_a_clip_runs_folder_before_work(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The two runs share the file name training-state.safetensors: it said "already holds a grounding run",
    # and with --resume refused only after building the samples.
    from cli_checks import refused

    run = tmp_path / "clip-run"
    run.mkdir()
    sealed.write_tensors(run / "training-state.safetensors", {"w": torch.zeros(1)}, "progport-clip-pretrain",
                         "training-state", {})  # fmt: skip
    args = ["grounding", "train", "--tasks", "packing-shapes", "--demos", "2", "--iters", "1", "--data",
            str(tmp_path / "data"), "--out", str(run)]  # fmt: skip
    for resume in ([], ["--resume"]):
        refused(capsys, [*args, *resume],
                f"--out {run} holds another kind of run (training-state.safetensors is progport-clip-pretrain)")  # fmt: skip
    assert not (tmp_path / "data").exists()
