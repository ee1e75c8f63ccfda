"""Checkpoints as single safetensors files (config + metadata + SHA-256 in the header), and a size summary.

A checkpoint holds the weights, the ``TransporterConfig`` as JSON, free-form JSON metadata and a
SHA-256, so bit rot, truncation and edits are detected on load; writes are atomic.
``summarize`` counts parameters and, with ``torch.utils.flop_counter``, the FLOPs of one action.

Format version 2: the header entry ``sha256`` is the SHA-256 of the whole file with that entry's
64 hex digits read as zeros: it covers the header size, every header byte (config, metadata, tensor
layout, padding) and all tensor bytes, so any changed byte is a ``DataError``. ``tensors_sha256``
(over the tensors only) is kept to tell a damaged tensor from a changed header. Version 1 files have
only ``tensors_sha256`` and are still read, with that weaker check (``upgrade_file`` reseals them).
"""

from __future__ import annotations

import hashlib
import json
import math
import re
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save
from torch import Tensor

from progport.backends.action.transporter.batch import TransporterBatch
from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import TransporterNet
from progport.errors import ConfigError, DataError
from progport.io.atomic import atomic_write_bytes

FORMAT = "progport-transporter"
FORMAT_VERSION = "2"
READABLE_VERSIONS = ("1", "2")  # version 1: the digest covers the tensors, not the header
MODEL_FILE = "model.safetensors"  # the weights inside a training run folder
DIGEST_KEY = "sha256"  # version 2: digest of the whole file (this value zeroed)
LEGACY_DIGEST_KEY = "tensors_sha256"  # digest of the tensors only (all that version 1 checks)
RESERVED = frozenset({"format", "format_version", "kind", DIGEST_KEY, LEGACY_DIGEST_KEY})
MAX_HEADER = 100_000_000  # bytes of JSON header (safetensors' own limit)
_UNSEALED = "0" * 64
_DIGEST_FIELD = re.compile(rb'"sha256":"([0-9a-f]{64})"')  # quotes inside JSON strings are escaped


def tensor_digest(tensors: Mapping[str, Tensor]) -> str:
    """SHA-256 over names, dtypes, shapes and raw bytes of ``tensors`` in name order."""
    digest = hashlib.sha256()
    for name in sorted(tensors):
        tensor = tensors[name].detach().cpu().contiguous()
        digest.update(f"{name}|{tensor.dtype}|{tuple(tensor.shape)}|".encode())
        digest.update(tensor.reshape(-1).view(torch.uint8).numpy().tobytes())
    return digest.hexdigest()


def _digest_span(data: bytes | memoryview, header_size: int) -> tuple[int, int] | None:
    """Where the hex digits of the one ``"sha256"`` header entry lie in ``data`` (None: not exactly one)."""
    found = list(_DIGEST_FIELD.finditer(bytes(data[8 : 8 + header_size])))
    if len(found) != 1:
        return None
    return 8 + found[0].start(1), 8 + found[0].end(1)


def file_digest(data: bytes | memoryview, span: tuple[int, int]) -> str:
    """SHA-256 of ``data`` with the bytes of ``span`` (the stored digest) read as ``"0" * 64``."""
    view = memoryview(data)
    digest = hashlib.sha256(view[: span[0]])
    digest.update(_UNSEALED.encode())
    digest.update(view[span[1] :])
    return digest.hexdigest()


def seal(data: bytes) -> bytes:
    """A version 2 file's bytes with its ``sha256`` entry (written as zeros) set to the file digest."""
    span = _digest_span(data, int.from_bytes(data[:8], "little"))
    if span is None:
        raise ValueError("no unique sha256 entry to seal")
    return data[: span[0]] + file_digest(data, span).encode() + data[span[1] :]


def write_tensors(path: Path, tensors: Mapping[str, Tensor], kind: str, header: Mapping[str, Any]) -> None:
    """Atomically write ``tensors`` with JSON ``header`` values, a format tag and the file's digest."""
    clash = RESERVED & set(header)
    if clash:
        raise ConfigError(f"checkpoint header keys {sorted(clash)} are reserved")
    cpu = {name: t.detach().cpu().contiguous() for name, t in tensors.items()}
    meta = {key: json.dumps(value) for key, value in header.items()}
    meta.update(format=FORMAT, format_version=FORMAT_VERSION, kind=kind, sha256=_UNSEALED)
    meta[LEGACY_DIGEST_KEY] = tensor_digest(cpu)
    atomic_write_bytes(path, seal(st_save(cpu, metadata=meta)))


def _metadata(path: Path, data: bytes) -> tuple[int, dict[str, str]]:
    """The header size and the ``__metadata__`` strings of a safetensors file, checked for shape."""
    if len(data) < 8:
        raise DataError(f"{path} is not a safetensors file ({len(data)} bytes; truncated?)")
    size = int.from_bytes(data[:8], "little")
    if size > min(len(data) - 8, MAX_HEADER):
        raise DataError(
            f"{path} is not a readable safetensors file (header size {size} in a {len(data)}-byte file; "
            "truncated or corrupt?)"
        )
    try:
        parsed = json.loads(data[8 : 8 + size].decode("utf-8"))
    except (ValueError, RecursionError) as err:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise DataError(f"{path} is not a readable safetensors file (header is not JSON: {err})") from None
    meta = parsed.get("__metadata__") if isinstance(parsed, dict) else None
    if not isinstance(meta, dict) or not all(isinstance(v, str) for v in meta.values()):
        raise DataError(f"{path} is not a progport transporter file (its header has no string metadata)")
    return size, meta


def read_tensors(path: Path, kind: str) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """Read and verify a file written by ``write_tensors``; any corruption raises DataError naming it."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise DataError(f"cannot read checkpoint {path}: {err.strerror or err}") from None
    size, meta = _metadata(path, data)
    if meta.get("format") != FORMAT or meta.get("kind") != kind:
        raise DataError(f"{path} is not a progport transporter {kind} file")
    version = meta.get("format_version")
    if version not in READABLE_VERSIONS:
        raise DataError(
            f"{path} has format version {version!r}; this progport reads {', '.join(READABLE_VERSIONS)}"
        )
    sealed = True
    if version == "2":
        span = _digest_span(data, size)
        if span is None or meta.get(DIGEST_KEY) != data[span[0] : span[1]].decode():
            raise DataError(f"{path} is corrupt: its header has no valid {DIGEST_KEY!r} entry")
        sealed = file_digest(data, span) == meta[DIGEST_KEY]
    try:
        tensors = st_load(data)
    except (SafetensorError, ValueError, TypeError, RuntimeError) as err:
        raise DataError(f"{path} is not a readable safetensors file (truncated or corrupt?): {err}") from None
    if (version == "1" or not sealed) and tensor_digest(tensors) != meta.get(LEGACY_DIGEST_KEY):
        raise DataError(f"{path} is corrupt: its tensors do not match the SHA-256 stored in its header")
    if not sealed:
        raise DataError(
            f"{path} is corrupt or was edited: its header does not match the SHA-256 stored in it"
        )
    header = {}
    for key, value in meta.items():
        if key in RESERVED:
            continue
        try:
            header[key] = json.loads(value)
        except (ValueError, RecursionError) as err:
            raise DataError(f"{path}: header entry {key!r} is not JSON ({err})") from None
    return tensors, header


def upgrade_file(path: Path, kind: str, out: Path | None = None) -> None:
    """Rewrite a version 1 file (checked with its tensor digest) as version 2: same tensors, same header.

    The tensors are copied as they were read (bit-identical); the header entries keep their exact JSON
    text. Writes ``out`` (default: ``path`` itself) atomically.
    """
    data = path.read_bytes()
    _, meta = _metadata(path, data)
    tensors, _ = read_tensors(path, kind)
    if meta.get("format_version") != "1":
        raise DataError(f"{path} has format version {meta.get('format_version')!r}, not '1'")
    entries = {key: value for key, value in meta.items() if key not in RESERVED}
    entries.update(format=FORMAT, format_version=FORMAT_VERSION, kind=kind, sha256=_UNSEALED)
    entries[LEGACY_DIGEST_KEY] = meta[LEGACY_DIGEST_KEY]  # verified by read_tensors above
    atomic_write_bytes(out or path, seal(st_save(tensors, metadata=entries)))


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
    flops = []
    with torch.no_grad():
        for run in (
            lambda: model.pick(batch.image, batch.pick_map, batch.place_map, zeros, zeros),
            lambda: model.place(batch.image, batch.pick_map, batch.place_map, zeros, zeros, batch.pick_pixel),
        ):
            counter = FlopCounterMode(display=False)
            with counter:
                run()
            flops.append(int(counter.get_total_flops()))
    if cfg.correlation == "fft":
        flops[1] += fft_correlation_flops(cfg)
    return ModelSummary(_count(model.pick), _count(model.place), flops[0], flops[1], h, w, cfg.n_rotations)
