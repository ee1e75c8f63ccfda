"""Per-concept scores of any grounding's masks: IoU sums and intervals, the oracle's observations of
seeded episodes, and a grid picture of masks.

Shared by ``progport grounding eval`` (the learned grounding, ``pipeline.learned_grounding.evaluate``)
and ``progport clip eval`` (MaskCLIP on the stand-in, ``pipeline.clip.evaluate``), so neither
evaluation depends on the other's module.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import numpy as np

GRID_ROWS = 8  # observations a mask grid shows
GRID_CONCEPTS = 5  # concepts per observation in a mask grid


@dataclass
class ConceptScore:
    """Running IoU sums of one concept word."""

    intersection: int = 0
    union: int = 0
    observations: int = 0
    grounded_as: Counter[str] = field(default_factory=Counter)
    per_observation: list[float] = field(default_factory=list)  # the interval's samples

    @property
    def iou(self) -> float:
        return self.intersection / self.union if self.union else 0.0


def mean_iou(values: list[float]) -> float | None:
    """The mean of IoUs (or of pooled IoUs over concepts), 4 decimals; None for none."""
    return round(float(np.mean(values)), 4) if values else None


def iou_interval(ious: list[float]) -> dict[str, Any]:
    """Mean, standard error and 95% interval of per-observation IoUs (in [0, 1]), 4 decimals."""
    from progport.pipeline.evaluation.stats import interval

    spread = interval([100.0 * x for x in ious])  # the helper works in percent, clipped to [0, 100]
    return {
        "iou_mean": round(spread.mean / 100.0, 4),
        "iou_stderr": None if spread.stderr is None else round(spread.stderr / 100.0, 4),
        "iou_ci95": [round(spread.low / 100.0, 4), round(spread.high / 100.0, 4)],
    }


def miou_interval(ious: list[float]) -> list[float] | None:
    """The 95% interval of a mean IoU over concepts, each concept's pooled IoU one sample (``iou_interval``:
    mean +- 1.96 standard errors, in [0, 1]); None without a concept, as the mean is."""
    return iou_interval(ious)["iou_ci95"] if ious else None


def seeded_observations(tasks: list[str], split: str, seeds: list[int]) -> Iterator[Any]:
    """(Observation, Privileged) of every step of the oracle's episode on each seed, task by task."""
    from progport.tasks.demonstrator_run import run_demonstrator
    from progport.tasks.env import TabletopEnv

    for task in tasks:
        env = TabletopEnv(task, split=split)
        try:
            for seed in seeds:
                episode = run_demonstrator(env, seed, record=True).episode
                assert episode is not None  # record=True always gives one
                for t in range(episode.steps):
                    yield episode.observation(t), episode.privileged(t)
        finally:
            env.close()


def mask_grid_png(
    rows: list[tuple[np.ndarray, list[tuple[str, np.ndarray, float]]]], seen: set[str]
) -> bytes:
    """One row per observation: the colour heightmap, then each concept's predicted mask over it."""
    import io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    columns = 1 + GRID_CONCEPTS
    figure = Figure(figsize=(1.6 * columns, 3.0 * max(1, len(rows))), dpi=80)
    FigureCanvasAgg(figure)
    for r, (rgb, concepts) in enumerate(rows):
        axes = figure.add_subplot(len(rows), columns, r * columns + 1)
        axes.imshow(rgb)
        axes.set_axis_off()
        axes.set_title("observation", fontsize=8)
        for c, (word, mask, iou) in enumerate(concepts):
            axes = figure.add_subplot(len(rows), columns, r * columns + 2 + c)
            overlay = rgb.astype(np.float32) * 0.35
            overlay[mask] = [255.0, 40.0, 40.0]
            axes.imshow(overlay.astype(np.uint8))
            axes.set_axis_off()
            tag = "seen" if word in seen else "UNSEEN"
            axes.set_title(f"{word} ({tag})\nIoU {iou:.2f}", fontsize=7)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
