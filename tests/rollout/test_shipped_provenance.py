"""The shipped checkpoints carry ``trained_on`` and ``selected_by`` (issue 28), stamped by
``benchmarks/stamp_shipped_provenance.py`` (the Transporter's ``selected_by`` since by ``progport select
--stamp`` on val) with their tensors unchanged, and ``progport model info`` prints them (real CLI,
shipped files)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from conftest import Runner
from safetensors import safe_open

from progport.backends.action.transporter.backend import default_checkpoint
from progport.backends.grounding.learned.checkpoint import SHIPPED as GROUNDING
from progport.tasks.registry import BASIC_TASKS

TRANSPORTER = default_checkpoint()
# the tensors as trained (the digest both files had before the stamp): the weights did not change
TENSORS = {
    "transporter": "4b360c9038809efd80bfaed111c423408b8a0323346b0d7934831416c435465a",
    "grounding": "70feed9143313cae337244a82ef46fa3a8340e7784dcf3ea74dfb60e92a4fef5",
}
NOT_VAL = "chosen before the evaluation protocol (issue 28); not re-selected on val"

pytestmark = pytest.mark.skipif(TRANSPORTER is None, reason="this install ships no checkpoint")


def _files() -> dict[str, Path]:
    assert TRANSPORTER is not None
    return {"transporter": TRANSPORTER, "grounding": GROUNDING}


@pytest.mark.parametrize("which", ["transporter", "grounding"])
def test_the_stamp_left_the_tensors_as_trained(which: str) -> None:
    with safe_open(str(_files()[which]), "pt") as handle:
        header = handle.metadata()
    assert header["tensors_sha256"] == TENSORS[which]
    metadata = json.loads(header["metadata"])
    assert metadata["restamped"]["issue"] == 28 and len(metadata["restamped"]["previous_sha256"]) == 64


@pytest.mark.parametrize("which", ["transporter", "grounding"])
def test_model_info_shows_what_trained_and_chose_the_shipped_checkpoint(
    progport: Runner, tmp_path: Path, which: str
) -> None:
    path = _files()[which]
    described = progport("model", "info", str(path), "--json", cache=tmp_path)
    assert described.returncode == 0, described.stderr
    info = json.loads(described.stdout)
    trained = info["trained_on"]
    assert trained["split"] == "train" and trained["vocabulary"] == "train"
    assert sorted(trained["seeds"]) == sorted(BASIC_TASKS)
    for task, span in trained["seeds"].items():  # 100 demos each, from seed 0, a failed attempt skipped
        assert span["split"] == "train" and span["first"] == 0 and span["count"] == 100, task
        assert 198 <= span["last"] <= 2 * 120, task
    chosen = info["selected_by"]
    if which == "transporter":  # re-selected on val against D' (the suction gate), stamped by select --stamp
        assert chosen["split"] == "val" and chosen["seeds"] == {"split": "val", "first": 1, "last": 39, "count": 20}
        assert len(chosen["tasks"]) == 14 and len(chosen["candidates"]) == 2
        mean = sum(chosen["scores"].values()) / len(chosen["scores"])
        assert chosen["score"] == pytest.approx(mean, abs=0.01) and chosen["score"] > 99
        mark = '"split": "val"'
    else:
        assert chosen["note"].startswith(NOT_VAL) and "score" not in chosen  # no val score was ever measured
        assert chosen["split"] == ["train", "val"] and "seen" in chosen["note"]
        mark = NOT_VAL
    text = progport("model", "info", "--checkpoint", str(path), cache=tmp_path)
    assert text.returncode == 0, text.stderr
    lines = text.stdout.splitlines()
    assert any(line.startswith("trained on: {") for line in lines), text.stdout
    assert any(line.startswith("selected by: {") and mark in line for line in lines), text.stdout
