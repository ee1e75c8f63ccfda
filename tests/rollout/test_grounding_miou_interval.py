"""Issue 28: ``grounding eval``'s mean IoU over seen and unseen words carries a 95% interval over concepts."""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest

from progport.pipeline.evaluation.stats import Z95
from progport.pipeline.learned_grounding.evaluate import miou_interval

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


def test_miou_interval_is_mean_plus_minus_z95_standard_errors_over_concepts() -> None:
    ious = [0.2, 0.5, 0.8, 0.9]
    mean = sum(ious) / 4
    stderr = math.sqrt(sum((x - mean) ** 2 for x in ious) / 3 / 4)
    assert miou_interval(ious) == [round(mean - Z95 * stderr, 4), round(min(1.0, mean + Z95 * stderr), 4)]
    assert miou_interval([0.3]) == [0.3, 0.3]  # one concept: no spread to estimate
    assert miou_interval([]) is None  # no concept: no mean either
    assert miou_interval([0.99, 1.0, 0.2])[1] == 1.0  # clipped to IoU's range


@pytest.mark.slow
def test_grounding_eval_reports_the_mean_iou_intervals(progport: Runner, tmp_path: Path) -> None:
    from progport.backends.grounding.learned import checkpoint

    cache = tmp_path / "cache"
    args = ["grounding", "eval", str(checkpoint.SHIPPED), "--tasks", "packing-shapes", "--split", "val",
            "--seed", "101", "--episodes", "2"]  # fmt: skip
    done = progport(*args, "--out", str(tmp_path / "json"), "--json", cache=cache)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["miou_interval_unit"] == "concept"
    for kind in ("seen", "unseen"):
        ious = [row["iou"] for row in result["concepts"] if row["seen"] == (kind == "seen")]
        assert result[f"{kind}_miou_ci95"] == miou_interval(ious)
        if ious:
            low, high = result[f"{kind}_miou_ci95"]
            assert low <= result[f"{kind}_miou"] <= high
    table = progport(*args, "--out", str(tmp_path / "text"), cache=cache)
    assert table.returncode == 0, table.stderr
    last = table.stdout.strip().splitlines()[-1]
    low, high = result["unseen_miou_ci95"]
    assert last.startswith("mean IoU: seen ") and f"[{low:.3f}, {high:.3f}]" in last, last
