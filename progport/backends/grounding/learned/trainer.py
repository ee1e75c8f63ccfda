"""Training of the learned grounding: BCE + Dice on simulator concept masks, resumable and deterministic.

Every batch is a function of (seed, iteration) alone, so a resumed run draws exactly the batches an
uninterrupted one would; the state file (weights, AdamW, counters, loss history) is written every
``save_every`` steps, at the end, and on the first Ctrl-C or SIGTERM before stopping.
"""

from __future__ import annotations

import hashlib
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import ValidationError

from progport.backends import sealed
from progport.backends.curves import grounding_loss_png
from progport.backends.device import resolve_device
from progport.backends.grounding.learned import checkpoint
from progport.backends.grounding.learned.config import GroundingTrainConfig, NetConfig
from progport.backends.grounding.learned.model import GroundingNet
from progport.backends.grounding.learned.samples import SampleSet
from progport.backends.progress import progress_bar
from progport.backends.text.concepts import concept_phrase
from progport.errors import ConfigError, DataError, DivergedError
from progport.io.atomic import atomic_write_bytes
from progport.signals import GracefulStop

STATE_FILE: Final = "training-state.safetensors"
CURVE_FILE: Final = "loss.png"
Embed = Callable[[Sequence[str]], np.ndarray]


@dataclass(frozen=True)
class GroundingTrainResult:
    """Where the model is, how many iterations it has had, its compute time and its last loss."""

    model_path: Path
    iterations: int
    elapsed_s: float
    last_loss: float | None


@dataclass(frozen=True)
class Batch:
    """Network inputs and targets of one step."""

    rgb: torch.Tensor  # (B, h, w, 3) uint8
    height: torch.Tensor  # (B, h, w)
    text: torch.Tensor  # (B, K, E)
    target: torch.Tensor  # (B, K, h/2, w/2) in [0, 1]
    anchors: tuple[int, ...]  # vocabulary index of each image's first concept


def negative_affinity(table: np.ndarray, temperature: float) -> np.ndarray | None:
    """(V, V) exp(cosine / ``temperature``) of the concept embeddings: how likely word j is drawn as an
    absent negative for anchor i (None at temperature 0: uniformly)."""
    if temperature == 0:
        return None
    unit = table.astype(np.float64) / np.maximum(np.linalg.norm(table, axis=1, keepdims=True), 1e-12)
    cosine = unit @ unit.T
    return np.exp((cosine - cosine.max(axis=1, keepdims=True)) / temperature)


def choose_concepts(
    rng: np.random.Generator,
    anchor: str,
    present: list[str],
    samples: SampleSet,
    config: GroundingTrainConfig,
    closeness: np.ndarray | None = None,
) -> list[str]:
    """``concepts_per_image`` words: ``anchor``, other present ones (rarer ones likelier), then absent ones
    (uniformly, or weighted by ``closeness``: the anchor's row of ``negative_affinity``)."""
    k = config.concepts_per_image
    here = set(present)
    absent = [w for w in samples.vocabulary if w not in here]
    others = [w for w in present if w != anchor]
    take = min(k - 1 - min(config.negatives, len(absent)), len(others))
    weights = np.asarray([samples.rarity[w] for w in others])
    chosen = list(rng.choice(others, size=take, replace=False, p=weights / weights.sum())) if take > 0 else []
    needed = k - 1 - len(chosen)
    negatives: list[str] = []
    if absent and needed:
        if closeness is None:
            negatives = list(rng.choice(absent, size=needed, replace=len(absent) < needed))
        else:
            near = closeness[[samples.index[w] for w in absent]]
            few = bool(np.count_nonzero(near) < needed)  # underflowed weights: draw the near ones again
            negatives = list(rng.choice(absent, size=needed, replace=few, p=near / near.sum()))
    words = [anchor, *(str(w) for w in chosen + negatives)]
    while len(words) < k:  # a scene holding every train concept: repeat present ones
        words.append(present[int(rng.integers(len(present)))])
    return words


def draw_batch(
    samples: SampleSet,
    table: np.ndarray,
    config: GroundingTrainConfig,
    iteration: int,
    affinity: np.ndarray | None = None,
    focus: np.ndarray | None = None,
) -> Batch:
    """The batch of ``iteration`` (seed, iteration and ``focus`` decide it): a concept drawn uniformly (or
    with weights ``focus``), an image holding it, more concepts of that image and absent ones (by
    ``affinity``), random flips."""
    rng = np.random.default_rng([config.seed, iteration])
    blank = np.zeros(samples.target_shape, np.uint8)
    rgbs, heights, texts, targets = [], [], [], []
    chance = None if focus is None else focus / focus.sum()
    anchors = rng.choice(len(samples.vocabulary), size=config.batch_size, p=chance)
    for anchor in anchors:
        word = samples.vocabulary[int(anchor)]
        holders = samples.containing[word]
        i = holders[int(rng.integers(len(holders)))]
        masks = samples.targets[i]
        near = affinity[int(anchor)] if affinity is not None else None
        words = choose_concepts(rng, word, sorted(masks), samples, config, near)
        rgb, height = samples.rgb[i], samples.height[i]
        target = np.stack([masks.get(w, blank) for w in words])
        for axis, flip in enumerate(rng.integers(0, 2, size=2)):
            if flip:
                rgb, height, target = np.flip(rgb, axis), np.flip(height, axis), np.flip(target, axis + 1)
        rgbs.append(rgb)
        heights.append(height)
        texts.append(table[[samples.index[w] for w in words]])
        targets.append(target)
    return Batch(
        torch.from_numpy(np.ascontiguousarray(np.stack(rgbs))),
        torch.from_numpy(np.stack(heights).astype(np.float32)),
        torch.from_numpy(np.stack(texts)),
        torch.from_numpy(np.stack(targets).astype(np.float32) / 255.0),
        tuple(int(a) for a in anchors),
    )


def comparable_train_settings(saved: Any) -> Any:
    """A saved ``GroundingTrainConfig`` dump with newer fields at their defaults and without ``iterations`` (a
    resumed run may go on for more or fewer): what a resume must match."""
    if not isinstance(saved, dict):
        return saved
    try:
        filled = GroundingTrainConfig(**saved).model_dump(mode="json")
    except ValidationError:
        return saved
    return {k: v for k, v in filled.items() if k != "iterations"}


def learning_rate(config: GroundingTrainConfig, iteration: int) -> float:
    """Cosine decay from ``learning_rate`` to 5% of it over ``iterations`` (a function of the step alone)."""
    progress = min(1.0, iteration / max(1, config.iterations))
    return config.learning_rate * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * progress)))


def concept_losses(
    logits: torch.Tensor, target: torch.Tensor, dice_weight: float, positive_weight: float = 1.0
) -> torch.Tensor:
    """(B, K) loss of every concept of every image: its pixels' mean BCE (object pixels weighted
    ``positive_weight``) plus ``dice_weight`` x its soft Dice loss; the training loss is their mean."""
    weight = torch.tensor(positive_weight, device=logits.device)
    bce = F.binary_cross_entropy_with_logits(logits, target, pos_weight=weight, reduction="none")
    probability = torch.sigmoid(logits)
    overlap = (probability * target).sum(dim=(-2, -1))
    total = probability.sum(dim=(-2, -1)) + target.sum(dim=(-2, -1))
    dice = 1.0 - (2.0 * overlap + 1.0) / (total + 1.0)
    return bce.mean(dim=(-2, -1)) + dice_weight * dice


class GroundingTrainer:
    """One run: a ``SampleSet``, the concept embedder, configs and an output folder."""

    def __init__(
        self,
        samples: SampleSet,
        embed: Embed,
        net_config: NetConfig,
        config: GroundingTrainConfig,
        out: Path,
        device: str = "cpu",
        metadata: dict[str, Any] | None = None,
        progress: bool = True,
        init: Path | None = None,
    ) -> None:
        """``init``: a learned-grounding checkpoint whose weights the network starts from (fine-tuning;
        its network settings must equal ``net_config``), with a fresh optimiser and schedule."""
        self.samples, self.config, self.out, self.progress = samples, config, out, progress
        self.device = resolve_device(device)
        self.table = np.asarray(embed(samples.vocabulary), dtype=np.float32)
        phrases = [concept_phrase(w).lower() for w in samples.vocabulary]
        self.embeddings = dict(zip(phrases, self.table, strict=True))  # keyed as ConceptEmbedder looks up
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(config.seed)
            self.net = GroundingNet(net_config).to(self.device)
        start = None if init is None else self._start_from(init, net_config)
        self.affinity = negative_affinity(self.table, config.negative_temperature)
        self.optimizer = torch.optim.AdamW(
            self.net.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay
        )
        self.iteration, self.elapsed_s = 0, 0.0
        self.losses: list[float] = []
        self.word_loss = np.ones(len(samples.vocabulary))  # running loss per anchor word (anchor_focus)
        self.metadata = {**(metadata or {}), "net": net_config.model_dump(mode="json"),
                         "train": config.model_dump(mode="json"), "vocabulary": list(samples.vocabulary),
                         "init": start}  # fmt: skip
        self.stop = GracefulStop()

    def _start_from(self, init: Path, net_config: NetConfig) -> dict[str, str]:
        """Load ``init``'s weights into the network; returns its file and SHA-256 (the run's provenance)."""
        loaded = checkpoint.load_start(init, net_config)
        self.net.load_state_dict(loaded.net.state_dict())
        return {
            "checkpoint": str(loaded.path),
            "sha256": hashlib.sha256(loaded.path.read_bytes()).hexdigest(),
        }

    def resume(self) -> None:
        """Continue from ``out/training-state.safetensors`` (its configs must equal this run's)."""
        path = self.out / STATE_FILE
        tensors, header = sealed.read_tensors(path, checkpoint.FORMAT, "training-state")
        run = sealed.header_dict(header, "run", path)
        saved = {key: run.get(key) for key in ("net", "train", "vocabulary", "init")}
        wanted = {key: self.metadata[key] for key in saved}
        for settings in (saved, wanted):  # a resumed run may go on for more (or fewer, not below done) iterations
            settings["train"] = comparable_train_settings(settings["train"])
        sealed.check_same_run(path, saved, wanted)
        try:
            sealed.restore_training_state(self.net, self.optimizer, tensors, header["optimizer"], self.device)
            self.iteration = int(header["iteration"])
            self.elapsed_s = float(header["elapsed_s"])
            self.losses = [float(v) for v in header["losses"]]
            self.word_loss = np.asarray(header.get("word_loss", self.word_loss), dtype=np.float64)
        except (KeyError, ValueError, TypeError, RuntimeError) as err:
            raise DataError(f"{path}: training state does not fit this run ({err})") from None
        if self.iteration > self.config.iterations:  # as progport train and clip pretrain refuse it
            raise ConfigError(
                f"--resume: {self.out} has done {self.iteration} iterations, more than --iters "
                f"{self.config.iterations} (give --iters {self.iteration} or more)"
            )

    def save_state(self) -> None:
        """Write the state file and the loss curve (atomically; signals wait until both are written)."""
        with self.stop.protect():
            tensors, optim_header = sealed.training_state_tensors(self.net, self.optimizer)
            header = {"run": self.metadata, "optimizer": optim_header, "iteration": self.iteration,
                      "elapsed_s": self.elapsed_s, "losses": self.losses,
                      "word_loss": self.word_loss.tolist()}  # fmt: skip
            sealed.write_tensors(self.out / STATE_FILE, tensors, checkpoint.FORMAT, "training-state", header)
            atomic_write_bytes(self.out / CURVE_FILE, grounding_loss_png(self.losses))

    def step(self) -> float:
        """One optimisation step on the batch of the current iteration; returns its loss."""
        focus = self.word_loss**self.config.anchor_focus if self.config.anchor_focus else None
        batch = draw_batch(self.samples, self.table, self.config, self.iteration, self.affinity, focus)
        for group in self.optimizer.param_groups:
            group["lr"] = learning_rate(self.config, self.iteration)
        self.net.train()
        image = self.net.inputs(batch.rgb.to(self.device), batch.height.to(self.device))
        logits = self.net(image, batch.text.to(self.device))
        losses = concept_losses(
            logits, batch.target.to(self.device), self.config.dice_weight, self.config.positive_weight
        )
        loss = losses.mean()
        if not bool(torch.isfinite(loss.detach())):  # before the update: the weights stay finite
            raise DivergedError.at(float(loss.detach()), self.iteration + 1, self.out / STATE_FILE)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        self.optimizer.step()
        decay = self.config.focus_decay
        for word, value in zip(batch.anchors, losses[:, 0].detach().cpu().tolist(), strict=True):
            self.word_loss[word] = decay * self.word_loss[word] + (1.0 - decay) * value
        return float(loss.detach())

    def run(self, until: int | None = None) -> GroundingTrainResult:
        """Train to ``config.iterations`` (or stop after ``until``), save, and write ``model.safetensors``.

        Ctrl-C or SIGTERM saves the state first, then stops (resume continues the same schedule).
        """
        self.out.mkdir(parents=True, exist_ok=True)
        total = min(self.config.iterations, until) if until is not None else self.config.iterations
        with self.stop.installed(), progress_bar(self.progress) as bar:
            task = bar.add_task("grounding", total=self.config.iterations, completed=self.iteration, loss="-")
            while self.iteration < total:
                started = time.perf_counter()
                self.losses.append(self.step())
                self.iteration += 1
                self.elapsed_s += time.perf_counter() - started
                bar.update(task, completed=self.iteration, loss=f"{np.mean(self.losses[-25:]):.3f}")
                if (
                    self.iteration % self.config.save_every == 0
                    or self.iteration == total
                    or self.stop.requested
                ):
                    self.save_state()
                if self.stop.requested:
                    raise self.stop.interrupt()
        if not (self.out / STATE_FILE).is_file():
            self.save_state()  # resumed at the end: nothing ran, keep the files complete
        model_path = self.out / checkpoint.MODEL_FILE
        metadata = {**self.metadata, "iterations": self.iteration, "train_seconds": round(self.elapsed_s, 1)}
        checkpoint.save(model_path, self.net.eval(), self.embeddings, metadata)
        last = float(np.mean(self.losses[-25:])) if self.losses else None
        return GroundingTrainResult(model_path, self.iteration, self.elapsed_s, last)
