"""``progport train --nproc 2`` through the real CLI: train, resume, stop on SIGTERM, and ``model info RUN``."""

from __future__ import annotations

import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from progport.backends.action.transporter.train_state import STATE_FILE, read_state


def _env(cache: Path) -> dict[str, str]:
    return {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}


def _progport(*args: str, cache: Path) -> subprocess.CompletedProcess[str]:
    command = [sys.executable, "-m", "progport.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600, env=_env(cache), check=False)


def _iterations(run: Path) -> list[int]:
    with open(run / "metrics.csv") as handle:
        return [int(row["iteration"]) for row in csv.DictReader(handle)]


@pytest.mark.slow
def test_two_process_training_resumes_stops_cleanly_and_is_readable(tmp_path: Path) -> None:
    run, cache = tmp_path / "R", tmp_path / "cache"
    common = ["train", "--tasks", "packing-shapes", "--demos", "2", "--nproc", "2", "--out", str(run)]
    done = _progport(*common, "--iters", "4", cache=cache)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])  # the last line: rank 0's summary, once
    assert summary["iterations"] == 4 and done.stdout.count('"run": ') == 1
    resumed = _progport(*common, "--iters", "6", "--resume", cache=cache)
    assert resumed.returncode == 0, resumed.stderr
    assert json.loads(resumed.stdout.strip().splitlines()[-1])["iterations"] == 6
    assert _iterations(run) == [4, 6]
    info = _progport("model", "info", str(run), "--json", cache=cache)
    assert info.returncode == 0 and json.loads(info.stdout)["parameters"] > 0

    # SIGTERM to the launcher: both ranks stop at one iteration, rank 0 checkpoints, status 143.
    command = [sys.executable, "-m", "progport.cli", *common, "--iters", "100000", "--resume"]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=_env(cache))
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and _iterations(run)[-1] < 10:  # the first log row after the resume
        time.sleep(0.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err.decode()[-2000:]
    stopped = read_state(run / STATE_FILE).header["counters"]["iteration"]
    assert 10 <= stopped < 100000 and not list(run.glob(".*.tmp"))
    again = _progport(*common, "--iters", str(stopped + 2), "--resume", cache=cache)
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout.strip().splitlines()[-1])["iterations"] == stopped + 2
