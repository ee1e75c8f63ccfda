"""End-to-end smoke: 2 demos, 4 training steps at batch 2, 1 evaluation episode, through the real CLI."""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


@pytest.mark.slow
def test_train_resume_eval_model_info(progport: Runner, tmp_path: Path) -> None:
    run = tmp_path / "run"
    cache = tmp_path / "cache"
    common = [
        "--tasks",
        "packing-shapes",
        "--demos",
        "2",
        "--batch",
        "2",
        "--out",
        str(run),
        "--grounding",
        "gt",
    ]
    done = progport("train", *common, "--iters", "2", cache=cache)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["iterations"] == 2 and summary["samples"] == 2 and summary["skipped_steps"] == 0
    again = progport("train", *common, "--iters", "2", cache=cache)
    assert again.returncode == 2 and "--resume" in again.stderr
    resumed = progport("train", *common, "--iters", "4", "--resume", cache=cache)
    assert resumed.returncode == 0, resumed.stderr
    with open(run / "metrics.csv") as handle:
        iterations = [int(row["iteration"]) for row in csv.DictReader(handle)]
    assert iterations[-1] == 4
    assert (run / "loss.png").stat().st_size > 1000 and (run / "model.safetensors").exists()

    evaluated = progport("eval", str(run), "--episodes", "1", "--grounding", "gt", "--json", cache=cache)
    assert evaluated.returncode == 0, evaluated.stderr
    result = json.loads(evaluated.stdout.strip().splitlines()[-1])
    assert set(result["scores"]) == {"packing-shapes"}
    assert 0.0 <= result["scores"]["packing-shapes"] <= 100.0
    table = (run / "eval" / "results.md").read_text()
    assert "packing-shapes" in table and "| gt | test | 2 | 1 |" in table

    info = progport("model", "info", "--checkpoint", str(run), "--json", cache=cache)
    assert info.returncode == 0 and json.loads(info.stdout)["parameters"] > 0
