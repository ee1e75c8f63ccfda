"""Scores carry episode counts, 95% intervals and failure reasons; old results files still load (issue 28)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from progport.pipeline.evaluation.episode_log import EpisodeLog, fingerprint
from progport.pipeline.evaluation.stats import interval, summarize
from progport.pipeline.evaluation.table import ResultRow, load_rows, markdown, record
from progport.pipeline.rollout.episode import EpisodeResult


def _result(seed: int, reward: float, **failures: int) -> EpisodeResult:
    return EpisodeResult("packing-shapes", "val", seed, reward, 1, **failures)  # type: ignore[arg-type]


def test_interval_is_the_normal_one_and_deterministic() -> None:
    scores = [100.0, 0.0, 100.0, 100.0]
    got = interval(scores)
    stderr = math.sqrt(sum((s - 75.0) ** 2 for s in scores) / 3 / 4)
    assert got.mean == 75.0 and got.stderr == pytest.approx(stderr)
    assert (got.low, got.high) == (pytest.approx(75.0 - 1.96 * stderr), 100.0)  # clipped at 100
    assert interval(scores) == got
    assert interval([40.0]).stderr is None and (interval([40.0]).low, interval([40.0]).high) == (40.0, 40.0)
    assert interval([]).mean == 0.0


def test_failures_are_counted_by_reason() -> None:
    results = [
        _result(1, 1.0),
        _result(3, 0.0, parse_failures=1),
        _result(5, 0.0, execution_failures=1),
        _result(7, 0.5, execution_failures=1, action_failures=1),
        _result(9, 0.5),
    ]
    summary = summarize(results)
    assert summary.failures == {"parse": 1, "grounding": 1, "action": 1, "incomplete": 1}
    data = summary.as_json(per_episode=True)
    assert data["episodes"] == 5 and data["failed"] == 4
    assert [e["failure"] for e in data["per_episode"]] == [None, "parse", "grounding", "action", "incomplete"]
    assert data["ci95"][0] <= 40.0 <= data["ci95"][1]


def test_results_rows_carry_intervals_and_old_files_load(tmp_path: Path) -> None:
    old = {"rows": [{"method": "m", "grounding": "gt", "split": "test", "demos": 1, "episodes": 2,
                     "scores": {"packing-shapes": 50.0}}]}  # fmt: skip
    (tmp_path / "results.json").write_text(json.dumps(old))
    assert load_rows(tmp_path)[0].intervals == {}  # written before intervals existed
    summary = summarize([_result(1, 1.0), _result(3, 0.0)]).as_json()
    row = ResultRow("m", "gt", "val", 1, 2, {"packing-shapes": 50.0}, {"packing-shapes": summary},
                    {"split": "val", "first": 1, "last": 3, "count": 2})  # fmt: skip
    rows = record(tmp_path, row)
    assert [r.split for r in rows] == ["test", "val"]
    back = json.loads((tmp_path / "results.json").read_text())["rows"][1]
    assert back["intervals"]["packing-shapes"]["ci95"] == [0.0, 100.0] and back["seeds"]["first"] == 1
    table = markdown(load_rows(tmp_path))
    assert "| 50.0 |" in table and "50.0 [0.0, 100.0]" in table


def test_old_val_episode_logs_start_over(tmp_path: Path) -> None:
    """A val log made when val drew the train words must not be continued: its fingerprint differs."""
    from progport.pipeline.config import RunConfig

    config = RunConfig.build(grounding={"name": "oracle"}, action={"name": "heuristic"})
    assert fingerprint(config, None, "test") == fingerprint(config, None)  # test logs are kept
    assert fingerprint(config, None, "val") != fingerprint(config, None)
    log = EpisodeLog(tmp_path / "episodes-oracle-val.jsonl", fingerprint(config, None))  # the old rule's
    log.add(_result(1, 1.0))
    again = EpisodeLog(tmp_path / "episodes-oracle-val.jsonl", fingerprint(config, None, "val"))
    assert again.get("packing-shapes", 1) is None


def test_chart_draws_intervals_and_its_legend_lists_only_what_is_drawn(tmp_path: Path) -> None:
    from progport.pipeline.experiments.report import ResultRow as Row
    from progport.pipeline.experiments.report import write_chart
    from progport.pipeline.experiments.tables import TABLES

    def row(grounding: str, paper: float | None) -> Row:
        return Row("progport", "single", 100, grounding, "packing-shapes", 50.0, 10, grounding, ("packing-shapes",),
                   "cpu-small", 2, 1.0, 1.0, "m", paper, "gt" if paper is not None else None, "test", 10201,
                   15.0, (20.6, 79.4), 5)  # fmt: skip

    labels = write_chart(
        tmp_path / "a.png", TABLES.get("gt-ablation"), [row("gt", 97.0), row("oracle", None)]
    )
    assert labels == [
        "progport (single, gt), 100 demos (95% interval)",
        "paper: ProgramPort (single, GT), 100 demos",
        "progport (single, oracle), 100 demos (95% interval)",  # no paper number: no paper entry
    ]
    assert (tmp_path / "a.png").read_bytes()[:4] == b"\x89PNG"
