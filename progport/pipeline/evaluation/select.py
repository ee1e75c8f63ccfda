"""Choose among candidate checkpoints or backend options by their scores on val, never on test.

``progport select`` plays every candidate (a run configuration with a label) on the same val
episodes of the same tasks, and picks the highest mean score over the tasks (ties: the first
listed). The choice, every candidate's scores with their 95% intervals and the seeds are written to
``OUT/selection.json`` and ``OUT/selection.md``; ``selected_by`` (split, seeds, score, candidates)
is what a stamped checkpoint carries in its metadata (``progport model info`` shows it).
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from progport.backends.action.transporter.model_io import resolve_checkpoint
from progport.errors import ConfigError
from progport.io.atomic import atomic_write_text
from progport.pipeline.config import RunConfig
from progport.pipeline.evaluation.episode_log import EpisodeLog, fingerprints, log_name
from progport.pipeline.evaluation.evaluate import evaluate_episodes
from progport.pipeline.evaluation.stats import EpisodeSummary, summarize
from progport.pipeline.rollout.build import build_policy
from progport.pipeline.rollout.episode import score
from progport.runners import WorkPool
from progport.tasks.seeds import episode_seeds, seed_span

FORMAT = "progport-selection"
SELECTION_SPLITS = ("val",)  # selection reads val only: test reports, heldout compares seen words


@dataclass(frozen=True)
class Candidate:
    """One option to choose: a label (shown and recorded), its run configuration, what it varies."""

    label: str
    config: RunConfig
    describes: dict[str, Any]  # e.g. {"checkpoint": "runs/a", "grounding_options": ["snap=false"]}


@dataclass(frozen=True)
class Scored:
    """A candidate's score (mean reward x100) per task, its summaries and its mean over the tasks."""

    candidate: Candidate
    scores: dict[str, float]
    summaries: dict[str, EpisodeSummary]

    @property
    def mean(self) -> float:
        return round(sum(self.scores.values()) / len(self.scores), 2) if self.scores else 0.0


def check_selection_split(split: str) -> None:
    """Refuse selecting on any split but val (one ConfigError line)."""
    if split not in SELECTION_SPLITS:
        raise ConfigError(
            f"--split {split}: selection runs on val only (test seeds report numbers, nothing is chosen "
            "on them; heldout compares seen words); see docs/benchmark.md"
        )


def candidate_log(out: Path, index: int, candidate: Candidate, split: str, checkpoint: Path | None) -> EpisodeLog:
    """The resumable episode log of candidate number ``index`` under ``OUT/candidates/``: a rerun of the
    same selection plays only the episodes not yet recorded (its fingerprint is the candidate's
    configuration and the bytes of the ``checkpoint`` its action module loaded, as for ``progport eval``)."""
    column = candidate.config.grounding.name if candidate.config.grounding is not None else "none"
    folder = out / "candidates" / f"{index:02d}"
    resolved = resolve_checkpoint(checkpoint) if checkpoint is not None else None
    return EpisodeLog(folder / log_name(column, split), *fingerprints(candidate.config, resolved, split))


def select(
    candidates: Sequence[Candidate],
    tasks: Sequence[str],
    split: str,
    episodes: int,
    first_seed: int | None = None,
    on_score: Callable[[Scored], None] | None = None,
    *,
    pool: WorkPool[Any, Any] | None = None,
    logs: Callable[[int, Candidate, Path | None], EpisodeLog] | None = None,
    on_episode: Callable[[int, str], None] | None = None,
    threads: int | None = None,
) -> tuple[Scored, list[Scored]]:
    """Play every candidate on the same ``episodes`` seeds of ``split`` for each task; (best, all).

    Episodes run on ``pool`` (default: this process); ``logs(i, candidate, checkpoint)`` gives
    candidate ``i``'s episode log (``checkpoint``: the file its action module loaded, if any) (recorded as they finish, so a killed selection resumes); ``on_episode(i, task)`` is
    called as each episode of candidate ``i`` arrives (for a progress bar).
    """
    check_selection_split(split)
    if not candidates:
        raise ConfigError("no candidates to select from")
    labels = [c.label for c in candidates]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"candidates named twice: {sorted({x for x in labels if labels.count(x) > 1})}")
    episode_seeds(split, episodes, first_seed)  # a seed of another split: refused before any work
    scored = []
    for index, candidate in enumerate(candidates):
        hook = (lambda task, _result, i=index: on_episode(i, task)) if on_episode is not None else None
        policy = build_policy(candidate.config)
        loaded = policy.action.checkpoint
        played = evaluate_episodes(
            policy,
            candidate.config,
            tasks,
            split,
            episodes,
            hook,
            pool=pool,
            log=logs(index, candidate, loaded) if logs is not None else None,
            threads=threads,
            first_seed=first_seed,
        )
        result = Scored(
            candidate,
            {task: round(score(results), 2) for task, results in played.items()},
            {task: summarize(results) for task, results in played.items()},
        )
        scored.append(result)
        if on_score is not None:
            on_score(result)
    best = max(scored, key=lambda s: s.mean)  # max keeps the first of equal means
    return best, scored


def selected_by(
    best: Scored, scored: Sequence[Scored], tasks: Sequence[str], seeds: list[int]
) -> dict[str, Any]:
    """The provenance record of the choice (stamped into a selected checkpoint's metadata)."""
    return {
        "split": seed_span(seeds)["split"],
        "seeds": seed_span(seeds),
        "tasks": list(tasks),
        "score": best.mean,
        "scores": dict(best.scores),
        "candidate": best.candidate.label,
        "candidates": [s.candidate.label for s in scored],
    }


def write_selection(
    out: Path,
    best: Scored,
    scored: Sequence[Scored],
    tasks: Sequence[str],
    split: str,
    episodes: int,
    first_seed: int | None,
    command: str = "",
) -> dict[str, Any]:
    """Write ``selection.json`` and ``selection.md`` atomically; returns the JSON payload."""
    seeds = episode_seeds(split, episodes, first_seed)
    payload = {
        "format": FORMAT,
        "version": 1,
        "command": command,
        "split": split,
        "episodes": episodes,
        "seeds": seed_span(seeds),
        "tasks": list(tasks),
        "chosen": best.candidate.label,
        "chosen_describes": best.candidate.describes,
        "score": best.mean,
        "selected_by": selected_by(best, scored, tasks, seeds),
        "candidates": [
            {
                "label": s.candidate.label,
                "describes": s.candidate.describes,
                "mean": s.mean,
                "scores": s.scores,
                "intervals": {task: summary.as_json() for task, summary in s.summaries.items()},
            }
            for s in scored
        ],
    }
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out / "selection.json", json.dumps(payload, indent=1) + "\n")
    atomic_write_text(out / "selection.md", markdown(payload))
    return payload


def markdown(payload: dict[str, Any]) -> str:
    """The candidates' val scores (with 95% intervals) per task, the chosen one first in bold."""
    tasks = payload["tasks"]
    span = payload["seeds"]
    lines = [
        f"# Selection on {payload['split']}",
        "",
        f"Command: `{payload['command']}`" if payload["command"] else "",
        "",
        f"{payload['episodes']} episodes per task, seeds {span['first']}-{span['last']} (2 apart); "
        "each cell the mean reward x100 and its 95% interval (mean ± 1.96 standard errors). "
        f"Chosen: **{payload['chosen']}** (mean {payload['score']:.1f}).",
        "",
        "| candidate | " + " | ".join(tasks) + " | mean |",
        "|" + "---|" * (len(tasks) + 2),
    ]
    for row in payload["candidates"]:
        cells = []
        for task in tasks:
            low, high = row["intervals"][task]["ci95"]
            cells.append(f"{row['scores'][task]:.1f} [{low:.1f}, {high:.1f}]")
        name = f"**{row['label']}**" if row["label"] == payload["chosen"] else row["label"]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {row['mean']:.1f} |")
    return "\n".join(lines) + "\n"
