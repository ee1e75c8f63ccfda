"""One run at a time per output folder (issue 27, item 2): while a real ``progport train`` holds its
``--out``, a second ``train``, a ``grounding train`` and an ``experiment`` on it fail at once, exit 2,
one ``error:`` line naming the command that holds it; nothing is trained twice."""

from __future__ import annotations

import csv
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py
TRAIN = ["--tasks", "packing-shapes", "--demos", "2", "--batch", "2", "--grounding", "gt"]


def _env(cache: Path) -> dict[str, str]:
    return {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}


def _holds(lock: Path, command: str) -> bool:
    """Whether ``lock`` names ``command`` as its holder (a lock's file is emptied when it is released)."""
    return lock.is_file() and lock.read_text().startswith(f"progport {command}\n")


def _refused(done: CompletedProcess[str], folder: Path, command: str) -> None:
    assert done.returncode == 2, done.stderr
    assert done.stderr.strip().splitlines() == [
        f"error: {folder} is in use by another `progport {command}` run (it holds .progport.lock); "
        "wait for it to finish or use another --out"
    ]


@pytest.mark.slow
def test_a_second_run_on_a_locked_folder_fails_at_once(progport: Runner, tmp_path: Path) -> None:
    run, cache = tmp_path / "run", tmp_path / "cache"
    assert progport("train", *TRAIN, "--iters", "2", "--out", str(run), cache=cache).returncode == 0
    longer = ["train", *TRAIN, "--iters", "100000", "--out", str(run), "--resume"]
    with (tmp_path / "first.err").open("w") as err:
        first = subprocess.Popen(
            [sys.executable, "-m", "progport.cli", *longer],
            stdout=subprocess.DEVNULL,
            stderr=err,
            env=_env(cache),
        )
    try:
        deadline = time.monotonic() + 120
        while not (
            _holds(run / ".progport.lock", "train")
            and len((run / "metrics.csv").read_text().splitlines()) > 1
        ):
            assert first.poll() is None and time.monotonic() < deadline, (tmp_path / "first.err").read_text()
            time.sleep(0.2)
        started = time.monotonic()
        _refused(progport(*longer, cache=cache, timeout=120), run, "train")
        grounding = ["grounding", "train", "--tasks", "packing-shapes", "--demos", "2", "--out", str(run)]
        _refused(progport(*grounding, cache=cache, timeout=120), run, "train")
        experiment = [
            "experiment",
            "zero-shot",
            "--out",
            str(run),
            "--tasks",
            "packing-shapes",
            "--demos",
            "2",
        ]
        _refused(progport(*experiment, cache=cache, timeout=120), run, "train")
        assert time.monotonic() - started < 90  # three process starts, no work
        assert first.poll() is None  # the first run went on
        assert not (run / "experiment.json").exists() and not (run / "grounding-config.json").exists()
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=120)
    assert first.returncode == 143, (tmp_path / "first.err").read_text()
    with (run / "metrics.csv").open(newline="") as handle:
        iterations = [int(row["iteration"]) for row in csv.DictReader(handle)]
    assert iterations == sorted(set(iterations))  # no row written twice


@pytest.mark.slow
def test_a_second_experiment_on_one_out_fails_at_once(progport: Runner, tmp_path: Path) -> None:
    out, cache = tmp_path / "zs", tmp_path / "cache"
    args = ["experiment", "zero-shot", "--out", str(out), "--tasks", "packing-shapes", "--methods", "progport",
            "--demos", "2", "--iters", "100000", "--batch", "2", "--episodes", "1", "--settings", "single"]  # fmt: skip
    with (tmp_path / "first.err").open("w") as err:
        first = subprocess.Popen(
            [sys.executable, "-m", "progport.cli", *args],
            stdout=subprocess.DEVNULL,
            stderr=err,
            env=_env(cache),
        )
    try:
        deadline = time.monotonic() + 120
        while not _holds(out / ".progport.lock", "experiment"):
            assert first.poll() is None and time.monotonic() < deadline, (tmp_path / "first.err").read_text()
            time.sleep(0.2)
        _refused(progport(*args, cache=cache, timeout=120), out, "experiment")
        assert first.poll() is None
    finally:
        first.send_signal(signal.SIGTERM)
        first.wait(timeout=120)
    assert first.returncode == 143, (tmp_path / "first.err").read_text()
