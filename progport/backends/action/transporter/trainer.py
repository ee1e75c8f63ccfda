"""Imitation training of the Transporter model over any sample source, resumable bit for bit.

A run folder holds ``run.json`` (configs), ``checkpoint.safetensors`` (full state, every K
iterations), ``model.safetensors`` (weights for inference), ``metrics.csv`` and ``loss.png``.
Ctrl-C and SIGTERM (``timeout``, Slurm, ``docker stop``) stop after the current iteration and write a
checkpoint first (``progport.signals.GracefulStop``); a second signal aborts, except while a
checkpoint is being written (writes are atomic and always finish). ``metrics.csv`` is
``metrics.py`` (whole lines appended and fsynced, a torn last line dropped on resume) and the loss
curve ``progport.backends.curves``.

**Several processes (DDP).** When ``torch.distributed`` is initialised (``progport train --nproc N``
or ``torchrun``), the model is wrapped in ``DistributedDataParallel`` and every rank draws the same
global batch indices and augmentation candidates from the same seeded generators, then trains on its
own slice of ``batch_size / world`` samples; DDP averages the gradients, so the optimisation follows
the single-process run of the same global batch up to floating-point reduction order. Losses are
averaged over the ranks before they are logged, and a stop request on any rank stops all of them at
the same iteration. Only rank 0 writes files (checkpoints atomically, then a barrier).

**GPUs.** ``precision="bf16"`` runs the forward pass under ``torch.autocast`` in bfloat16 (weights,
optimiser state and the loss stay float32); ``loader_workers`` > 0 gathers batches in DataLoader
worker processes (``loader.BatchLoader``), pinned when training on CUDA.
"""

from __future__ import annotations

import functools
import json
import math
import time
from collections.abc import Callable
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ParamSpec

import numpy as np
import torch

from progport.backends.action.transporter.augment import (
    apply_perturbation,
    choose_perturbation,
    draw_candidates,
)
from progport.backends.action.transporter.batch import IndexedSource, SampleSource, TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig, TransporterTrainConfig
from progport.backends.action.transporter.loader import BatchLoader
from progport.backends.action.transporter.loss import transporter_loss
from progport.backends.action.transporter.metrics import (
    METRICS_FILE,
    append_metrics,
    read_metrics,
    write_metrics,
)
from progport.backends.action.transporter.model import TransporterNet, build_model
from progport.backends.action.transporter.model_io import MODEL_FILE, read_tensors, save_model
from progport.backends.action.transporter.train_state import (
    STATE_FILE,
    Counters,
    read_state,
    restore_state,
    save_state,
)
from progport.backends.curves import transporter_loss_png
from progport.backends.device import resolve_device
from progport.backends.progress import progress_bar
from progport.errors import ConfigError, DataError, DivergedError
from progport.io.atomic import atomic_write_bytes, atomic_write_text
from progport.signals import GracefulStop

RUN_FILE = "run.json"
CURVE_FILE = "loss.png"
# train fields a resumed run may change (iterations and cooldown only where the learning rate of the
# iterations already done stays what it was, ``_check_schedule``)
RESUMABLE_CHANGES = {"iterations", "checkpoint_every", "cooldown"}
PRECISIONS = ("fp32", "bf16")
P = ParamSpec("P")  # the parameters of Trainer, which train() takes


def world() -> tuple[int, int]:
    """(rank, world size) of this process: (0, 1) unless ``torch.distributed`` is initialised."""
    import torch.distributed as dist

    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


@dataclass(frozen=True)
class TrainResult:
    """Where a finished (or interrupted) run stands."""

    out_dir: Path
    iterations: int
    elapsed_s: float
    last_loss: float | None
    model_path: Path


class Trainer:
    """Trains ``TransporterNet`` on batches from ``source`` into ``out_dir`` (see module docstring)."""

    def __init__(
        self,
        model_config: TransporterConfig,
        train_config: TransporterTrainConfig,
        source: SampleSource,
        out_dir: str | Path,
        *,
        device: str = "cpu",
        resume: bool = False,
        progress: bool = True,
        metadata: dict[str, Any] | None = None,
        precision: str = "fp32",
        loader_workers: int = 0,
    ) -> None:
        self.model_config = model_config
        self.config = train_config
        self.source = source
        self.out_dir = Path(out_dir)
        self.device = resolve_device(device)
        self.rank, self.world = world()
        self.writer = self.rank == 0  # the one process that writes the run folder
        self.progress = progress and self.writer
        self.metadata = dict(metadata or {})
        if precision not in PRECISIONS:
            raise ConfigError(f"unknown precision {precision!r} (valid: {', '.join(PRECISIONS)})")
        if train_config.batch_size % self.world:
            raise ConfigError(
                f"the batch of {train_config.batch_size} does not split evenly over {self.world} processes; "
                "choose a --batch that is a multiple of --nproc"
            )
        if loader_workers < 0:
            raise ConfigError(f"loader workers must be at least 0, got {loader_workers}")
        self.precision = precision
        self.loader_workers = loader_workers if isinstance(source, IndexedSource) else 0
        self.loader: BatchLoader | None = None
        model_seed, sampler_seed, augment_seed = np.random.SeedSequence(train_config.seed).generate_state(3)
        self.model: TransporterNet = build_model(model_config, int(model_seed)).to(self.device)
        self.optimizer = torch.optim.AdamW(
            self.model.parameters(), lr=train_config.lr, weight_decay=train_config.weight_decay
        )
        self.sampler = np.random.default_rng(int(sampler_seed))
        self.augmenter = torch.Generator().manual_seed(int(augment_seed))
        self.counters = Counters()
        self.history: list[dict[str, float]] = []
        self.stop = GracefulStop()
        state_path = self.out_dir / STATE_FILE
        if resume:
            if not state_path.is_file():
                raise ConfigError(f"nothing to resume: {state_path} does not exist")
            self._resume(state_path)
        elif state_path.exists():
            raise ConfigError(
                f"{self.out_dir} already holds a training run; pass --resume to continue it or choose another --out"
            )
        self.net: torch.nn.Module = self.model
        if self.world > 1:  # after every check: the wrapper's construction is a collective of all ranks
            from torch.nn.parallel import DistributedDataParallel

            ids = [self.device.index] if self.device.type == "cuda" else None
            self.net = DistributedDataParallel(self.model, device_ids=ids)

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
            fields = saved_model.differing_fields(self.model_config)
            raise ConfigError(
                f"cannot resume {self.out_dir}: the model config differs from the saved one in {', '.join(fields)}"
            )
        saved_train = TransporterTrainConfig.from_dict(run["train"], source=f"{state_path} (train config)")
        changed = {
            name
            for name in TransporterTrainConfig.model_fields
            if getattr(saved_train, name) != getattr(self.config, name) and name not in RESUMABLE_CHANGES
        }
        if changed:
            raise ConfigError(
                f"cannot resume {self.out_dir} with different training settings: {', '.join(sorted(changed))}"
            )
        self.counters = restore_state(saved, self.model, self.optimizer, self.sampler, self.augmenter)
        self._check_schedule(saved_train)
        self.metadata = {**run.get("metadata", {}), **self.metadata}
        self.history = self._read_metrics(up_to=self.counters.iteration)
        if self.writer:
            self._write_metrics_file(self.history)

    def _check_schedule(self, saved: TransporterTrainConfig) -> None:
        """Refuse new ``--iters``/``--cooldown`` that would rewrite the learning rate of iterations already done."""
        done = self.counters.iteration
        new = self.config
        unchanged = (saved.iterations, saved.cooldown) == (new.iterations, new.cooldown)
        first_change = min(saved.cooldown_start, new.cooldown_start)
        if unchanged or first_change >= done:
            return
        raise ConfigError(
            f"cannot resume {self.out_dir} with {new.iterations} iterations and a cooldown of {new.cooldown}: "
            f"the learning rate would change from iteration {first_change}, "
            f"before the {done} already done (a cooldown may start at iteration {done} or later; "
            f"the run was saved with {saved.iterations} iterations and a cooldown of {saved.cooldown})"
        )

    # -- metrics ----------------------------------------------------------------------------------
    def _read_metrics(self, up_to: int) -> list[dict[str, float]]:
        path = self.out_dir / METRICS_FILE
        if not path.is_file():
            return []
        return [row for row in read_metrics(path) if row["iteration"] <= up_to]

    def _write_metrics_file(self, rows: list[dict[str, float]]) -> None:
        write_metrics(self.out_dir / METRICS_FILE, rows)

    def _append_metrics(self, row: dict[str, float]) -> None:
        """Append one logged row (rank 0 only; see ``metrics.append_metrics``)."""
        if self.writer:
            append_metrics(self.out_dir / METRICS_FILE, row)

    def _write_curve(self) -> None:
        if self.history:
            atomic_write_bytes(self.out_dir / CURVE_FILE, transporter_loss_png(self.history))

    # -- checkpoints ------------------------------------------------------------------------------
    def _sampler_to_save(self) -> np.random.Generator:
        """The sampler as of the last batch trained on (the loader's prefetching runs it ahead)."""
        if self.loader is None:
            return self.sampler
        saved = np.random.default_rng()
        saved.bit_generator.state = self.loader.consumed_state
        return saved

    def checkpoint(self) -> None:
        """Write the training state, the inference weights and the loss curve (all atomic; rank 0 only)."""
        if not self.writer:
            self._barrier()
            return
        with self.stop.protect():
            save_state(
                self.out_dir / STATE_FILE,
                self.model,
                self.optimizer,
                self._sampler_to_save(),
                self.augmenter,
                self.counters,
                self._run_record(),
            )
            save_model(self.out_dir / MODEL_FILE, self.model, self._model_metadata())
            self._write_curve()
        self._barrier()

    def _model_metadata(self) -> dict[str, Any]:
        """What ``model.safetensors`` records beside the weights: the run's metadata and where it stands."""
        return {
            **self.metadata,
            "iteration": self.counters.iteration,
            "train_seconds": round(self.counters.elapsed_s, 3),
            "train_thread_seconds": round(self.counters.thread_s, 3),  # per process, across resumes
            "last_loss": self.history[-1]["loss"] if self.history else None,
            "train": self.config.model_dump(mode="json"),
        }

    def _model_is_current(self) -> bool:
        """Whether ``model.safetensors`` is readable and holds the weights of the checkpoint's iteration.

        Not so after a kill or a full disk between the checkpoint's two writes (state first, then model).
        """
        try:
            _, header = read_tensors(self.out_dir / MODEL_FILE, "model")
        except DataError:
            return False
        metadata = header.get("metadata")
        return isinstance(metadata, dict) and metadata.get("iteration") == self.counters.iteration

    def _ensure_model(self) -> None:
        """Write ``model.safetensors`` from the restored state where it is missing or stale (rank 0 only)."""
        if self.writer and not self._model_is_current():
            with self.stop.protect():
                save_model(self.out_dir / MODEL_FILE, self.model, self._model_metadata())
                self._write_curve()

    def _barrier(self) -> None:
        if self.world > 1:
            import torch.distributed as dist

            dist.barrier()

    # -- the loop ---------------------------------------------------------------------------------
    @property
    def part(self) -> slice:
        """This rank's samples of each global batch."""
        size = self.config.batch_size // self.world
        return slice(self.rank * size, (self.rank + 1) * size)

    def _local_batch(self) -> TransporterBatch:
        """This rank's part of the next global batch, on the CPU (all ranks draw the same indices)."""
        total, part = self.config.batch_size, self.part
        if self.loader is not None:
            return self.loader.next()
        if isinstance(self.source, IndexedSource):
            return self.source.gather(self.source.indices(self.sampler, total)[part])
        batch = self.source(self.sampler, total)
        return batch if self.world == 1 else batch.take(part.start, part.stop)

    def _autocast(self) -> AbstractContextManager[Any]:
        if self.precision == "bf16":
            return torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)
        return nullcontext()

    def step(self) -> tuple[float, float]:
        """One optimisation step on a fresh batch; returns (pick loss, place loss) of this rank's part."""
        batch = self._local_batch().validate(self.model_config)
        perturbation = None
        if self.config.augment:  # candidates for the whole global batch, this rank's columns kept
            theta, shift = draw_candidates(
                self.augmenter, self.config.batch_size, int(batch.image.shape[-1]), self.config
            )
            part = self.part
            perturbation = choose_perturbation(batch, theta[:, part], shift[:, part], self.config)
        batch = batch.to(self.device, non_blocking=self.loader is not None and self.device.type == "cuda")
        if perturbation is not None:
            batch = apply_perturbation(batch, perturbation)
        self.net.train()
        with self._autocast():
            pick, place = self.net(batch)
        terms = transporter_loss(
            pick.float(), place.float(), batch.pick_pixel, batch.place_pixel, batch.place_rotation_bin
        )
        self.optimizer.zero_grad(set_to_none=True)
        terms.total.backward()
        for group in self.optimizer.param_groups:
            group["lr"] = self.config.lr_at(self.counters.iteration)
        self.optimizer.step()
        return float(terms.pick.detach()), float(terms.place.detach())

    def _synchronise(self, pick: float, place: float) -> tuple[float, float, bool]:
        """Losses averaged over the ranks, and whether any rank was asked to stop."""
        if self.world == 1:
            return pick, place, self.stop.requested
        import torch.distributed as dist

        where = self.device if self.device.type == "cuda" else torch.device("cpu")
        values = torch.tensor([pick, place, float(self.stop.requested)], dtype=torch.float64, device=where)
        dist.all_reduce(values)
        total_pick, total_place, stops = (float(v) for v in values.cpu())
        return total_pick / self.world, total_place / self.world, stops > 0

    def run(self) -> TrainResult:
        """Train up to ``config.iterations``; on Ctrl-C or SIGTERM checkpoint and raise KeyboardInterrupt.

        The stop handler is installed before ``run.json`` is written: a stop that arrives once the run
        folder exists still finishes the current iteration and checkpoints it.
        """
        with self.stop.installed():
            return self._train()

    def _train(self) -> TrainResult:
        """The loop of ``run``, under its stop handler."""
        if self.writer:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_text(self.out_dir / RUN_FILE, json.dumps(self._run_record(), indent=2) + "\n")
            if self.counters.iteration == 0:
                self._write_metrics_file([])  # a fresh run (or one that never reached a checkpoint)
        total = self.config.iterations
        if self.counters.iteration >= total:  # resumed at the end: nothing to train
            self._ensure_model()
        if self.loader_workers > 0 and isinstance(self.source, IndexedSource):
            self.loader = BatchLoader(
                self.source,
                self.sampler,
                self.config.batch_size,
                self.part,
                workers=self.loader_workers,
                pin=self.device.type == "cuda",
            )
        try:
            with progress_bar(self.progress) as bar:
                task = bar.add_task("training", total=total, completed=self.counters.iteration, loss="-")
                while self.counters.iteration < total:
                    started = time.perf_counter()
                    pick, place, stopping = self._synchronise(*self.step())
                    if not math.isfinite(pick + place):  # every rank sees the averaged loss: all stop
                        state = self.out_dir / STATE_FILE
                        raise DivergedError.at(pick + place, self.counters.iteration + 1, state)
                    self._advance(pick, place, time.perf_counter() - started)
                    last = self.history[-1]["loss"] if self.history else pick + place
                    bar.update(task, completed=self.counters.iteration, loss=f"{last:.3f}")
                    done = self.counters.iteration
                    if done % self.config.checkpoint_every == 0 or done == total or stopping:
                        self.checkpoint()
                    if stopping:
                        raise self.stop.interrupt()  # KeyboardInterrupt, or its subclass Terminated
        finally:
            if self.loader is not None:
                self.loader.close()
                self.loader = None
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
        thread_s = self.counters.thread_s + seconds * torch.get_num_threads()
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
        self.counters = Counters(iteration, elapsed, (pick_sum, place_sum, count), thread_s)


def _trained(cls: Callable[P, Trainer]) -> Callable[P, TrainResult]:
    """``cls(...).run()`` as one call, with ``cls``'s own parameters (not a copy of them)."""

    @functools.wraps(cls)
    def run(*args: P.args, **kwargs: P.kwargs) -> TrainResult:
        return cls(*args, **kwargs).run()

    return run


train = _trained(Trainer)
"""Train a Transporter model from ``source`` into ``out_dir`` (``resume`` continues a run there):
``Trainer(...).run()``, taking exactly ``Trainer``'s parameters."""
