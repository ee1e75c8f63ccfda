"""A copied ``experiment --out`` folder resumes (issue 27, item 15d): the episode logs' fingerprint
held the checkpoint folder's absolute path, so a copy replayed every evaluation."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py
TINY = ["--demos", "2", "--iters", "2", "--batch", "2", "--episodes", "2", "--settings", "single", "--json"]


@pytest.mark.slow
def test_a_copied_out_folder_plays_no_episode_again(progport: Runner, tmp_path: Path) -> None:
    out, cache = tmp_path / "zs", tmp_path / "cache"
    args = ["experiment", "zero-shot", "--tasks", "packing-shapes", *TINY]
    first = progport(*args, "--out", str(out), cache=cache)
    assert first.returncode == 0, first.stderr
    copy = tmp_path / "moved" / "zs"
    shutil.copytree(out, copy)  # copies modification times too
    shutil.rmtree(out)  # nothing of the original is left to point at
    logs = sorted(copy.glob("evals/*/episodes-*.jsonl"))
    assert len(logs) == 2
    before = {log: (log.stat().st_mtime_ns, log.read_bytes()) for log in logs}
    again = progport(*args, "--out", str(copy), cache=cache)
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout.strip().splitlines()[-1])
    assert summary["trained"] == 0 and summary["reused"] == 2
    assert summary["rows"] == json.loads(first.stdout.strip().splitlines()[-1])["rows"]
    # neither started over (a new header is an atomic rewrite) nor appended to
    assert {log: (log.stat().st_mtime_ns, log.read_bytes()) for log in logs} == before
