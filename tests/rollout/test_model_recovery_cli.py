"""A finished run left with ``checkpoint.safetensors`` but no ``model.safetensors`` (issue 27, item 1):
``train --resume`` writes the model and prints a model_path that exists; ``experiment`` reruns recover."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


@pytest.mark.slow
def test_train_resume_rewrites_a_missing_model(progport: Runner, tmp_path: Path) -> None:
    run, cache = tmp_path / "run", tmp_path / "cache"
    args = ["train", "--tasks", "packing-shapes", "--demos", "2", "--batch", "2", "--iters", "2",
            "--out", str(run), "--grounding", "gt"]  # fmt: skip
    assert progport(*args, cache=cache).returncode == 0
    (run / "model.safetensors").unlink()
    resumed = progport(*args, "--resume", cache=cache)
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert summary["iterations"] == 2 and Path(summary["model_path"]).is_file()
    info = progport("model", "info", "--checkpoint", str(run), "--json", cache=cache)
    assert info.returncode == 0, info.stderr


@pytest.mark.slow
def test_experiment_rerun_recovers_a_missing_model(progport: Runner, tmp_path: Path) -> None:
    out, cache = tmp_path / "zs", tmp_path / "cache"
    args = ["experiment", "zero-shot", "--out", str(out), "--tasks", "packing-shapes", "--methods", "progport",
            "--demos", "2", "--iters", "2", "--batch", "2", "--episodes", "1", "--settings", "single", "--json"]  # fmt: skip
    first = progport(*args, cache=cache)
    assert first.returncode == 0, first.stderr
    (model,) = (out / "models").glob("*/model.safetensors")
    model.unlink()
    again = progport(*args, cache=cache)
    assert again.returncode == 0, again.stderr
    assert model.is_file()
    rows = [json.loads(done.stdout.strip().splitlines()[-1])["rows"] for done in (first, again)]
    assert rows[0] == rows[1]
    (log,) = (out / "evals").glob("*/episodes-oracle-test.jsonl")
    assert len(log.read_text().splitlines()) == 1 + 1  # the episode was not played again
