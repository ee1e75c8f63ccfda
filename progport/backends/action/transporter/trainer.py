"""Imitation training of the Transporter model over any sample source, resumable bit for bit.

A run folder holds ``run.json`` (configs), ``checkpoint.safetensors`` (full state, every K
iterations), ``model.safetensors`` (weights for inference), ``metrics.csv`` and ``loss.png``.
Ctrl-C stops after the current iteration and writes a checkpoint first; a second Ctrl-C aborts,
except while a checkpoint is being written (writes are atomic and always finish).
"""

from __future__ import annotations

import csv
import io
import json
import signal
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import Any

import numpy as np
import torch

from progport.backends.action.transporter.augment import augment
from progport.backends.action.transporter.batch import SampleSource
from progport.backends.action.transporter.config import TrainConfig, TransporterConfig
from progport.backends.action.transporter.loss import transporter_loss
from progport.backends.action.transporter.model import TransporterNet, build_model
from progport.backends.action.transporter.model_io import MODEL_FILE, save_model
from progport.backends.action.transporter.train_state import (
    STATE_FILE,
    Counters,
    read_state,
    restore_state,
    save_state,
)
from progport.errors import ConfigError
from progport.io.atomic import atomic_write_bytes, atomic_write_text

RUN_FILE = "run.json"
METRICS_FILE = "metrics.csv"
CURVE_FILE = "loss.png"
METRIC_FIELDS = ("iteration", "loss", "pick_loss", "place_loss", "lr", "elapsed_s")
RESUMABLE_CHANGES = {"iterations", "checkpoint_every"}  # train fields a resumed run may change


@dataclass(frozen=True)
class TrainResult:
    """Where a finished (or interrupted) run stands."""

    out_dir: Path
    iterations: int
    elapsed_s: float
    last_loss: float | None
    model_path: Path


class StopRequest:
    """Turns SIGINT into a flag checked between iterations (main thread only; elsewhere a no-op)."""

    def __init__(self) -> None:
        self.requested = False
        self.writing = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self.requested and not self.writing:
            raise KeyboardInterrupt
        self.requested = True

    @contextmanager
    def installed(self) -> Iterator[StopRequest]:
        """Install the handler for the duration of the block."""
        if threading.current_thread() is not threading.main_thread():
            yield self
            return
        previous = signal.signal(signal.SIGINT, self._handle)
        try:
            yield self
        finally:
            signal.signal(signal.SIGINT, previous)

    @contextmanager
    def protect(self) -> Iterator[None]:
        """Within the block every Ctrl-C is deferred (used around checkpoint writes)."""
        self.writing = True
        try:
            yield
        finally:
            self.writing = False


def resolve_device(device: str) -> torch.device:
    """``cpu`` or ``cuda[:n]``; CUDA without a GPU is a ConfigError."""
    try:
        dev = torch.device(device)
    except RuntimeError:
        raise ConfigError(f"unknown device {device!r} (valid: cpu, cuda)") from None
    if dev.type not in ("cpu", "cuda"):
        raise ConfigError(f"unsupported device {device!r} (valid: cpu, cuda)")
    if dev.type == "cuda" and not torch.cuda.is_available():
        raise ConfigError("--device cuda was asked for but torch sees no CUDA GPU on this machine")
    return dev


class Trainer:
    """Trains ``TransporterNet`` on batches from ``source`` into ``out_dir`` (see module docstring)."""

    def __init__(
        self,
        model_config: TransporterConfig,
        train_config: TrainConfig,
        source: SampleSource,
        out_dir: str | Path,
        *,
        device: str = "cpu",
        resume: bool = False,
        progress: bool = True,
        metadata: dict[str, Any] | None = None,
    ) -> None:
        self.model_config = model_config
        self.config = train_config
        self.source = source
        self.out_dir = Path(out_dir)
        self.device = resolve_device(device)
        self.progress = progress
        self.metadata = dict(metadata or {})
        model_seed, sampler_seed, augment_seed = np.random.SeedSequence(train_config.seed).generate_state(3)
        self.model: TransporterNet = build_model(model_config, int(model_seed)).to(self.device)
        self.optimizer = torch.optim.AdamW(
            self.model.parameters(), lr=train_config.lr, weight_decay=train_config.weight_decay
        )
        self.sampler = np.random.default_rng(int(sampler_seed))
        self.augmenter = torch.Generator().manual_seed(int(augment_seed))
        self.counters = Counters()
        self.history: list[dict[str, float]] = []
        self.stop = StopRequest()
        state_path = self.out_dir / STATE_FILE
        if resume:
            if not state_path.is_file():
                raise ConfigError(f"nothing to resume: {state_path} does not exist")
            self._resume(state_path)
        elif state_path.exists():
            raise ConfigError(
                f"{self.out_dir} already holds a training run; pass --resume to continue it or choose another --out"
            )

    # -- run record -------------------------------------------------------------------------------
    def _run_record(self) -> dict[str, Any]:
        return {
            "model": self.model_config.model_dump(mode="json"),
            "train": self.config.model_dump(mode="json"),
            "metadata": self.metadata,
        }

    def _resume(self, state_path: Path) -> None:
        saved = read_state(state_path)
        run = saved.run
        saved_model = TransporterConfig.from_saved(run["model"], source=f"{state_path} (model config)")
        if saved_model != self.model_config:
            fields = [
                f
                for f in TransporterConfig.model_fields
                if getattr(saved_model, f) != getattr(self.model_config, f)
            ]
            raise ConfigError(
                f"cannot resume {self.out_dir}: the model config differs from the saved one in {', '.join(fields)}"
            )
        saved_train = TrainConfig.from_dict(run["train"], source=f"{state_path} (train config)")
        changed = {
            name
            for name in TrainConfig.model_fields
            if getattr(saved_train, name) != getattr(self.config, name) and name not in RESUMABLE_CHANGES
        }
        if changed:
            raise ConfigError(
                f"cannot resume {self.out_dir} with different training settings: {', '.join(sorted(changed))}"
            )
        self.counters = restore_state(saved, self.model, self.optimizer, self.sampler, self.augmenter)
        self.metadata = {**run.get("metadata", {}), **self.metadata}
        self.history = self._read_metrics(up_to=self.counters.iteration)
        self._write_metrics_file(self.history)

    # -- metrics ----------------------------------------------------------------------------------
    def _read_metrics(self, up_to: int) -> list[dict[str, float]]:
        path = self.out_dir / METRICS_FILE
        if not path.is_file():
            return []
        with path.open(newline="") as handle:
            rows = [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]
        return [row for row in rows if row["iteration"] <= up_to]

    def _write_metrics_file(self, rows: list[dict[str, float]]) -> None:
        text = io.StringIO()
        writer = csv.DictWriter(text, fieldnames=METRIC_FIELDS, lineterminator="\n")
        writer.writeheader()
        writer.writerows(_format_row(row) for row in rows)
        atomic_write_text(self.out_dir / METRICS_FILE, text.getvalue())

    def _append_metrics(self, row: dict[str, float]) -> None:
        path = self.out_dir / METRICS_FILE
        with path.open("a", newline="") as handle:
            csv.DictWriter(handle, fieldnames=METRIC_FIELDS, lineterminator="\n").writerow(_format_row(row))

    def _write_curve(self) -> None:
        if self.history:
            atomic_write_bytes(self.out_dir / CURVE_FILE, loss_curve_png(self.history))

    # -- checkpoints ------------------------------------------------------------------------------
    def checkpoint(self) -> None:
        """Write the training state, the inference weights and the loss curve (all atomic)."""
        with self.stop.protect():
            save_state(
                self.out_dir / STATE_FILE,
                self.model,
                self.optimizer,
                self.sampler,
                self.augmenter,
                self.counters,
                self._run_record(),
            )
            meta = {
                **self.metadata,
                "iteration": self.counters.iteration,
                "train_seconds": round(self.counters.elapsed_s, 3),
                "last_loss": self.history[-1]["loss"] if self.history else None,
                "train": self.config.model_dump(mode="json"),
            }
            save_model(self.out_dir / MODEL_FILE, self.model, meta)
            self._write_curve()

    # -- the loop ---------------------------------------------------------------------------------
    def step(self) -> tuple[float, float]:
        """One optimisation step on a fresh batch; returns (pick loss, place loss)."""
        batch = self.source(self.sampler, self.config.batch_size).validate(self.model_config).to(self.device)
        if self.config.augment:
            batch = augment(batch, self.augmenter, self.config)
        self.model.train()
        pick, place = self.model(batch)
        terms = transporter_loss(pick, place, batch.pick_pixel, batch.place_pixel, batch.place_rotation_bin)
        self.optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        self.optimizer.step()
        return float(terms.pick.detach()), float(terms.place.detach())

    def run(self) -> TrainResult:
        """Train up to ``config.iterations``; on Ctrl-C checkpoint and re-raise KeyboardInterrupt."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.out_dir / RUN_FILE, json.dumps(self._run_record(), indent=2) + "\n")
        if self.counters.iteration == 0:
            self._write_metrics_file([])  # a fresh run (or one that never reached a checkpoint)
        total = self.config.iterations
        with self.stop.installed(), _progress_bar(self.progress) as bar:
            task = bar.add_task("training", total=total, completed=self.counters.iteration, loss="-")
            while self.counters.iteration < total:
                started = time.perf_counter()
                pick, place = self.step()
                self._advance(pick, place, time.perf_counter() - started)
                last = self.history[-1]["loss"] if self.history else pick + place
                bar.update(task, completed=self.counters.iteration, loss=f"{last:.3f}")
                done = self.counters.iteration
                if done % self.config.checkpoint_every == 0 or done == total or self.stop.requested:
                    self.checkpoint()
                if self.stop.requested:
                    raise KeyboardInterrupt
        return TrainResult(
            out_dir=self.out_dir,
            iterations=self.counters.iteration,
            elapsed_s=self.counters.elapsed_s,
            last_loss=self.history[-1]["loss"] if self.history else None,
            model_path=self.out_dir / MODEL_FILE,
        )

    def _advance(self, pick: float, place: float, seconds: float) -> None:
        pick_sum, place_sum, count = self.counters.window
        pick_sum, place_sum, count = pick_sum + pick, place_sum + place, count + 1
        iteration = self.counters.iteration + 1
        elapsed = self.counters.elapsed_s + seconds
        if iteration % self.config.log_every == 0 or iteration == self.config.iterations:
            row = {
                "iteration": float(iteration),
                "loss": (pick_sum + place_sum) / count,
                "pick_loss": pick_sum / count,
                "place_loss": place_sum / count,
                "lr": float(self.optimizer.param_groups[0]["lr"]),
                "elapsed_s": elapsed,
            }
            self.history.append(row)
            self._append_metrics(row)
            pick_sum, place_sum, count = 0.0, 0.0, 0
        self.counters = Counters(iteration, elapsed, (pick_sum, place_sum, count))


def _format_row(row: dict[str, float]) -> dict[str, str]:
    return {
        "iteration": str(int(row["iteration"])),
        **{k: repr(float(row[k])) for k in METRIC_FIELDS if k != "iteration"},
    }


@contextmanager
def _progress_bar(enabled: bool) -> Iterator[Any]:
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("loss {task.fields[loss]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    )
    with Progress(*columns, disable=not enabled) as bar:
        yield bar


def loss_curve_png(history: list[dict[str, float]]) -> bytes:
    """PNG of total, pick and place loss against iteration (no global matplotlib state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    figure = Figure(figsize=(6, 3.5), dpi=100)
    FigureCanvasAgg(figure)
    axes = figure.add_subplot(1, 1, 1)
    x = [row["iteration"] for row in history]
    for key, label in (("loss", "total"), ("pick_loss", "pick"), ("place_loss", "place")):
        axes.plot(x, [row[key] for row in history], label=label, linewidth=1.2)
    axes.set_xlabel("iteration")
    axes.set_ylabel("cross-entropy")
    axes.set_yscale("log")
    axes.grid(True, alpha=0.3)
    axes.legend()
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()


def train(
    model_config: TransporterConfig,
    train_config: TrainConfig,
    source: SampleSource,
    out_dir: str | Path,
    *,
    device: str = "cpu",
    resume: bool = False,
    progress: bool = True,
    metadata: dict[str, Any] | None = None,
) -> TrainResult:
    """Train a Transporter model from ``source`` into ``out_dir`` (``resume`` continues a run there)."""
    trainer = Trainer(
        model_config,
        train_config,
        source,
        out_dir,
        device=device,
        resume=resume,
        progress=progress,
        metadata=metadata,
    )
    return trainer.run()
