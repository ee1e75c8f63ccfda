"""``benchmarks/gpu_check.py`` (issue 33) on the CPU: CUDA parts skipped, CPU parts measured, files written.

The GPU itself is hidden (``CUDA_VISIBLE_DEVICES=""``), so these tests mean the same on a machine with
one. ``--rehearse`` runs the CUDA parts on the CPU: the check of the script's own code paths (torchrun,
act, MaskCLIP, loader workers) that a GPU run would otherwise be the first to try.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "benchmarks" / "gpu_check.py"
CUDA_PARTS = ("train-cuda", "loader-workers-cuda", "torchrun-nccl", "act-cuda", "maskclip-cuda")
SMALLEST = ["--profiles", "cpu-small", "--iters", "3", "--compare", "2", "--batch", "2", "--bank", "4"]


def _check(out: Path, *args: str, cache: Path | None = None) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "CUDA_VISIBLE_DEVICES": "", "OMP_NUM_THREADS": "1"}
    if cache is not None:
        env["PROGPORT_CACHE"] = str(cache)
    command = [sys.executable, str(SCRIPT), "--out", str(out), *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600, env=env, check=False)


def _results(out: Path) -> dict[str, Any]:
    results: dict[str, Any] = json.loads((out / "gpu_check.json").read_text())
    return results


@pytest.mark.slow
def test_on_the_cpu_cuda_parts_are_skipped_and_the_cpu_baseline_is_measured(tmp_path: Path) -> None:
    out = tmp_path / "check"
    done = _check(out, *SMALLEST)
    assert done.returncode == 0, done.stderr
    results = _results(out)
    parts = results["parts"]
    assert list(parts) == ["train-cpu", *CUDA_PARTS, "clip-pretraining"]
    assert results["environment"]["cuda_available"] is False and results["rehearsal"] is False
    for name in CUDA_PARTS:
        assert parts[name]["status"] == "skipped", parts[name]
        assert parts[name]["reason"].startswith("no CUDA device") and parts[name]["seconds"] < 1.0
    (row,) = parts["train-cpu"]["rows"]
    assert parts["train-cpu"]["status"] == "ok"
    assert (row["profile"], row["device"], row["precision"], row["batch"]) == ("cpu-small", "cpu", "fp32", 1)
    assert len(row["losses"]) == 2 and all(0.0 < loss < 100.0 for loss in row["losses"])
    assert row["it_per_s"] > 0.0
    assert parts["clip-pretraining"]["status"] == "skipped"
    assert parts["clip-pretraining"]["reason"].startswith("not available: `progport clip`")
    table = (out / "gpu_check.md").read_text()
    assert "| train-cuda | skipped |" in table and "| train-cpu | ok |" in table
    assert "| cpu-small | cpu | fp32 | 0 | 1 | 2 |" in table
    assert done.stdout == table
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--compare-batch", "0"], "error: --compare-batch must be at least 1, got 0"),
        (
            ["--profiles", "cpu-small,huge"],
            "error: --profiles: unknown profile huge (valid: cpu-small, paper)",
        ),
        (["--parts", "train-cpu,warp"], "error: --parts: unknown part warp (valid: "),
        (["--iters", "0"], "error: --iters must be at least 1, got 0"),
        (["--budget"], "error: argument --budget-s: expected one argument"),
    ],
)
def test_a_bad_argument_is_one_error_line_before_any_work(
    tmp_path: Path, args: list[str], message: str
) -> None:
    done = _check(tmp_path / "check", *args)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith(message) and done.stderr.count("\n") == 1, done.stderr
    assert not (tmp_path / "check").exists()


def test_earlier_results_are_never_overwritten(tmp_path: Path) -> None:
    (tmp_path / "gpu_check.json").write_text("{}\n")
    done = _check(tmp_path, *SMALLEST)
    assert done.returncode == 2 and "already holds gpu_check.json" in done.stderr
    assert (tmp_path / "gpu_check.json").read_text() == "{}\n"
    done = _check(tmp_path / "gpu_check.json", *SMALLEST)
    assert done.returncode == 2 and done.stderr.startswith("error: --out ") and "is a file" in done.stderr


@pytest.mark.slow
def test_a_rehearsal_runs_every_cuda_part_on_the_cpu(tmp_path: Path) -> None:
    out = tmp_path / "check"
    extra = ["--cli-iters", "2", "--repeats", "1", "--rehearse"]
    done = _check(out, *SMALLEST, *extra, cache=tmp_path / "cache")
    assert done.returncode == 0, done.stdout + done.stderr
    results = _results(out)
    parts = results["parts"]
    assert results["rehearsal"] is True
    for name in CUDA_PARTS:
        assert parts[name]["status"] == "ok" and parts[name]["rehearsal_on"] == "cpu", parts[name]
    cpu = parts["train-cpu"]["rows"][0]["losses"]
    fp32, bf16 = parts["train-cuda"]["rows"]
    assert (
        fp32["compare"]["losses"] == cpu and fp32["compare"]["max_rel_diff_vs_cpu"] == 0.0
    )  # the same device
    assert bf16["precision"] == "bf16" and bf16["compare"]["max_rel_diff_vs_cpu"] <= 5e-2
    assert (fp32["batch"], fp32["iterations"], len(fp32["losses"])) == (2, 3, 3)
    assert parts["loader-workers-cuda"]["identical_losses"] is True
    torchrun = parts["torchrun-nccl"]
    assert torchrun["backend"] == "gloo" and torchrun["summary"]["iterations"] == 2
    act = parts["act-cuda"]
    assert act["command"]["cpu"]["action"]["ok"] is True and act["policy_api"]["median_ms"] > 0.0
    assert {row["model"] for row in parts["maskclip-cuda"]["rows"]} == {"vit", "resnet"}
    assert all(row["map_max_abs_diff"] == 0.0 for row in parts["maskclip-cuda"]["rows"])
    assert "REHEARSAL on the CPU" in (out / "gpu_check.md").read_text()
