"""Issue 28 for the learned grounding: ``grounding eval --seed`` with per-concept IoU intervals, and
``select --stamp`` of a learned-grounding candidate read back by ``model info`` (real CLI, shipped weights)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest
import torch

from progport.backends import sealed
from progport.backends.grounding.learned import checkpoint

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


def one_error_line(done: CompletedProcess[str], text: str) -> None:
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and text in lines[0], done.stderr


@pytest.mark.slow
def test_grounding_eval_from_a_seed_gives_per_concept_intervals(progport: Runner, tmp_path: Path) -> None:
    """The episodes are the oracle's on val seeds 101 and 103; each concept carries the mean of its
    per-observation IoUs and their 95% interval (mean ± 1.96 standard errors) beside the pooled IoU."""
    out, cache = tmp_path / "eval", tmp_path / "cache"
    args = ["grounding", "eval", str(checkpoint.SHIPPED), "--tasks", "packing-shapes", "--split", "val",
            "--seed", "101", "--episodes", "2", "--out", str(out)]  # fmt: skip
    done = progport(*args, "--json", cache=cache)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["seeds"] == {"packing-shapes": {"split": "val", "first": 101, "last": 103, "count": 2}}
    assert result["interval_unit"] == "observation" and result["observations"] == 2
    assert not (out / "demos").exists()  # seeded episodes are played, not taken from a demos folder
    for row in result["concepts"]:
        assert {"iou", "observations", "iou_mean", "iou_stderr", "iou_ci95"} <= set(row)
        low, high = row["iou_ci95"]
        assert 0.0 <= low <= row["iou_mean"] <= high <= 1.0
        if row["observations"] == 1:
            assert row["iou_stderr"] is None and low == high == row["iou_mean"]
        else:
            half = 1.96 * row["iou_stderr"]
            assert abs(low - max(0.0, row["iou_mean"] - half)) < 1e-3
            assert abs(high - min(1.0, row["iou_mean"] + half)) < 1e-3
    assert any(row["observations"] == 2 and row["iou_stderr"] is not None for row in result["concepts"])
    table = progport(*args, "--out", str(tmp_path / "table"), cache=cache)
    assert table.returncode == 0, table.stderr
    assert "mean of per-observation IoUs with its 95% interval" in table.stdout
    box = next(line for line in table.stdout.splitlines() if " box " in line)
    assert "mean " in box and "[" in box and "(2 obs)" in box


def test_grounding_eval_refuses_a_seed_of_another_split_before_work(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "eval"
    base = ["grounding", "eval", str(checkpoint.SHIPPED), "--out", str(out), "--tasks", "packing-shapes"]
    one_error_line(
        progport(*base, "--split", "val", "--seed", "10001", cache=tmp_path),
        "--seed 10001 is not a val seed (val seeds: odd 1..9999; 10001 is a test seed)",
    )
    one_error_line(
        progport(*base, "--split", "test", "--seed", "19999", "--episodes", "2", cache=tmp_path),
        "--seed 19999 with 2 episodes reaches seed 20001, past the test seeds",
    )
    assert not out.exists()


@pytest.mark.slow
def test_select_stamps_the_chosen_learned_grounding(progport: Runner, tmp_path: Path) -> None:
    """``--stamp`` with --grounding-checkpoint candidates writes OUT/grounding.safetensors: the chosen
    weights, unchanged, with ``selected_by`` in its metadata; ``model info`` reads it."""
    a, b = tmp_path / "a.safetensors", tmp_path / "b.safetensors"
    shutil.copyfile(checkpoint.SHIPPED, a)
    shutil.copyfile(checkpoint.SHIPPED, b)
    out, cache = tmp_path / "sel", tmp_path / "cache"
    done = progport(
        "select", "--tasks", "packing-shapes", "--grounding", "learned", "--action", "heuristic",
        "--grounding-checkpoint", str(a), "--grounding-checkpoint", str(b), "--episodes", "1", "--seed", "5",
        "--out", str(out), "--stamp", "--json", cache=cache,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["chosen"] == f"grounding_checkpoint={a}"  # equal scores: the first listed wins
    assert summary["stamped_grounding"] == str(out / "grounding.safetensors") and "stamped" not in summary
    stamped = checkpoint.load(out / "grounding.safetensors")
    original = checkpoint.load(a)
    assert stamped.metadata == {**original.metadata, "selected_by": stamped.metadata["selected_by"]}
    record = stamped.metadata["selected_by"]
    assert record["split"] == "val" and record["seeds"] == {"split": "val", "first": 5, "last": 5, "count": 1}
    assert record["candidates"] == [f"grounding_checkpoint={a}", f"grounding_checkpoint={b}"]
    assert stamped.embeddings.keys() == original.embeddings.keys()
    for name, tensor in original.net.state_dict().items():
        assert torch.equal(stamped.net.state_dict()[name], tensor)
    assert sealed.file_format(out / "grounding.safetensors") == checkpoint.FORMAT

    info = progport("model", "info", str(out / "grounding.safetensors"), "--json", cache=cache)
    assert info.returncode == 0, info.stderr
    described = json.loads(info.stdout)
    assert described["kind"] == "learned-grounding" and described["parameters"] > 0
    assert described["concepts"] == len(original.embeddings) and described["selected_by"] == record
    text = progport("model", "info", "--checkpoint", str(out / "grounding.safetensors"), cache=cache)
    assert text.returncode == 0, text.stderr
    assert "learned grounding" in text.stdout and "selected by: " in text.stdout


def test_select_stamp_without_candidate_checkpoints_is_one_line(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "sel"
    one_error_line(
        progport("select", "--tasks", "packing-shapes", "--out", str(out), "--stamp", cache=tmp_path),
        "--stamp needs the candidates' --checkpoint or --grounding-checkpoint",
    )
    assert not out.exists()


def test_model_info_of_a_learned_grounding_run_folder_shows_trained_on(
    progport: Runner, tmp_path: Path
) -> None:
    """A run folder (its model.safetensors) of the learned grounding is described, not refused as a
    transporter checkpoint; its ``trained_on`` is shown."""
    shipped = checkpoint.load(checkpoint.SHIPPED)
    trained_on = {
        "split": "train",
        "seeds": {"packing-shapes": {"split": "train", "first": 0, "last": 2, "count": 2}},
    }
    run = tmp_path / "run"
    run.mkdir()
    unselected = {k: v for k, v in shipped.metadata.items() if k != "selected_by"}  # the shipped one has one
    checkpoint.save(run / "model.safetensors", shipped.net, shipped.embeddings,
                    {**unselected, "trained_on": trained_on})  # fmt: skip
    info = progport("model", "info", str(run), "--json", cache=tmp_path)
    assert info.returncode == 0, info.stderr
    described = json.loads(info.stdout)
    assert described["kind"] == "learned-grounding" and described["trained_on"] == trained_on
    assert "selected_by" not in described


def test_file_format_reads_the_tag_and_gives_none_for_anything_else(tmp_path: Path) -> None:
    from progport.backends.action.transporter.backend import default_checkpoint

    shipped = default_checkpoint()
    assert shipped is not None and sealed.file_format(shipped) == "progport-transporter"
    assert sealed.file_format(checkpoint.SHIPPED) == checkpoint.FORMAT
    junk = tmp_path / "junk.safetensors"
    for data in (
        b"",
        b"\xff" * 8 + b"{}",
        (2).to_bytes(8, "little") + b"[]",
        (9).to_bytes(8, "little") + b"{",
    ):
        junk.write_bytes(data)
        assert sealed.file_format(junk) is None
    assert sealed.file_format(tmp_path / "missing") is None
