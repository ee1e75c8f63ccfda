"""Finished evaluation episodes on disk, one JSON line each, so a killed ``progport eval`` resumes.

``EVAL/episodes-<grounding>-<split>.jsonl`` starts with a header line holding a fingerprint of what
is evaluated (the run configuration less its episode count, and what the checkpoint holds), then one
line per finished episode, appended as a whole line and fsynced as each episode finishes
(on whichever worker it ran). A rerun with the same fingerprint takes the episodes recorded there
instead of playing them again; a different fingerprint (another checkpoint, grounding, lexicon)
starts the file over. The fingerprint names no location: the configuration's paths (checkpoint
folder, lexicon, CLIP weights) count by what they hold (``portable.py``), so a copied or moved
output folder resumes. A sealed checkpoint counts by its tensors and header less its provenance
(trained_on, selected_by, notes), not by its bytes, so re-stamping a model's provenance resumes its
logs (issue 28); any other file (plain CLIP weights, a lexicon) by its SHA-256. Logs fingerprinted
the ways before (every file by its bytes; before that, paths by their absolute location) are still
taken where what they name is unchanged, and their header rewritten. A torn last line (a crash
mid-append) is dropped; any other damage, a reward outside [0, 1] or a count below 0 included,
is a DataError naming the file and line.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from progport.core.vocabulary import follows_new_rule
from progport.errors import DataError
from progport.io import jsonfile
from progport.io.atomic import append_line, atomic_write_text, sha256_bytes
from progport.pipeline.config import RunConfig
from progport.pipeline.evaluation.portable import file_content, portable_paths
from progport.pipeline.rollout.episode import EpisodeResult

FORMAT = "progport-eval-episodes"
VERSION = 1


def log_name(grounding: str, split: str) -> str:
    """File name of the episode log of one (grounding, split) evaluation."""
    return f"episodes-{grounding}-{split}.jsonl"


# raised when a default changes what a policy does with the same checkpoint and options, so that an
# evaluation never continues a log its episodes would not reproduce (2: sub-pixel place decoding;
# 3: the transporter's footprint fit for "pack")
POLICY_REVISION = 3


def fingerprint(
    config: RunConfig,
    checkpoint: Path | None,
    split: str | None = None,
    portable: bool = True,
    by_bytes: bool = False,
) -> str:
    """SHA-256 over the configuration (less the episode count and env), what the checkpoint holds and
    ``POLICY_REVISION``; for a split whose words CLIPort's rule changed (val) or added (heldout), the
    rule too, so that a log of the old val split (train words) starts over. Paths and the checkpoint
    count by what they hold for the policy (``portable.file_content``: a sealed checkpoint by its
    tensors and header less provenance). ``by_bytes``: every file by its SHA-256 (the mark of logs
    written before issue 28); ``portable=False``: paths by their location too (the mark before that)."""
    by_bytes = by_bytes or not portable
    what: dict[str, Any] = {
        k: v for k, v in config.model_dump(mode="json").items() if k not in ("episodes", "env")
    }
    if portable:
        what = portable_paths(what, by_bytes)
    what["policy_revision"] = POLICY_REVISION
    if split is not None and follows_new_rule(split):
        what["split_rule"] = "cliport"
    if checkpoint is not None:
        held = file_content(checkpoint, by_bytes) if checkpoint.is_file() else {"sha256": None}
        if set(held) == {"sha256"}:  # a file by its bytes: the key marks before issue 28 had
            what["checkpoint_sha256"] = held["sha256"]
        else:
            what["checkpoint"] = held
    return sha256_bytes(json.dumps(what, sort_keys=True).encode())


def fingerprints(
    config: RunConfig, checkpoint: Path | None, split: str | None = None
) -> tuple[str, tuple[str, ...]]:
    """The log's mark of an evaluation and the marks logs written before it carry (every file by its
    bytes; paths by location): ``EpisodeLog(path, *fingerprints(...))`` resumes all of them."""
    return fingerprint(config, checkpoint, split), (
        fingerprint(config, checkpoint, split, by_bytes=True),
        fingerprint(config, checkpoint, split, portable=False),
    )


def _record(result: EpisodeResult) -> dict[str, Any]:
    return {
        "task": result.task,
        "split": result.split,
        "seed": result.seed,
        "reward": result.reward,
        "steps": result.steps,
        "parse_failures": result.parse_failures,
        "execution_failures": result.execution_failures,
        "action_failures": result.action_failures,
        "errors": list(result.errors),
    }


REWARD_SLACK = 1e-6  # a total of partial rewards may exceed 1 by rounding


def _count(row: dict[str, Any], key: str) -> int:
    value = row[key]
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{key} {value!r} is not a count (an integer >= 0)")
    return value


def _result(row: Any) -> EpisodeResult:
    if not isinstance(row, dict):
        raise ValueError("not a JSON object")
    raw = row["reward"]
    if isinstance(raw, bool) or not isinstance(raw, int | float):
        raise ValueError(f"reward {raw!r} is not a number")
    reward = float(raw)
    if not math.isfinite(reward) or not -REWARD_SLACK <= reward <= 1 + REWARD_SLACK:
        raise ValueError(f"reward {reward} is outside [0, 1]")
    for key in ("task", "split"):
        if not isinstance(row[key], str):
            raise ValueError(f"{key} {row[key]!r} is not a string")
    if not isinstance(row["errors"], list) or not all(isinstance(e, str) for e in row["errors"]):
        raise ValueError("errors is not a list of strings")
    for key in ("seed", "steps", "parse_failures", "execution_failures"):
        _count(row, key)
    return EpisodeResult(
        task=str(row["task"]),
        split=str(row["split"]),
        seed=int(row["seed"]),
        reward=reward,
        steps=int(row["steps"]),
        parse_failures=int(row["parse_failures"]),
        execution_failures=int(row["execution_failures"]),
        action_failures=int(row.get("action_failures", 0)),
        errors=tuple(str(e) for e in row["errors"]),
    )


class EpisodeLog:
    """The finished episodes of one evaluation (see the module docstring)."""

    def __init__(self, path: Path, mark: str, legacy: str | tuple[str, ...] | None = None) -> None:
        self.path = path
        self.fingerprint = mark
        self.results: dict[tuple[str, int], EpisodeResult] = {}
        self.header = {"format": FORMAT, "version": VERSION, "fingerprint": mark}
        marks = (legacy,) if isinstance(legacy, str) else legacy or ()
        if not self._load(self.header, [{**self.header, "fingerprint": old} for old in marks]):
            atomic_write_text(path, jsonfile.dumps(self.header) + "\n")

    def _load(self, header: dict[str, Any], legacy: list[dict[str, Any]] | None = None) -> bool:
        """Read the recorded episodes; False when there is no file or it belongs to something else
        (``legacy``: headers of the same evaluation fingerprinted the old ways, taken and rewritten)."""
        try:
            text = self.path.read_bytes().decode("utf-8")
        except FileNotFoundError:
            return False
        except (OSError, UnicodeDecodeError) as err:
            raise DataError(f"{self.path}: unreadable episode log ({err}); delete it to start over") from None
        lines = text.split("\n")
        lines.pop()  # "" after the final newline, or the torn remainder of an interrupted append
        try:
            first = jsonfile.loads(lines[0], f"{self.path}:1") if lines else None
        except ValueError:
            first = None
        if first != header and first not in (legacy or []):
            return False  # another model, grounding or lexicon (or a foreign file): start over
        for number, line in enumerate(lines[1:], start=2):
            try:
                result = _result(jsonfile.loads(line, f"{self.path}:{number}"))
            except (ValueError, KeyError, TypeError) as err:
                raise DataError(
                    f"{self.path}:{number}: malformed episode record ({err}); delete the file to start over"
                ) from None
            self.results[(result.task, result.seed)] = result
        if not text.endswith("\n") or first != header:  # drop a torn line for good; the new header
            self._rewrite()
        return True

    def _rewrite(self) -> None:
        lines = [jsonfile.dumps(self.header), *(jsonfile.dumps(_record(r)) for r in self.results.values())]
        atomic_write_text(self.path, "\n".join(lines) + "\n")

    def get(self, task: str, seed: int) -> EpisodeResult | None:
        """The recorded result of ``task``'s episode ``seed`` (None: not played yet)."""
        return self.results.get((task, seed))

    def add(self, result: EpisodeResult) -> None:
        """Record ``result``: one whole line appended and fsynced (a crash tears at most that line)."""
        self.results[(result.task, result.seed)] = result
        data = (jsonfile.dumps(_record(result)) + "\n").encode()
        append_line(self.path, data)  # a full disk names the file and leaves no torn line
