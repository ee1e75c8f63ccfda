"""``results.json`` read back by ``progport eval`` is checked (issue 27, more of item 15's kind): a
hand-edited file was a TypeError traceback after the whole evaluation, and NaN went back out as NaN."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from progport.errors import DataError
from progport.pipeline.evaluation.table import ResultRow, load_rows, record

GOOD = {"method": "m", "grounding": "gt", "split": "test", "demos": 1, "episodes": 2, "scores": {"a": 50.0}}


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"scores": "abc"}, "scores is not an object of task scores"),
        ({"scores": {"a": float("nan")}}, r"score nan of a is not a number in \[0, 100\]"),
        ({"scores": {"a": 1e308}}, r"score 1e\+308 of a is not a number in \[0, 100\]"),
        ({"scores": {"a": "50"}}, r"score '50' of a is not a number"),
        ({"episodes": -1}, "episodes -1 is not a count"),
        ({"demos": 1.5}, "demos 1.5 is not a count"),
        ({"method": 3}, "method is not a string"),
    ],
)
def test_a_damaged_row_is_one_error_naming_the_file(tmp_path: Path, change: dict[str, object], message: str) -> None:
    (tmp_path / "results.json").write_text(json.dumps({"rows": [GOOD | change]}))
    with pytest.raises(DataError, match=rf"results\.json: not a progport results file \(row 'gt/test': {message}"):
        load_rows(tmp_path)


def test_good_rows_round_trip(tmp_path: Path) -> None:
    record(tmp_path, ResultRow(**GOOD))  # type: ignore[arg-type]
    (row,) = load_rows(tmp_path)
    assert (row.scores, row.episodes) == ({"a": 50.0}, 2)


def test_eval_refuses_a_damaged_results_file_before_any_work(tmp_path: Path) -> None:
    out = tmp_path / "eval"
    out.mkdir()
    (out / "results.json").write_text(json.dumps({"rows": [GOOD | {"scores": "abc"}]}))
    done = subprocess.run(
        [sys.executable, "-m", "progport.cli", "eval", str(tmp_path / "no-such-run"), "--out", str(out)],
        capture_output=True, text=True, timeout=300, check=False,
        env={"PROGPORT_CACHE": str(tmp_path / "cache"), "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert done.returncode == 2, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "results.json: not a progport results file" in lines[0], done.stderr
