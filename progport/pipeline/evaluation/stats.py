"""What every reported score carries: its episode count, a 95% interval and why episodes failed.

The interval is the normal one, mean +- 1.96 standard errors, the standard error being the sample
standard deviation (n - 1 in the denominator) over sqrt(n), clipped to [0, 100]. It is computed from
the episode scores alone (no resampling), so the same episodes always give the same interval; with
one episode there is no standard error (None) and the interval is that episode's score.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from progport.pipeline.rollout.episode import EpisodeResult

Z95 = 1.96  # normal quantile of a two-sided 95% interval
FAILURES = ("parse", "grounding", "action", "incomplete")  # ``EpisodeResult.failure`` values


@dataclass(frozen=True)
class Interval:
    """Mean of scores in percent, its standard error (None below two scores) and 95% interval."""

    mean: float
    stderr: float | None
    low: float
    high: float

    def as_json(self) -> dict[str, Any]:
        """Rounded to 2 decimals, as the scores are."""
        return {
            "stderr": None if self.stderr is None else round(self.stderr, 2),
            "ci95": [round(self.low, 2), round(self.high, 2)],
        }

    def text(self) -> str:
        """E.g. ``42.0 ± 9.7`` (the half-width of the 95% interval); the mean alone without one."""
        if self.stderr is None:
            return f"{self.mean:.1f}"
        return f"{self.mean:.1f} ± {Z95 * self.stderr:.1f}"


def interval(scores: Sequence[float]) -> Interval:
    """The 95% interval of ``scores`` (each in percent); an empty list gives 0 without an error."""
    n = len(scores)
    if n == 0:
        return Interval(0.0, None, 0.0, 0.0)
    mean = math.fsum(scores) / n
    if n < 2:
        return Interval(mean, None, mean, mean)
    variance = math.fsum((s - mean) ** 2 for s in scores) / (n - 1)
    stderr = math.sqrt(variance / n)
    return Interval(mean, stderr, max(0.0, mean - Z95 * stderr), min(100.0, mean + Z95 * stderr))


@dataclass(frozen=True)
class EpisodeSummary:
    """The episodes of one task under one setting: count, interval, failures and per-episode scores."""

    episodes: int
    interval: Interval
    failures: dict[str, int] = field(default_factory=dict)
    per_episode: tuple[dict[str, Any], ...] = ()

    def as_json(self, per_episode: bool = False) -> dict[str, Any]:
        """Count, standard error, interval and failed episodes by reason (and, asked for, each episode)."""
        out: dict[str, Any] = {"episodes": self.episodes, **self.interval.as_json()}
        out["failed"] = sum(self.failures.values())
        out["failures"] = dict(self.failures)
        if per_episode:
            out["per_episode"] = list(self.per_episode)
        return out


def summarize(results: Sequence[EpisodeResult]) -> EpisodeSummary:
    """Summary of ``results`` (in seed order): scores in percent, failures by ``EpisodeResult.failure``."""
    failures = dict.fromkeys(FAILURES, 0)
    rows = []
    for result in results:
        reason = result.failure
        if reason is not None:
            failures[reason] += 1
        rows.append(
            {
                "seed": result.seed,
                "score": round(100.0 * result.reward, 2),
                "steps": result.steps,
                "failure": reason,
            }
        )
    scores = [100.0 * r.reward for r in results]
    return EpisodeSummary(len(results), interval(scores), failures, tuple(rows))
