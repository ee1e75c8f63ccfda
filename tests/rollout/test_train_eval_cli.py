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
    other = progport(
        "train", *common, "--iters", "4", "--resume", "--model", "place_gate=suction", cache=cache
    )
    assert other.returncode == 2 and other.stderr.strip().splitlines()[-1] == (
        f"error: cannot resume {run}: the run was trained with other --model "
        "({'place_gate': 'object'} -> {'place_gate': 'suction'})"
    )
    record = json.loads((run / "run.json").read_text())  # as if trained before the default changed
    (run / "run.json").write_text(json.dumps({**record, "model": {**record["model"], "place_gate": "suction"}}))
    older = progport("train", *common, "--iters", "4", "--resume", cache=cache)
    assert older.returncode == 2 and older.stderr.strip().splitlines()[-1].endswith(
        "--model ({'place_gate': 'suction'} -> {'place_gate': 'object'}); a default changed since it began: "
        "--model place_gate=suction continues it as it was trained"
    ), older.stderr
    (run / "run.json").write_text(json.dumps(record))
    early = progport("train", *common, "--iters", "4", "--cooldown", "3", "--resume", cache=cache)
    assert early.returncode == 2 and early.stderr.strip().splitlines()[-1] == (
        f"error: cannot resume {run} with 4 iterations and a cooldown of 3: the learning rate would change "
        "from iteration 1, before the 2 already done (a cooldown may start at iteration 2 or later; "
        "the run was saved with 2 iterations and a cooldown of 0)"
    )
    resumed = progport("train", *common, "--iters", "4", "--cooldown", "2", "--resume", cache=cache)
    assert resumed.returncode == 0, resumed.stderr
    with open(run / "metrics.csv") as handle:
        rows = [(int(row["iteration"]), float(row["lr"])) for row in csv.DictReader(handle)]
    assert rows == [(2, 2e-4), (4, pytest.approx(1e-4))]  # the added cooldown's last step: half the rate
    assert (run / "loss.png").stat().st_size > 1000 and (run / "model.safetensors").exists()

    evaluated = progport("eval", str(run), "--episodes", "1", "--grounding", "gt", "--json", cache=cache)
    assert evaluated.returncode == 0, evaluated.stderr
    result = json.loads(evaluated.stdout.strip().splitlines()[-1])
    assert set(result["scores"]) == {"packing-shapes"}
    assert 0.0 <= result["scores"]["packing-shapes"] <= 100.0
    table = (run / "eval" / "results.md").read_text()
    assert "packing-shapes" in table and "| gt | test | 2 | 1 |" in table
    assert result["seeds"] == {"split": "test", "first": 10001, "last": 10001, "count": 1}
    assert set(result["intervals"]["packing-shapes"]) == {"episodes", "stderr", "ci95", "failed", "failures"}
    # --seed: the first episode seed, one of --split's (issue 28); a test seed on val is refused
    on_val = progport("eval", str(run), "--episodes", "1", "--split", "val", "--seed", "101", "--json", cache=cache)
    assert on_val.returncode == 0, on_val.stderr
    assert json.loads(on_val.stdout.strip().splitlines()[-1])["seeds"]["first"] == 101
    rows = json.loads((run / "eval" / "results.json").read_text())["rows"]
    assert [(r["split"], r["seeds"]["first"]) for r in rows] == [("test", 10001), ("val", 101)]
    wrong = progport("eval", str(run), "--episodes", "1", "--split", "val", "--seed", "10001", cache=cache)
    assert wrong.returncode == 2 and wrong.stderr.startswith("error: --seed 10001 is not a val seed")

    info = progport("model", "info", "--checkpoint", str(run), "--json", cache=cache)
    assert info.returncode == 0 and json.loads(info.stdout)["parameters"] > 0
    trained_on = json.loads(info.stdout)["trained_on"]  # provenance: the split and seeds it trained on
    assert trained_on["split"] == "train" and trained_on["vocabulary"] == "train"
    assert trained_on["seeds"]["packing-shapes"]["split"] == "train"


def test_a_cooldown_longer_than_the_run_is_refused_before_work(progport: Runner, tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = ["--tasks", "packing-shapes", "--out", str(run), "--iters", "5", "--cooldown", "9"]
    refused = progport("train", *args, cache=tmp_path / "cache")
    assert refused.returncode == 2
    assert refused.stderr.strip() == "error: --cooldown 9 is longer than the run's 5 iterations (--iters)"
    assert not run.exists()


def test_model_settings_are_checked_before_work(progport: Runner, tmp_path: Path) -> None:
    run = tmp_path / "run"
    base = ["train", "--tasks", "packing-shapes", "--out", str(run), "--iters", "1"]
    cases = {
        "place_gate=centre": "error: TransporterConfig: place_gate: Input should be 'suction' or 'object' (got 'centre')",
        "bogus=1": "error: --model 'bogus=1': 'bogus' is not a model setting (settings: height, width,",
        "place_gate": "error: --model 'place_gate': expected FIELD=VALUE, e.g. place_gate=object",
    }
    for setting, message in cases.items():
        refused = progport(*base, "--model", setting, cache=tmp_path / "cache")
        assert refused.returncode == 2 and refused.stderr.strip().startswith(message), refused.stderr
    assert not run.exists()
