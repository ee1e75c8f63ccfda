"""Multi-task training draws each sample's task uniformly (not in proportion to its steps), and says so."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import numpy as np
import pytest

from progport.backends.action.transporter.config import TransporterConfig
from progport.errors import ConfigError, DataError
from progport.pipeline.training.run import split_tasks
from progport.pipeline.training.sample_bank import SAMPLING_EXPONENTS, SampleBank
from progport.tasks.registry import BASIC_TASKS
from progport.testing.ddp import TINY
from progport.testing.synthetic_transporter import SyntheticKitting

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py
CONFIG = TransporterConfig(**TINY)


def _bank(groups: list[str] | None) -> SampleBank:
    size = len(groups) if groups is not None else 40
    return SampleBank(CONFIG, SyntheticKitting(CONFIG)(np.random.default_rng(0), size), groups)


def test_each_group_is_drawn_equally_often_and_uniformly_within() -> None:
    groups = ["long"] * 36 + ["short"] * 4
    bank = _bank(groups)
    drawn = bank.indices(np.random.default_rng(7), 40_000)
    short = drawn >= 36
    assert abs(short.mean() - 0.5) < 0.01  # pooled sampling would give 0.1
    counts = np.bincount(drawn, minlength=40)
    assert counts[:36].min() > 0.8 * 20_000 / 36 and counts[36:].min() > 0.8 * 20_000 / 4
    assert bank.group_sizes() == {"long": 36, "short": 4}


@pytest.mark.parametrize(
    ("sampling", "short_share"), [("per-task", 0.5), ("sqrt", 2 / 8), ("pooled", 4 / 40)]
)
def test_a_task_is_drawn_in_proportion_to_its_steps_to_the_sampling_power(
    sampling: str, short_share: float
) -> None:
    groups = ["long"] * 36 + ["short"] * 4  # sqrt: weights 6 and 2
    bank = SampleBank(
        CONFIG, SyntheticKitting(CONFIG)(np.random.default_rng(0), 40), groups, SAMPLING_EXPONENTS[sampling]
    )
    assert bank.group_shares()["short"] == pytest.approx(short_share)
    drawn = bank.indices(np.random.default_rng(11), 40_000)
    assert abs((drawn >= 36).mean() - short_share) < 0.01
    assert np.bincount(drawn, minlength=40).min() > 0  # every sample is reachable


def test_draws_are_deterministic_and_one_group_draws_as_before() -> None:
    mixed = _bank(["a", "b"] * 20)
    first = mixed.indices(np.random.default_rng(3), 64)
    assert np.array_equal(first, mixed.indices(np.random.default_rng(3), 64))
    # single-task banks keep the plain uniform draw, so their trainings are unchanged
    single = _bank(["a"] * 40)
    assert np.array_equal(
        single.indices(np.random.default_rng(3), 64), np.random.default_rng(3).integers(0, 40, 64)
    )
    assert np.array_equal(
        single.indices(np.random.default_rng(3), 64), _bank(None).indices(np.random.default_rng(3), 64)
    )
    # pooled sampling of a multi-task bank is that same draw over all its samples
    pooled = SampleBank(CONFIG, mixed.data, ["a", "b"] * 20, SAMPLING_EXPONENTS["pooled"])
    assert np.array_equal(
        pooled.indices(np.random.default_rng(3), 64), np.random.default_rng(3).integers(0, 40, 64)
    )


def test_group_labels_must_match_the_samples() -> None:
    with pytest.raises(DataError, match="3 group labels for 40 samples"):
        SampleBank(CONFIG, SyntheticKitting(CONFIG)(np.random.default_rng(0), 40), ["a", "b", "c"])


def test_basic_names_the_ten_basic_tasks() -> None:
    assert split_tasks("basic") == list(BASIC_TASKS) and len(BASIC_TASKS) == 10
    assert split_tasks("basic, packing-color-box")[-1] == "packing-color-box"
    with pytest.raises(ConfigError, match="twice"):
        split_tasks("packing-shapes,basic")
    with pytest.raises(ConfigError, match="empty"):
        split_tasks(" , ")


@pytest.mark.slow
def test_train_reports_samples_per_task_and_refuses_a_resume_with_other_sampling(
    progport: Runner, tmp_path: Path
) -> None:
    run, cache = tmp_path / "run", tmp_path / "cache"
    common = [
        "--tasks",
        "packing-shapes,put-blocks-in-bowls",
        "--demos",
        "2",
        "--batch",
        "2",
        "--out",
        str(run),
    ]
    done = progport("train", *common, "--iters", "1", cache=cache)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["sampling"] == "per-task" and "sampled uniformly per task" in done.stderr
    per_task = summary["task_samples"]
    assert (
        set(per_task) == {"packing-shapes", "put-blocks-in-bowls"}
        and sum(per_task.values()) == summary["samples"]
    )
    assert per_task["packing-shapes"] == 2  # one step per packing-shapes episode

    other = progport("train", *common, "--iters", "2", "--resume", "--sampling", "pooled", cache=cache)
    assert other.returncode == 2
    assert other.stderr.strip().splitlines()[-1] == (
        f"error: cannot resume {run}: the run was trained with other --sampling ('per-task' -> 'pooled')"
    )
    # a run folder written before per-task sampling existed was pooled
    saved = json.loads((run / "train-config.json").read_text())
    del saved["sampling"]
    (run / "train-config.json").write_text(json.dumps(saved))
    older = progport("train", *common, "--iters", "2", "--resume", cache=cache)
    assert older.returncode == 2 and "sampling ('pooled' -> 'per-task')" in older.stderr
    resumed = progport("train", *common, "--iters", "2", "--resume", "--sampling", "pooled", cache=cache)
    assert resumed.returncode == 0, resumed.stderr
