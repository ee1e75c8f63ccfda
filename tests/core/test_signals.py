"""SIGTERM is handled like Ctrl-C: in-process (real signals) and through the real CLI (subprocesses)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from progport import signals
from progport.signals import GracefulStop, Terminated, interrupts_alike


def test_interrupts_alike_raises_terminated_for_sigterm_and_restores_the_handlers() -> None:
    before = {s: signal.getsignal(s) for s in signals.SIGNALS}
    with pytest.raises(Terminated) as err, interrupts_alike():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler runs as soon as the signal arrives
    assert isinstance(err.value, KeyboardInterrupt)  # every Ctrl-C path runs for it
    assert signals.last_signal() == signal.SIGTERM and signals.exit_status() == 143
    assert signals.exit_status(err.value) == 143
    with pytest.raises(KeyboardInterrupt) as ctrl_c, interrupts_alike():
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(5)
    assert not isinstance(ctrl_c.value, Terminated) and signals.exit_status(ctrl_c.value) == 130
    assert {s: signal.getsignal(s) for s in signals.SIGNALS} == before


def test_ignored_signals_stay_ignored() -> None:
    previous = signal.signal(signal.SIGTERM, signal.SIG_IGN)
    try:
        with interrupts_alike():
            os.kill(os.getpid(), signal.SIGTERM)  # as under nohup: nothing happens
            time.sleep(0.05)
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, previous)


def test_graceful_stop_defers_the_first_signal_and_raises_on_the_second() -> None:
    stop = GracefulStop()
    with stop.installed():
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.05)
        assert stop.requested and isinstance(stop.interrupt(), Terminated)
        with stop.protect():  # a checkpoint write is never cut short
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.05)
        with pytest.raises(KeyboardInterrupt):
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(5)
    assert stop.signum == signal.SIGTERM  # the first signal decides the exit status


# -- the real CLI ------------------------------------------------------------------------------------


def _env(cache: Path) -> dict[str, str]:
    return {**os.environ, "PROGPORT_CACHE": str(cache), "OMP_NUM_THREADS": "1"}


def _start(*args: str, cache: Path) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "progport.cli", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=_env(cache),
    )


def _wait_for(check: Callable[[], bool], proc: subprocess.Popen[str], seconds: float) -> None:
    deadline = time.monotonic() + seconds
    while not check():
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            _, err = proc.communicate()
            pytest.fail(f"the command ended or stalled first (status {proc.returncode}): {err[-2000:]}")
        time.sleep(0.1)


@pytest.mark.slow
def test_sigterm_during_train_checkpoints_and_resume_continues(tmp_path: Path) -> None:
    run, cache = tmp_path / "run", tmp_path / "cache"
    common = [
        "--tasks",
        "packing-shapes",
        "--demos",
        "2",
        "--batch",
        "2",
        "--out",
        str(run),
        "--threads",
        "1",
    ]
    proc = _start("train", *common, "--iters", "100000", cache=cache)
    _wait_for(lambda: (run / "run.json").exists(), proc, 300)  # written as the training loop starts
    proc.send_signal(signal.SIGTERM)
    _, stderr = proc.communicate(timeout=120)
    assert proc.returncode == 143, stderr
    assert stderr.rstrip().endswith("terminated (SIGTERM)") and "Traceback" not in stderr
    assert (run / "checkpoint.safetensors").is_file()
    from progport.backends.action.transporter.model_io import load_model

    _, meta = load_model(run)
    stopped = meta["iteration"]
    assert 1 <= stopped < 100000
    resumed = subprocess.run(
        [sys.executable, "-m", "progport.cli", "train", *common, "--iters", str(stopped + 2), "--resume"],
        capture_output=True,
        text=True,
        timeout=600,
        env=_env(cache),
        check=False,
    )
    assert resumed.returncode == 0, resumed.stderr
    summary = json.loads(resumed.stdout.strip().splitlines()[-1])
    assert summary["iterations"] == stopped + 2
    assert load_model(run)[1]["iteration"] == stopped + 2


@pytest.mark.slow
def test_demos_locks_its_folder_and_stops_cleanly_on_sigterm(tmp_path: Path) -> None:
    cache = tmp_path / "cache"
    args = ["demos", "packing-shapes", "--n", "500", "--out", str(tmp_path), "--workers", "2"]
    first = _start(*args, cache=cache)
    folder = tmp_path / "packing-shapes-train"
    progress = folder / "progress.json"
    _wait_for(lambda: progress.exists() and bool(json.loads(progress.read_text())["attempts"]), first, 300)
    started = time.monotonic()
    second = subprocess.run(
        [sys.executable, "-m", "progport.cli", *args],
        capture_output=True,
        text=True,
        timeout=120,
        env=_env(cache),
        check=False,
    )
    assert second.returncode == 2 and time.monotonic() - started < 60
    assert second.stderr.splitlines()[-1] == (  # (the command may draw its progress bar first)
        f"error: {folder} is in use by another `progport demos` run (it holds .demos.lock); "
        "wait for it to finish or use another --out"
    )
    assert "Traceback" not in second.stderr
    assert first.poll() is None  # the first run went on
    first.send_signal(signal.SIGTERM)
    _, stderr = first.communicate(timeout=120)
    assert first.returncode == 143, stderr
    assert "Traceback" not in stderr
    assert not list(folder.glob(".*.tmp")), "a half-written file was left behind"
    from progport.tasks.dataset import episode_name, load_episode

    attempts = json.loads(progress.read_text())["attempts"]
    for seed, reward in attempts.items():
        if reward > 0.99:
            load_episode(folder / episode_name(int(seed)))
