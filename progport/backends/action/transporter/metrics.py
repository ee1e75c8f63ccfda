"""A Transporter run's ``metrics.csv``: one row per logged iteration, appended whole and fsynced.

Rows are appended as single whole lines (``progport.io.atomic.append_line``), so a crash tears at
most the last one; ``read_metrics`` leaves such a torn line out, and a resumed run rewrites the file
atomically with the rows up to its checkpoint (``write_metrics``).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from progport.errors import DataError
from progport.io.atomic import append_line, atomic_write_text

METRICS_FILE = "metrics.csv"
METRIC_FIELDS = ("iteration", "loss", "pick_loss", "place_loss", "lr", "elapsed_s")


def read_metrics(path: Path) -> list[dict[str, float]]:
    """The rows of a ``metrics.csv``; a last line without its newline (torn by a crash) is left out.

    Any other damage (a wrong header, a row that is not six numbers) is a DataError naming the file
    and line: those rows were written whole, so something else changed the file.
    """
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"{path}: unreadable metrics file ({err})") from None
    lines = text.split("\n")
    lines.pop()  # "" after the final newline, or the torn remainder of an interrupted append
    if not lines:
        return []
    if tuple(lines[0].split(",")) != METRIC_FIELDS:
        raise DataError(f"{path}:1: not a metrics header (expected {','.join(METRIC_FIELDS)})")
    rows = []
    for number, line in enumerate(lines[1:], start=2):
        values = line.split(",")
        try:
            if len(values) != len(METRIC_FIELDS):
                raise ValueError(f"{len(values)} fields")
            row = dict(zip(METRIC_FIELDS, map(float, values), strict=True))
            if not math.isfinite(row["iteration"]) or row["iteration"] != int(row["iteration"]):
                raise ValueError("the iteration is not a whole number")
        except ValueError as err:
            raise DataError(
                f"{path}:{number}: malformed metrics row {line!r} ({err}); fix or delete that line"
            ) from None
        rows.append(row)
    return rows


def write_metrics(path: Path, rows: list[dict[str, float]]) -> None:
    """Write the header and ``rows`` as the whole file, atomically (a fresh run, or a resume's rows so far)."""
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=METRIC_FIELDS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(format_row(row) for row in rows)
    atomic_write_text(path, text.getvalue())


def append_metrics(path: Path, row: dict[str, float]) -> None:
    """Append one row as a single write of a whole line, then fsync (a full disk names the file)."""
    text = io.StringIO()
    csv.DictWriter(text, fieldnames=METRIC_FIELDS, lineterminator="\n").writerow(format_row(row))
    append_line(path, text.getvalue().encode())


def format_row(row: dict[str, float]) -> dict[str, str]:
    """A row as written: the iteration a whole number, every other value ``repr`` of its float (exact)."""
    return {
        "iteration": str(int(row["iteration"])),
        **{k: repr(float(row[k])) for k in METRIC_FIELDS if k != "iteration"},
    }
