"""``progport clip eval``: how well a CLIP file grounds, measured through MaskCLIP's own code path.

Two measurements, both with 95% intervals (mean +- 1.96 standard errors):
- on the corpus's held-out shards (images no training step saw): *pointing* (the argmax pixel of a
  region caption's MaskCLIP map lies on that object) and zero-shot classification of each object's
  kind and benchmark colour from its mask-pooled dense features among every kind / colour name (a
  whole object's mask holds its parts' pixels; a part, "tip" or "lighter side", is pointed at only);
- on benchmark scenes of a split (the oracle's episodes on the given seeds): per-concept IoU of the
  MaskCLIP mask thresholded at 0.5, and pointing, for the benchmark's seen and unseen words.
Neither reads anything but pixels to predict; the simulator's masks only score the predictions.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

Log = Callable[[str], None]


def percent_interval(hits: Sequence[float]) -> dict[str, Any]:
    """Mean of 0/1 (or [0, 1]) samples in percent with its 95% interval; None when there are none."""
    from progport.pipeline.evaluation.stats import interval

    if not hits:
        return {"mean": None, "ci95": None, "n": 0}
    spread = interval([100.0 * float(x) for x in hits])
    return {"mean": round(spread.mean, 2), "ci95": [round(spread.low, 2), round(spread.high, 2)], "n": len(hits)}


def grounder_for(checkpoint: Path, image_size: tuple[int, int], device: str) -> Any:
    """A MaskCLIP grounder on the CLIP file at ``image_size`` (rows, cols), as the backend builds one."""
    from progport.backends.grounding.maskclip.config import MaskCLIPConfig
    from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder

    return MaskCLIPGrounder.from_config(MaskCLIPConfig(checkpoint=checkpoint, image_size=image_size, device=device))


def pooled(features: Any, mask: np.ndarray) -> Any:
    """(D,) unit mean of (D, h, w) unit dense features over a full-resolution boolean mask of the image.

    The features are MaskCLIP's (``image_features``), in CLIP's layout: the image transposed
    (``preprocess``), so the mask is transposed the same way before it weighs them.
    """
    import torch
    import torch.nn.functional as F

    layout = np.ascontiguousarray(mask.T, dtype=np.float32)
    weights = F.adaptive_avg_pool2d(torch.from_numpy(layout)[None, None], features.shape[-2:])
    weights = weights[0, 0] / weights.sum().clamp_min(1e-6)
    return F.normalize((features * weights.to(features)).sum(dim=(1, 2)), dim=0)


def corpus_eval(checkpoint: Path, corpus: Path, holdout: int, device: str = "cpu", limit: int = 512) -> dict[str, Any]:
    """Pointing and zero-shot kind/colour accuracy on the first ``limit`` images of the last ``holdout``
    finished shards, split by whether the region's words are unseen in the benchmark."""
    from progport.core.vocabulary import COLORS
    from progport.errors import DataError
    from progport.pipeline.clip.concepts import unseen_in_benchmark
    from progport.pipeline.clip.corpus_format import CorpusReader

    reader = CorpusReader(corpus)
    if holdout > reader.shard_count:  # before: every shard, the training ones among them, scored as held out
        raise DataError(
            f"--holdout {holdout} is more than the {reader.shard_count} finished shard(s) of {corpus}; "
            "give the --holdout the run was pretrained with"
        )
    shards = range(reader.shard_count - holdout, reader.shard_count)
    items = [item for index in shards for item in reader.read_shard(index)][:limit]
    side = reader.manifest.image_size
    grounder = grounder_for(checkpoint, (side, side), device)
    kinds = sorted({r.kind for item in items for r in item.objects if r.part_of is None})
    colours = sorted(COLORS)
    kind_table, colour_table = grounder.text_embeddings(kinds), grounder.text_embeddings(colours)
    found: dict[str, dict[str, list[float]]] = {
        group: {"pointing": [], "kind": [], "colour": []} for group in ("seen", "unseen")
    }
    for item in items:
        features = grounder.image_features([item.image])[0]
        for k, region in enumerate(item.objects, start=1):
            carved = [j for j, r in enumerate(item.objects, start=1) if r.part_of == k - 1]
            mask = np.isin(item.mask, [k, *carved])
            if not mask.any():
                continue
            group = "unseen" if unseen_in_benchmark(region.kind, region.colour) else "seen"
            heat = grounder.ground(item.image, region.caption)
            found[group]["pointing"].append(float(mask.flat[int(np.argmax(heat))]))
            if region.part_of is not None:
                continue
            feature = pooled(features, mask)
            found[group]["kind"].append(float(kinds[int((kind_table @ feature).argmax())] == region.kind))
            if region.colour in COLORS:
                found[group]["colour"].append(float(colours[int((colour_table @ feature).argmax())] == region.colour))
    return {
        "checkpoint": str(checkpoint),
        "corpus": str(corpus),
        "images": len(items),
        "shards": [reader.manifest.shards[i].index for i in shards],
        "kinds": len(kinds),
        **{group: {name: percent_interval(values) for name, values in parts.items()} for group, parts in found.items()},
    }


def scene_eval(
    checkpoint: Path,
    split: str,
    tasks: list[str],
    seeds: list[int],
    out_dir: Path,
    log: Log,
    device: str = "cpu",
    image_size: tuple[int, int] = (160, 320),
) -> dict[str, Any]:
    """Per-concept IoU (mask >= 0.5) and pointing of MaskCLIP on the oracle's episodes of ``tasks`` at
    ``seeds``; a grid of masks goes to ``out_dir``."""
    from progport.backends.grounding.learned.samples import concept_masks
    from progport.core.vocabulary import test_only_words
    from progport.io.atomic import atomic_write_bytes
    from progport.pipeline.evaluation.concept_masks import (
        ConceptScore,
        iou_interval,
        mask_grid_png,
        seeded_observations,
    )

    grounder = grounder_for(checkpoint, image_size, device)
    unseen = test_only_words()
    scores: dict[str, ConceptScore] = {}
    pointing: dict[str, list[float]] = {}
    grid: list[tuple[np.ndarray, list[tuple[str, np.ndarray, float]]]] = []
    count = 0
    log(f"episodes: {', '.join(tasks)} {split} seeds {seeds[0]}..{seeds[-1]} (oracle, played here)")
    for obs, privileged in seeded_observations(tasks, split, seeds):
        truths = concept_masks(privileged)
        shown = []
        for word in sorted(truths):
            heat = grounder.ground(obs.rgb, word)
            predicted, truth = heat >= 0.5, truths[word]
            score = scores.setdefault(word, ConceptScore())
            inter, union = int((predicted & truth).sum()), int((predicted | truth).sum())
            score.intersection += inter
            score.union += union
            score.observations += 1
            score.per_observation.append(inter / union if union else 0.0)
            pointing.setdefault(word, []).append(float(truth.flat[int(np.argmax(heat))]))
            shown.append((word, predicted, score.per_observation[-1]))
        if len(grid) < 8 and count % 3 == 0:
            grid.append((obs.rgb, shown[:5]))
        count += 1
    rows = [
        {"concept": word, "seen": word not in unseen, "iou": round(score.iou, 4), "observations": score.observations,
         **iou_interval(score.per_observation), "pointing": percent_interval(pointing[word])["mean"]}
        for word, score in sorted(scores.items())
    ]  # fmt: skip
    out_dir.mkdir(parents=True, exist_ok=True)
    picture = out_dir / f"maskclip-{split}.png"
    atomic_write_bytes(picture, mask_grid_png(grid, {w for w in scores if w not in unseen}))
    summary: dict[str, Any] = {"checkpoint": str(checkpoint), "split": split, "tasks": tasks, "seeds": seeds,
                               "observations": count, "picture": str(picture)}  # fmt: skip
    for group, keep in (("seen", lambda w: w not in unseen), ("unseen", lambda w: w in unseen)):
        words = [w for w in scores if keep(w)]
        summary[f"{group}_miou"] = percent_interval([scores[w].iou for w in words])
        summary[f"{group}_pointing"] = percent_interval([hit for w in words for hit in pointing[w]])
    summary["concepts"] = rows
    return summary
