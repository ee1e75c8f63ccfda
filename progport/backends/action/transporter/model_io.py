"""Checkpoints as single sealed safetensors files (config + metadata + SHA-256, ``progport.backends.sealed``).

A checkpoint holds the weights, the ``TransporterConfig`` as JSON, free-form JSON metadata and a
SHA-256, so bit rot, truncation and edits are detected on load; writes are atomic.
``summarize`` counts parameters and, with ``torch.utils.flop_counter``, the FLOPs of one action.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from torch import Tensor

from progport.backends import sealed
from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import TransporterNet
from progport.errors import ConfigError, DataError

FORMAT = "progport-transporter"
MODEL_FILE = "model.safetensors"  # the weights inside a training run folder


def write_tensors(path: Path, tensors: Mapping[str, Tensor], kind: str, header: Mapping[str, Any]) -> None:
    """``sealed.write_tensors`` for transporter files."""
    sealed.write_tensors(path, tensors, FORMAT, kind, header)


def read_tensors(path: Path, kind: str) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """``sealed.read_tensors`` for transporter files."""
    return sealed.read_tensors(path, FORMAT, kind)


def upgrade_file(path: Path, kind: str, out: Path | None = None) -> None:
    """``sealed.upgrade_file`` for transporter files (version 1 -> 2, tensors bit-identical)."""
    sealed.upgrade_file(path, FORMAT, kind, out)


def resolve_checkpoint(path: str | Path) -> Path:
    """A run folder means its ``model.safetensors``; a missing path raises ConfigError."""
    target = Path(path)
    if target.is_dir():
        target = target / MODEL_FILE
    if not target.is_file():
        raise ConfigError(f"transporter checkpoint not found: {target}")
    return target


def save_model(path: str | Path, model: TransporterNet, metadata: Mapping[str, Any] | None = None) -> None:
    """Write ``model`` (weights, config, ``metadata``) to the safetensors file ``path`` atomically."""
    header = {"config": model.config.model_dump(mode="json"), "metadata": dict(metadata or {})}
    write_tensors(Path(path), model.state_dict(), "model", header)


def load_model(path: str | Path, device: str | torch.device = "cpu") -> tuple[TransporterNet, dict[str, Any]]:
    """Load a checkpoint file or run folder; returns the model in eval mode and its metadata."""
    target = resolve_checkpoint(path)
    tensors, header = read_tensors(target, "model")
    config_data, metadata = header.get("config"), header.get("metadata", {})
    if not isinstance(config_data, dict) or not isinstance(metadata, dict):
        raise DataError(f"{target}: checkpoint header lacks its model config or metadata object")
    try:
        config = TransporterConfig.from_saved(config_data, source=f"{target} (config)")
    except ConfigError as err:
        raise DataError(str(err)) from None
    model = TransporterNet(config)
    try:
        model.load_state_dict(tensors, strict=True)
    except RuntimeError as err:
        raise DataError(f"{target}: weights do not fit its config: {err}") from None
    return model.to(device).eval(), dict(metadata)


@dataclass(frozen=True)
class ModelSummary:
    """Parameter counts and FLOPs (multiply-adds count 2) of one action at batch size 1."""

    pick_parameters: int
    place_parameters: int
    pick_flops: int
    place_flops: int
    height: int
    width: int
    n_rotations: int

    @property
    def parameters(self) -> int:
        """All parameters."""
        return self.pick_parameters + self.place_parameters

    @property
    def flops(self) -> int:
        """FLOPs of one pick plus one place evaluation."""
        return self.pick_flops + self.place_flops

    def as_text(self) -> str:
        """A few human-readable lines (for ``progport model info``)."""
        return "\n".join(
            [
                f"input {self.height}x{self.width}, {self.n_rotations} place rotations",
                f"parameters: pick {self.pick_parameters:,}, place {self.place_parameters:,}, total {self.parameters:,}",
                f"GFLOPs per action: pick {self.pick_flops / 1e9:.2f}, place {self.place_flops / 1e9:.2f}, "
                f"total {self.flops / 1e9:.2f}",
            ]
        )

    def as_dict(self) -> dict[str, int]:
        """Plain numbers, totals included (for JSON output)."""
        return {**asdict(self), "parameters": self.parameters, "flops": self.flops}


def _count(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def fft_correlation_flops(config: TransporterConfig) -> int:
    """Estimated FLOPs of the FFT correlation (torch's counter skips FFTs): 2.5 N log2 N per real transform."""
    shape_h, shape_w = config.height + config.crop_size, config.width + config.crop_size
    n = shape_h * shape_w
    per_fft = 2.5 * n * math.log2(n)
    d, r = config.feature_dim, config.n_rotations
    transforms = d + r * d + r  # key channels, kernel channels, one inverse per rotation
    products = 8 * r * d * shape_h * (shape_w // 2 + 1)  # complex multiply-adds
    return int(transforms * per_fft + products)


def summarize(model: TransporterNet) -> ModelSummary:
    """Count parameters and the FLOPs of Q_pick and Q_place on one zero observation.

    Convolutions, matrix products and the grouped-conv correlation are counted by
    ``torch.utils.flop_counter``; an FFT correlation is added as ``fft_correlation_flops``.
    """
    from torch.utils.flop_counter import FlopCounterMode

    cfg = model.config
    device = next(model.parameters()).device
    h, w = cfg.height, cfg.width
    zeros = torch.zeros(1, dtype=torch.long, device=device)
    batch = TransporterBatch(
        image=torch.zeros(1, 6, h, w, device=device),
        pick_map=torch.ones(1, 1, h, w, device=device),
        place_map=torch.ones(1, 1, h, w, device=device),
        action_id=zeros,
        relation_id=zeros,
        pick_pixel=torch.tensor([[h // 2, w // 2]], device=device),
        place_pixel=torch.tensor([[h // 2, w // 2]], device=device),
        place_rotation_bin=zeros,
    )
    text = torch.zeros(1, cfg.text_dim, device=device) if cfg.text_dim else None
    flops = []
    with torch.no_grad():
        for run in (
            lambda: model.pick(batch.image, batch.pick_map, batch.place_map, zeros, zeros, text),
            lambda: model.place(
                batch.image, batch.pick_map, batch.place_map, zeros, zeros, batch.pick_pixel, text
            ),
        ):
            counter = FlopCounterMode(display=False)
            with counter:
                run()
            flops.append(int(counter.get_total_flops()))
    if cfg.correlation == "fft":
        flops[1] += fft_correlation_flops(cfg)
    return ModelSummary(_count(model.pick), _count(model.place), flops[0], flops[1], h, w, cfg.n_rotations)
