"""DistributedDataParallel on CPU: two real gloo ranks follow one process, checkpoint once and resume.

Every rank draws the indices and augmentation candidates of the whole global batch and trains on
its half, and DDP averages the gradients, so two processes with batch 2 each give the loss curve of
one process with batch 4 up to floating-point reduction order (measured: relative differences of at
most a few 1e-7 here, 1.1e-6 after 6 iterations of the cpu-small profile through the CLI); the
tests allow ``TOLERANCE``. One spawn of two ranks runs every DDP training of the module.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from progport.backends.action.transporter.model_io import load_model
from progport.backends.action.transporter.train_state import STATE_FILE, read_state
from progport.testing.ddp import run_ranks, train_many, train_synthetic

TOLERANCE = 1e-4  # relative, per logged loss
pytestmark = pytest.mark.slow  # one spawn of two ranks (torch import, gloo) takes ~20 s on two busy cores
SPEC = {"iterations": 6, "batch_size": 4, "checkpoint_every": 4}


@pytest.fixture(scope="module")
def ddp_runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    """Two gloo ranks, one spawn: the bank 4 iterations then resumed to 6, with a DataLoader worker, plain."""
    root = tmp_path_factory.mktemp("ddp")
    bank = str(root / "bank")
    runs = [
        {**SPEC, "source": "bank", "iterations": 4, "out": bank},
        {**SPEC, "source": "bank", "resume": True, "out": bank},
        {**SPEC, "source": "bank", "iterations": 4, "loader_workers": 1, "out": str(root / "loader")},
        {**SPEC, "source": "plain", "iterations": 4, "out": str(root / "plain")},
    ]
    rank0, rank1 = run_ranks(2, train_many, {"runs": runs})
    return {"root": root, "rank0": rank0, "rank1": rank1}


def _losses(result: dict[str, Any]) -> list[float]:
    return [row["loss"] for row in result["history"]]


def _worst(a: list[float], b: list[float]) -> float:
    assert len(a) == len(b)
    return max(abs(x - y) / abs(y) for x, y in zip(a, b, strict=True))


def test_two_gloo_ranks_follow_one_process_and_resume(ddp_runs: dict[str, Any], tmp_path: Path) -> None:
    single = train_synthetic(0, 1, {**SPEC, "source": "bank", "out": str(tmp_path / "one")})
    two = ddp_runs["rank0"][1]  # 4 iterations on two ranks, then resumed to 6 on two ranks
    assert _losses(two) == _losses(ddp_runs["rank1"][1])  # every rank logs the averaged losses
    assert len(_losses(two)) == 6 and _worst(_losses(two), _losses(single)) < TOLERANCE
    run = ddp_runs["root"] / "bank"
    assert read_state(run / STATE_FILE).header["counters"]["iteration"] == 6
    assert not list(run.glob(".*.tmp"))  # only rank 0 wrote, atomically
    rows = (run / "metrics.csv").read_text().splitlines()
    assert [int(r.split(",")[0]) for r in rows[1:]] == [1, 2, 3, 4, 5, 6]  # one writer, no duplicates
    model, metadata = load_model(run)
    assert metadata["iteration"] == 6 and sum(p.numel() for p in model.parameters()) > 0


def test_plain_sources_split_the_same_way(ddp_runs: dict[str, Any], tmp_path: Path) -> None:
    spec = {**SPEC, "source": "plain", "iterations": 4, "out": str(tmp_path / "one")}
    single = train_synthetic(0, 1, spec)
    assert _worst(_losses(ddp_runs["rank0"][3]), _losses(single)) < TOLERANCE


def test_dataloader_workers_change_nothing_under_ddp(ddp_runs: dict[str, Any]) -> None:
    first, loaded = ddp_runs["rank0"][0], ddp_runs["rank0"][2]
    assert _losses(loaded) == _losses(first)  # the same batches, gathered by a worker process
