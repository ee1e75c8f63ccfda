"""The stand-in's training loop: batches in, a resumable sealed state and an open_clip CLIP file out.

Deterministic given the settings' seed and the batch source (batch ``i`` depends on ``i`` only);
Ctrl-C and SIGTERM save the state before stopping, and ``resume`` continues the same schedule. The
exported ``model.safetensors`` is a plain CLIP state dict with its architecture as metadata
(``checkpoint.save_clip_checkpoint``), so MaskCLIP loads it as it loads a user's weights.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np
import open_clip
import torch
import torch.nn.functional as F
from pydantic import BaseModel, ConfigDict, Field

from progport.backends import sealed
from progport.backends.curves import grounding_loss_png as loss_curve_png
from progport.backends.device import resolve_device
from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
from progport.backends.grounding.maskclip.pretraining.losses import (
    Regions,
    contrastive_loss,
    patch_loss,
    region_loss,
)
from progport.backends.grounding.maskclip.pretraining.presets import PRESETS
from progport.backends.grounding.maskclip.pretraining.towers import SharedTrunk
from progport.backends.progress import progress_bar
from progport.core.limits import MAX_BATCH, MAX_ITERATIONS, MAX_SEED
from progport.errors import ConfigError, DataError, DivergedError
from progport.io.atomic import atomic_write_bytes
from progport.signals import GracefulStop

FORMAT: Final = "progport-clip-pretrain"
STATE_FILE: Final = "training-state.safetensors"
MODEL_FILE: Final = "model.safetensors"
CURVE_FILE: Final = "loss.png"
MAX_LOGIT_SCALE: Final = math.log(100.0)  # CLIP clamps its learned temperature here


class PretrainSettings(BaseModel):
    """The architecture and the optimisation of one pretraining run (saved in every state file)."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    preset: str = Field(default="vit-t8", description="Architecture (presets.PRESETS).")
    iterations: int = Field(default=3000, ge=1, le=MAX_ITERATIONS)
    batch_size: int = Field(default=48, ge=2, le=MAX_BATCH)  # images per step (contrast needs two)
    learning_rate: float = Field(default=1e-3, gt=0, le=1)
    warmup: int = Field(default=100, ge=0, le=MAX_ITERATIONS)
    weight_decay: float = Field(default=0.1, ge=0, le=10)
    # the dense terms beside CLIP's contrast: each object's pooled feature, each grid cell's own feature,
    # against the region captions (val chose the cell term alone: docs/measurements/2026-12-24-standin.md)
    region_weight: float = Field(default=0.0, ge=0, le=100)
    patch_weight: float = Field(default=1.0, ge=0, le=100)
    save_every: int = Field(default=100, ge=1, le=MAX_ITERATIONS)
    seed: int = Field(default=0, ge=0, le=MAX_SEED)

    def architecture(self, image_size: int) -> dict[str, Any]:
        """The open_clip config of the preset at ``image_size`` (an unknown preset: did-you-mean error)."""
        return PRESETS.get(self.preset).build_config(image_size)


@dataclass(frozen=True)
class PretrainBatch:
    """One step's data: normalised images, instance masks, caption tokens and the regions to contrast."""

    images: torch.Tensor  # (B, 3, H, W) float, CLIP-normalised
    masks: torch.Tensor  # (B, H, W) long: 0 background, k the k-th object
    captions: torch.Tensor  # (B, L) tokens of each image's caption
    region_captions: torch.Tensor  # (C, L) tokens of the batch's distinct region captions
    regions: Regions


@dataclass(frozen=True)
class PretrainResult:
    """Where the model went, how far the run got, and its last mean losses."""

    model_path: Path
    iterations: int
    elapsed_s: float
    last_loss: float | None


BatchSource = Callable[[int], PretrainBatch]


def learning_rate(settings: PretrainSettings, iteration: int) -> float:
    """Linear warm-up, then cosine decay to zero at the last iteration."""
    if iteration < settings.warmup:
        return settings.learning_rate * (iteration + 1) / settings.warmup
    span = max(1, settings.iterations - settings.warmup)
    return 0.5 * settings.learning_rate * (1 + math.cos(math.pi * (iteration - settings.warmup) / span))


def comparable(settings: dict[str, Any]) -> dict[str, Any]:
    """Settings that must match for a resume (a run may be continued for more iterations); a state saved
    before a setting existed reads as that setting's default."""
    try:
        full = PretrainSettings(**settings).model_dump(mode="json")
    except (TypeError, ValueError):
        full = dict(settings)  # not settings at all: the comparison names them
    return {key: value for key, value in full.items() if key not in ("iterations", "save_every")}


class ClipPretrainer:
    """One pretraining run of an open_clip CLIP on a batch source, into ``out``."""

    def __init__(
        self,
        settings: PretrainSettings,
        image_size: int,
        batches: BatchSource,
        out: Path,
        device: str = "cpu",
        metadata: dict[str, Any] | None = None,
        progress: bool = True,
    ) -> None:
        self.settings, self.batches, self.out, self.progress = settings, batches, out, progress
        self.device = resolve_device(device)
        self.architecture = settings.architecture(image_size)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(settings.seed)
            self.model = open_clip.CLIP(**self.architecture).to(self.device)
        self.towers = SharedTrunk(self.model)
        decay = [p for n, p in self.model.named_parameters() if p.ndim >= 2 and "embedding" not in n]
        other = [p for n, p in self.model.named_parameters() if not (p.ndim >= 2 and "embedding" not in n)]
        self.optimizer = torch.optim.AdamW(
            [{"params": decay, "weight_decay": settings.weight_decay}, {"params": other, "weight_decay": 0.0}],
            lr=settings.learning_rate,
            betas=(0.9, 0.98),
            eps=1e-6,
        )
        self.iteration, self.elapsed_s = 0, 0.0
        self.losses: list[float] = []
        self.parts: list[list[float]] = []  # (contrastive, weighted dense terms) per iteration
        self.metadata = {**(metadata or {}), "settings": settings.model_dump(mode="json"),
                         "architecture": self.architecture}  # fmt: skip
        self.stop = GracefulStop()

    def resume(self) -> None:
        """Continue from ``out/training-state.safetensors`` (its settings and data must equal this run's)."""
        path = self.out / STATE_FILE
        tensors, header = sealed.read_tensors(path, FORMAT, "training-state")
        run = sealed.header_dict(header, "run", path)
        saved = {**run, "settings": comparable(dict(run.get("settings", {})))}
        sealed.check_same_run(path, saved, {**self.metadata, "settings": comparable(dict(self.metadata["settings"]))})
        try:
            sealed.restore_training_state(self.model, self.optimizer, tensors, header["optimizer"], self.device)
            self.iteration = int(header["iteration"])
            self.elapsed_s = float(header["elapsed_s"])
            self.losses = [float(v) for v in header["losses"]]
            self.parts = [[float(a), float(b)] for a, b in header["parts"]]
        except (KeyError, ValueError, TypeError, RuntimeError) as err:
            raise DataError(f"{path}: training state does not fit this run ({err})") from None
        if self.iteration > self.settings.iterations:  # run() would train nothing and report the larger count
            raise ConfigError(
                f"{path} has done {self.iteration} iterations, more than the {self.settings.iterations} asked for"
            )

    def save_state(self) -> None:
        """Write the state file and the loss curve (atomically; signals wait until both are written)."""
        with self.stop.protect():
            tensors, optim_header = sealed.training_state_tensors(self.model, self.optimizer)
            header = {"run": self.metadata, "optimizer": optim_header, "iteration": self.iteration,
                      "elapsed_s": self.elapsed_s, "losses": self.losses, "parts": self.parts}  # fmt: skip
            self.out.mkdir(parents=True, exist_ok=True)
            sealed.write_tensors(self.out / STATE_FILE, tensors, FORMAT, "training-state", header)
            atomic_write_bytes(self.out / CURVE_FILE, loss_curve_png(self.losses))

    def losses_of(self, batch: PretrainBatch) -> tuple[torch.Tensor, torch.Tensor]:
        """(contrastive, dense) losses of one batch with the current weights; dense: the region and patch
        terms with their weights."""
        device, settings = self.device, self.settings
        out = self.towers(batch.images.to(device))
        scale = self.model.logit_scale.exp()
        image = F.normalize(out.pooled, dim=-1)
        text = self.model.encode_text(batch.captions.to(device), normalize=True)
        contrast = contrastive_loss(image, text, scale)
        if not (settings.region_weight or settings.patch_weight):
            return contrast, torch.zeros((), device=device)
        captions = self.model.encode_text(batch.region_captions.to(device), normalize=True)
        regions = Regions(*(t.to(device) for t in (batch.regions.image, batch.regions.object_id,
                                                   batch.regions.caption, batch.regions.allowed)))  # fmt: skip
        masks = batch.masks.to(device)
        dense = torch.zeros((), device=device)
        if settings.region_weight:
            dense = dense + settings.region_weight * region_loss(out.dense, masks, regions, captions, scale)
        if settings.patch_weight:
            dense = dense + settings.patch_weight * patch_loss(out.dense, masks, regions, captions, scale)
        return contrast, dense

    def step(self) -> tuple[float, float]:
        """One optimisation step on batch ``iteration``; returns its contrastive and dense losses."""
        batch = self.batches(self.iteration)
        for group in self.optimizer.param_groups:
            group["lr"] = learning_rate(self.settings, self.iteration)
        self.model.train()
        contrast, dense = self.losses_of(batch)
        loss = contrast + dense
        if not bool(torch.isfinite(loss.detach())):  # before the update: the weights stay finite
            raise DivergedError.at(float(loss.detach()), self.iteration + 1, self.out / STATE_FILE)
        self.optimizer.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.model.parameters(), 1.0)
        self.optimizer.step()
        with torch.no_grad():
            self.model.logit_scale.clamp_(0, MAX_LOGIT_SCALE)
        return float(contrast.detach()), float(dense.detach())

    def run(self, until: int | None = None, dtype: torch.dtype = torch.float32) -> PretrainResult:
        """Train to ``settings.iterations`` (or stop after ``until``), save, and export the CLIP file."""
        total = self.settings.iterations if until is None else min(self.settings.iterations, until)
        with self.stop.installed(), progress_bar(self.progress) as bar:
            task = bar.add_task("clip", total=self.settings.iterations, completed=self.iteration, loss="-")
            while self.iteration < total:
                started = time.perf_counter()
                parts = self.step()
                self.parts.append(list(parts))
                self.losses.append(parts[0] + parts[1])
                self.iteration += 1
                self.elapsed_s += time.perf_counter() - started
                bar.update(task, completed=self.iteration, loss=f"{np.mean(self.losses[-25:]):.3f}")
                if self.iteration % self.settings.save_every == 0 or self.iteration == total or self.stop.requested:
                    self.save_state()
                if self.stop.requested:
                    raise self.stop.interrupt()
        if not (self.out / STATE_FILE).is_file():
            self.save_state()
        model_path = self.out / MODEL_FILE
        provenance = {**self.metadata, "iterations": self.iteration, "train_seconds": round(self.elapsed_s, 1)}
        save_clip_checkpoint(self.model.eval(), model_path, self.architecture, provenance, dtype)
        last = float(np.mean(self.losses[-25:])) if self.losses else None
        return PretrainResult(model_path, self.iteration, self.elapsed_s, last)
