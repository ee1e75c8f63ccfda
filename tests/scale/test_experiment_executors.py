"""``progport experiment`` on a real local Ray instance: the same rows, models and episodes as in this process.

Both runs write into the same ``--out`` path (the first is moved aside), because a model file records
its run folder; the only fields a model file may differ in are its training times.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

TIMING = {"train_seconds", "train_thread_seconds", "eval_seconds"}
TINY = ["--demos", "2", "--iters", "2", "--batch", "2", "--episodes", "2", "--settings", "single"]
# two progport models (oracle and gt groundings) that train side by side on two Ray workers
ARGS = ["experiment", "zero-shot", "--tasks", "packing-shapes", "--methods", "progport",
        "--grounding", "oracle,gt", *TINY, "--threads", "1", "--json"]  # fmt: skip


def _progport(*args: str, cache: Path) -> subprocess.CompletedProcess[str]:
    env = {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}
    if "HOME" in os.environ:
        env["HOME"] = os.environ["HOME"]
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        check=False,
    )


def _model(path: Path) -> tuple[dict[str, bytes], dict[str, Any]]:
    """A model file's tensors (as bytes) and its metadata less the training time."""
    from safetensors import safe_open

    with safe_open(str(path), "pt") as model:
        tensors = {key: model.get_tensor(key).numpy().tobytes() for key in model.keys()}  # noqa: SIM118
        header = dict(model.metadata())
    metadata = json.loads(header.pop("metadata"))
    for timing in ("train_seconds", "train_thread_seconds"):
        metadata.pop(timing)
    header.pop("sha256", None)  # of the whole file, metadata included
    return tensors, {**header, "metadata": metadata}


def _without_timing(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return [{k: v for k, v in row.items() if k not in TIMING} for row in rows]


@pytest.mark.slow
def test_experiment_on_ray_matches_the_local_run(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out, cache = tmp_path / "exp", tmp_path / "cache"
    local = _progport(*ARGS, "--out", str(out), cache=cache)
    assert local.returncode == 0, local.stderr
    out.rename(tmp_path / "local")
    there = _progport(*ARGS, "--out", str(out), "--executor", "ray", "--workers", "2", cache=cache)
    assert there.returncode == 0, there.stderr
    here_line, ray_line = (json.loads(r.stdout.strip().splitlines()[-1]) for r in (local, there))
    assert ray_line == here_line and ray_line["trained"] == 2
    assert "trained progport-oracle-single-2d-" in there.stderr  # trained by a Ray worker

    before = tmp_path / "local"
    rows = [json.loads((where / "results.json").read_text())["rows"] for where in (before, out)]
    assert _without_timing(rows[1]) == _without_timing(rows[0])
    models = sorted(p.name for p in (before / "models").iterdir())
    assert len(models) == 2 and models == sorted(p.name for p in (out / "models").iterdir())
    for name in models:
        assert _model(out / "models" / name / "model.safetensors") == _model(
            before / "models" / name / "model.safetensors"
        )
        for fixed in ("train-config.json", "run.json"):
            assert (out / "models" / name / fixed).read_bytes() == (
                before / "models" / name / fixed
            ).read_bytes()
    logs = sorted((before / "evals").rglob("episodes-*.jsonl"))
    assert len(logs) == 2
    for log in logs:  # the same episodes (in the order they finished), after each log's header
        ray_log = out / log.relative_to(before)
        assert sorted(ray_log.read_text().splitlines()[1:]) == sorted(log.read_text().splitlines()[1:])
        assert len(log.read_text().splitlines()) == 1 + 2

    again = _progport(*ARGS, "--out", str(out), "--executor", "ray", "--workers", "2", cache=cache)
    assert again.returncode == 0, again.stderr
    summary = json.loads(again.stdout.strip().splitlines()[-1])
    assert summary["trained"] == 0 and summary["reused"] == 2 and summary["rows"] == here_line["rows"]


def test_experiment_bad_ray_address_is_one_line_before_any_work(tmp_path: Path) -> None:
    pytest.importorskip("ray")
    out = tmp_path / "exp"
    done = _progport(
        *ARGS, "--out", str(out), "--executor", "ray", "--ray-address", "127.0.0.1:1", cache=tmp_path / "c"
    )
    assert done.returncode == 2, done.stderr
    assert "--ray-address 127.0.0.1:1: nothing answers" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
    assert not out.exists()
    local = _progport(*ARGS, "--out", str(out), "--ray-address", "127.0.0.1:1", cache=tmp_path / "c")
    assert local.returncode == 2 and "--ray-address needs --executor ray" in local.stderr


@pytest.mark.slow
def test_experiment_on_ray_killed_mid_training_resumes_to_the_uninterrupted_models(tmp_path: Path) -> None:
    """SIGTERM to the driver while two Ray workers train: status 143 and both models' states on disk; the
    same command then continues both and ends with the weights of a run never stopped."""
    import signal
    import time

    pytest.importorskip("ray")
    from progport.backends.action.transporter.train_state import STATE_FILE

    longer = [*ARGS, "--iters", "40"]  # the later --iters wins: long enough to be stopped mid-way
    cache = tmp_path / "cache"
    env = {"PROGPORT_CACHE": str(cache), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"}
    env |= {"HOME": os.environ["HOME"]} if "HOME" in os.environ else {}
    out = tmp_path / "exp"
    command = [
        sys.executable,
        "-m",
        "progport.cli",
        *longer,
        "--out",
        str(out),
        "--executor",
        "ray",
        "--workers",
        "2",
    ]
    driver = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    metrics = out / "models"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and len(list(metrics.glob("*/metrics.csv"))) < 2:
        time.sleep(0.5)  # a model folder gets its metrics.csv when its training starts
    assert driver.poll() is None, driver.communicate()[1].decode()[-2000:]
    driver.send_signal(signal.SIGTERM)
    _, err = driver.communicate(timeout=120)
    assert driver.returncode == 143, err.decode()[-2000:]
    stopped = sorted(metrics.iterdir())
    assert len(stopped) == 2 and all((m / STATE_FILE).is_file() for m in stopped)
    assert not list(out.rglob("*.tmp*"))  # no partial file

    resumed = _progport(*longer, "--out", str(out), "--executor", "ray", "--workers", "2", cache=cache)
    assert resumed.returncode == 0, resumed.stderr
    assert resumed.stderr.count("continuing progport-") == 2
    reference = tmp_path / "reference"
    whole = _progport(*longer, "--out", str(reference), cache=cache)
    assert whole.returncode == 0, whole.stderr
    for name in (p.name for p in stopped):
        assert (
            _model(out / "models" / name / "model.safetensors")[0]
            == _model(reference / "models" / name / "model.safetensors")[0]
        )
