"""The paper's published numbers (``paper_numbers.json``, copied from Tables 1-3 and 6) to sit beside ours."""

from __future__ import annotations

import json
from dataclasses import dataclass
from importlib import resources
from typing import Any

from progport.errors import DataError

FILE = "paper_numbers.json"


@dataclass(frozen=True)
class PaperNumbers:
    """Scores keyed by (table, method, setting, supervision, demos, task); '*'/0 = not stated."""

    tables: dict[str, str]  # experiment table -> the paper's table name
    notes: dict[str, str]
    scores: dict[tuple[str, str, str, str, int, str], float]

    def lookup(
        self, table: str, method: str, setting: str, supervision: str, demos: int, task: str
    ) -> float | None:
        """The paper's score for this cell, falling back to a row that states no setting/demos."""
        for key in (
            (table, method, setting, supervision, demos, task),
            (table, method, "*", supervision, 0, task),
        ):
            if key in self.scores:
                return self.scores[key]
        return None


def paper_numbers() -> PaperNumbers:
    """The shipped numbers."""
    text = resources.files(__package__).joinpath(FILE).read_text(encoding="utf-8")
    try:
        data: dict[str, Any] = json.loads(text)
        scores = {
            (r["table"], r["method"], r["setting"], r["supervision"], int(r["demos"]), r["task"]): float(
                r["score"]
            )
            for r in data["rows"]
        }
        return PaperNumbers(dict(data["tables"]), dict(data["notes"]), scores)
    except (ValueError, KeyError, TypeError) as err:
        raise DataError(f"{FILE}: damaged paper numbers ({err})") from None
