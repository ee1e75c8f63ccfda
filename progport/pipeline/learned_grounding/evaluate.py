"""``progport grounding eval``: per-concept IoU of a learned grounding on demonstrations of a split.

Every concept word present in an observation is grounded from pixels and thresholded at 0.5; IoU is
accumulated over all observations (intersection over union of the pixel sums). Words the checkpoint
was not trained on are *unseen*: for each, its nearest seen words by text embedding, and the scene
concept its prediction overlaps most (what the model actually grounds), are reported.

Each concept also gets a 95% interval whose unit is one observation: the concept's IoU in each
observation that shows it is a sample, and the interval is their mean +- 1.96 standard errors
(``progport.pipeline.evaluation.stats.interval``; ``iou_mean``, ``iou_stderr``, ``iou_ci95``). The
pooled ``iou`` above weights observations by their pixel counts, so it can lie off the interval's
centre. ``seen_miou`` and ``unseen_miou``, means over concepts, carry ``seen_miou_ci95`` and
``unseen_miou_ci95``, whose unit is one concept (``miou_interval_unit``). With a first seed
the episodes are the oracle's on ``episode_seeds(split, n, seed)`` (played
here, every one kept); without, the first ``n`` demonstrations of the split's demos folder.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from progport.pipeline.evaluation.concept_masks import (
    GRID_CONCEPTS,
    GRID_ROWS,
    ConceptScore,
    iou_interval,
    mask_grid_png,
    mean_iou,
    miou_interval,
    seeded_observations,
)

Log = Callable[[str], None]
__all__ = [  # the shared helpers stay importable from here (progport.pipeline.grounding.evaluate's names)
    "GRID_CONCEPTS", "GRID_ROWS", "ConceptScore", "Log", "grounding_eval", "iou_interval", "mask_grid_png",
    "miou_interval", "seeded_observations",
]  # fmt: skip


def grounding_eval(
    checkpoint: Path | None,
    split: str,
    tasks: list[str] | None,
    episodes: int,
    data_dir: Path,
    out_dir: Path,
    device: str,
    log: Log,
    first_seed: int | None = None,
) -> dict[str, Any]:
    """Score the checkpoint (None: the shipped one) on ``episodes`` demos per task (from ``first_seed``,
    a seed of ``split``, when given: the oracle's episodes on those seeds); write the mask grid."""
    from progport.backends.grounding.learned.backend import LearnedOptions
    from progport.backends.grounding.learned.grounder import LearnedGrounder
    from progport.backends.grounding.learned.samples import concept_masks
    from progport.backends.text.concepts import concept_phrase
    from progport.io.atomic import atomic_write_bytes
    from progport.pipeline.learned_grounding.train import demo_observations
    from progport.pipeline.training.demos_source import demo_provenance, ensure_demos
    from progport.tasks.registry import get_task
    from progport.tasks.seeds import episode_seeds, seed_span

    grounder = LearnedGrounder.from_options(LearnedOptions(checkpoint=checkpoint, device=device))
    metadata = grounder.metadata
    seen = set(metadata.get("vocabulary", []))
    chosen = (
        tasks if tasks is not None else [t for t in metadata.get("tasks", []) if split in get_task(t).splits]
    )
    if first_seed is not None:
        seeds = episode_seeds(split, episodes, first_seed)
        log(f"episodes: {', '.join(chosen)} {split} seeds {seeds[0]}..{seeds[-1]} (oracle, played here)")
        observations = seeded_observations(chosen, split, seeds)
        used = {task: seed_span(seeds) for task in chosen}
    else:
        folders = []
        for task in chosen:
            log(f"demos: {task} {split} x{episodes} in {data_dir}")
            folders.append(ensure_demos(task, episodes, data_dir, split=split)[0])
        observations = demo_observations(folders, episodes)
        used = demo_provenance(chosen, folders, episodes, split)["seeds"]
    scores: dict[str, ConceptScore] = {}
    grid: list[tuple[np.ndarray, list[tuple[str, np.ndarray, float]]]] = []
    count = 0
    for obs, privileged in observations:
        truths = concept_masks(privileged)
        words = sorted(truths)
        predictions = grounder.ground_many(obs, words) >= 0.5 if words else np.zeros((0, 1, 1), dtype=bool)
        shown = []
        for word, predicted in zip(words, predictions, strict=True):
            truth = truths[word]
            score = scores.setdefault(word, ConceptScore())
            inter, union = int((predicted & truth).sum()), int((predicted | truth).sum())
            score.intersection += inter
            score.union += union
            score.observations += 1
            if word not in seen:
                overlap = {other: (predicted & mask).sum() / max(1, (predicted | mask).sum())
                           for other, mask in truths.items() if not np.array_equal(mask, truth)}  # fmt: skip
                best = max(overlap, key=lambda w: overlap[w]) if overlap else None
                score.grounded_as[best if best is not None and overlap[best] > 0 else "(nothing)"] += 1
            score.per_observation.append(inter / union if union else 0.0)
            shown.append((word, predicted, score.per_observation[-1]))
        if len(grid) < GRID_ROWS and count % 3 == 0:
            grid.append((obs.rgb, shown[:GRID_CONCEPTS]))
        count += 1
    seen_words = sorted(w for w in scores if w in seen)
    unseen_words = sorted(w for w in scores if w not in seen)
    seen_table = grounder.embedder([concept_phrase(w) for w in sorted(seen)]) if seen else np.zeros((0, 1))
    seen_list = sorted(seen)
    rows = []
    for word in sorted(scores):
        score = scores[word]
        row: dict[str, Any] = {"concept": word, "seen": word in seen, "iou": round(score.iou, 4),
                               "observations": score.observations,
                               **iou_interval(score.per_observation)}  # fmt: skip
        if word not in seen and seen_list:
            similarity = seen_table @ grounder.embedder([word])[0]
            order = np.argsort(-similarity)[:3]
            row["nearest_seen"] = [[seen_list[i], round(float(similarity[i]), 3)] for i in order]
            row["grounded_as"] = score.grounded_as.most_common(3)
        rows.append(row)
    out_dir.mkdir(parents=True, exist_ok=True)
    picture = out_dir / f"masks-{split}.png"
    atomic_write_bytes(picture, mask_grid_png(grid, seen))
    return {
        "checkpoint": str(grounder.path),
        "split": split,
        "tasks": chosen,
        "episodes": episodes,
        "seeds": used,
        "interval_unit": "observation",
        "observations": count,
        "seen_miou": mean_iou([scores[w].iou for w in seen_words]),
        "unseen_miou": mean_iou([scores[w].iou for w in unseen_words]),
        "seen_miou_ci95": miou_interval([scores[w].iou for w in seen_words]),
        "unseen_miou_ci95": miou_interval([scores[w].iou for w in unseen_words]),
        "miou_interval_unit": "concept",
        "seen_concepts": len(seen_words),
        "unseen_concepts": len(unseen_words),
        "concepts": rows,
        "picture": str(picture),
    }
