"""Results tables in the layout of the paper's Tables 1-3: task columns, one row per model setting.

Every ``progport eval`` of a run adds (or replaces) one row keyed by (grounding, split) in
``RUN/eval/results.json``; ``results.md`` is regenerated from all rows, so evaluating the same run
with ``--grounding gt`` and ``--grounding oracle`` gives the paper's ground-truth ablation table.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from progport.errors import DataError
from progport.io import jsonfile
from progport.io.atomic import atomic_write_text

RESULTS_JSON = "results.json"
RESULTS_MD = "results.md"


@dataclass(frozen=True)
class ResultRow:
    """Scores (mean reward x100) of one run under one grounding on one split."""

    method: str  # e.g. "progport transporter (multi)"
    grounding: str
    split: str
    demos: int
    episodes: int
    scores: Mapping[str, float]
    # per task: stderr, ci95 [low, high], failed, failures (``stats.EpisodeSummary.as_json``); rows
    # written before intervals were recorded have none
    intervals: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    seeds: Mapping[str, Any] = field(default_factory=dict)  # split, first, last, count (``seed_span``)

    @property
    def key(self) -> str:
        return f"{self.grounding}/{self.split}"


def load_rows(folder: Path) -> list[ResultRow]:
    """Rows recorded so far in ``folder`` (empty when none)."""
    path = folder / RESULTS_JSON
    if not path.exists():
        return []
    try:
        data = jsonfile.loads(path.read_text(), str(path))
        return [_checked(ResultRow(**row)) for row in data["rows"]]
    except (ValueError, KeyError, TypeError) as err:
        raise DataError(f"{path}: not a progport results file ({err})") from None


def _checked(row: ResultRow) -> ResultRow:
    """``row`` read back, its fields of the types written and scores finite in [0, 100] (a hand-edited
    ``"scores": "abc"`` was a TypeError traceback after a whole evaluation, NaN written back as NaN)."""
    for name in ("method", "grounding", "split"):
        if not isinstance(getattr(row, name), str):
            raise ValueError(f"row {row.key!r}: {name} is not a string")
    for name in ("demos", "episodes"):
        value = getattr(row, name)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"row {row.key!r}: {name} {value!r} is not a count")
    if not isinstance(row.scores, dict) or not all(isinstance(task, str) for task in row.scores):
        raise ValueError(f"row {row.key!r}: scores is not an object of task scores")
    for task, score in row.scores.items():
        if isinstance(score, bool) or not isinstance(score, int | float) or not 0 <= score <= 100:
            raise ValueError(f"row {row.key!r}: score {score!r} of {task} is not a number in [0, 100]")
    return row


def markdown(rows: list[ResultRow]) -> str:
    """The table: one column per task, one row per (method, grounding, split); each cell the score and
    its 95% interval (mean +- 1.96 standard errors, ``progport.pipeline.evaluation.stats``)."""
    tasks = sorted({task for row in rows for task in row.scores})
    header = ["Method", "Grounding", "Split", "# demos", "Episodes", *tasks, "Mean"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [_cell(row, t) for t in tasks]
        mean = sum(row.scores.values()) / len(row.scores) if row.scores else 0.0
        lines.append(
            "| "
            + " | ".join(
                [
                    row.method,
                    row.grounding,
                    row.split,
                    str(row.demos),
                    str(row.episodes),
                    *cells,
                    f"{mean:.1f}",
                ]
            )
            + " |"
        )
    return "\n".join(lines) + "\n"


def _cell(row: ResultRow, task: str) -> str:
    """``42.0 [32.3, 51.7]``: the score and its 95% interval (the score alone in older rows)."""
    if task not in row.scores:
        return "-"
    low_high = row.intervals.get(task, {}).get("ci95")
    if not low_high:
        return f"{row.scores[task]:.1f}"
    return f"{row.scores[task]:.1f} [{low_high[0]:.1f}, {low_high[1]:.1f}]"


def record(folder: Path, row: ResultRow) -> list[ResultRow]:
    """Add ``row`` (replacing the row with the same key), rewrite JSON and Markdown atomically."""
    rows = [r for r in load_rows(folder) if r.key != row.key] + [row]
    payload: dict[str, Any] = {
        "rows": [
            asdict(r) | {"scores": dict(r.scores), "intervals": _plain(r.intervals), "seeds": dict(r.seeds)}
            for r in rows
        ]
    }
    atomic_write_text(folder / RESULTS_JSON, jsonfile.dumps(payload, indent=2, sort_keys=True))
    atomic_write_text(folder / RESULTS_MD, markdown(rows))
    return rows


def _plain(intervals: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    return {task: dict(values) for task, values in intervals.items()}
