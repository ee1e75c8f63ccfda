"""Everything a training run needs to continue exactly: weights, AdamW state, RNG states, counters.

Stored as one verified safetensors file (see ``model_io.write_tensors``): tensors for weights,
optimizer moments and the torch Generator; JSON for the numpy Generator, optimizer scalars and
the running metric window.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor

from progport.backends.action.transporter.model import TransporterNet
from progport.backends.action.transporter.model_io import read_tensors, write_tensors
from progport.backends.sealed import header_dict, optimizer_parts, restore_optimizer
from progport.errors import DataError

STATE_FILE = "checkpoint.safetensors"


@dataclass(frozen=True)
class Counters:
    """Progress of a run: finished iterations, accumulated wall time, its thread-seconds and the open
    metric window. ``thread_s`` sums each step's seconds times the torch threads it ran on, so a run
    resumed on another thread count states its CPU cost (per process) truly."""

    iteration: int = 0
    elapsed_s: float = 0.0
    window: tuple[float, float, int] = (0.0, 0.0, 0)  # sums of pick and place loss, and their count
    thread_s: float = 0.0


def save_state(
    path: Path,
    model: TransporterNet,
    optimizer: torch.optim.Optimizer,
    sampler: np.random.Generator,
    augmenter: torch.Generator,
    counters: Counters,
    run: dict[str, Any],
) -> None:
    """Atomically write the full training state to ``path``."""
    tensors = {f"model.{k}": v for k, v in model.state_dict().items()}
    optim_tensors, optim_header = optimizer_parts(optimizer)
    tensors.update(optim_tensors)
    tensors["rng.augment"] = augmenter.get_state()
    header = {
        "run": run,
        "optimizer": optim_header,
        "sampler_rng": sampler.bit_generator.state,
        "counters": {
            "iteration": counters.iteration,
            "elapsed_s": counters.elapsed_s,
            "window": counters.window,
            "thread_s": counters.thread_s,
        },
    }
    write_tensors(path, tensors, "training-state", header)


@dataclass(frozen=True)
class SavedState:
    """A verified training-state file, read but not yet applied."""

    path: Path
    tensors: dict[str, Tensor]
    header: dict[str, Any]

    @property
    def run(self) -> dict[str, Any]:
        """The run record (model and train configs, metadata) the state was saved with."""
        return dict(self.header["run"])


SECTIONS = {"run": dict, "optimizer": dict, "sampler_rng": dict, "counters": dict}


def read_state(path: Path) -> SavedState:
    """Read and verify a training-state file (DataError when corrupt or foreign)."""
    tensors, header = read_tensors(path, "training-state")
    missing = sorted(name for name, kind in SECTIONS.items() if not isinstance(header.get(name), kind))
    if missing:
        raise DataError(
            f"{path}: training state lacks its {', '.join(missing)} section(s) (or they are malformed)"
        )
    run = header["run"]
    if not (isinstance(run.get("model"), dict) and isinstance(run.get("train"), dict)):
        raise DataError(f"{path}: training state lacks its model or train config")
    header_dict(run, "metadata", path, required=False)  # a list or a number: one line naming it
    return SavedState(path, tensors, header)


def restore_state(
    saved: SavedState,
    model: TransporterNet,
    optimizer: torch.optim.Optimizer,
    sampler: np.random.Generator,
    augmenter: torch.Generator,
) -> Counters:
    """Restore model, optimizer and both generators in place; returns the run's counters."""
    tensors, header = saved.tensors, saved.header
    device = next(model.parameters()).device
    weights = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
    try:
        model.load_state_dict(weights, strict=True)
        restore_optimizer(optimizer, tensors, header["optimizer"], device)
        sampler.bit_generator.state = header["sampler_rng"]
        augmenter.set_state(tensors["rng.augment"])
    except (RuntimeError, KeyError, ValueError, TypeError, AttributeError) as err:
        raise DataError(f"{saved.path}: training state does not fit this model or optimizer: {err}") from None
    try:
        raw = header["counters"]
        window = raw["window"]
        elapsed = float(raw["elapsed_s"])
        if "thread_s" in raw:
            thread_s = float(raw["thread_s"])
        else:  # a state saved before thread-seconds were counted: its wall time at the threads it recorded
            recorded = saved.run.get("metadata", {}).get("torch_threads", 1)
            thread_s = elapsed * max(1, int(recorded or 1))
        return Counters(int(raw["iteration"]), elapsed, (float(window[0]), float(window[1]), int(window[2])), thread_s)
    except (KeyError, ValueError, TypeError, IndexError) as err:
        raise DataError(f"{saved.path}: malformed counters in the training state ({err!r})") from None
