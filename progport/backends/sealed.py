"""Sealed safetensors files: tensors + JSON header + a SHA-256 of the whole file, written atomically.

Format version 2: the header entry ``sha256`` is the SHA-256 of the whole file with that entry's
64 hex digits read as zeros: it covers the header size, every header byte (config, metadata, tensor
layout, padding) and all tensor bytes, so any changed byte is a ``DataError``. ``tensors_sha256``
(over the tensors only) is kept to tell a damaged tensor from a changed header. Version 1 files have
only ``tensors_sha256`` and are still read, with that weaker check (``upgrade_file`` reseals them).
Each file names its ``format`` (e.g. ``progport-transporter``) and ``kind`` (``model``, ``training-state``).
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch
from safetensors import SafetensorError
from safetensors.torch import load as st_load
from safetensors.torch import save as st_save
from torch import Tensor

from progport.errors import ConfigError, DataError, DivergedError
from progport.io import jsonfile
from progport.io.atomic import atomic_write_bytes
from progport.io.safetensors_header import canonical

FORMAT_VERSION = "2"
READABLE_VERSIONS = ("1", "2")  # version 1: the digest covers the tensors, not the header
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


def write_tensors(
    path: Path, tensors: Mapping[str, Tensor], form: str, kind: str, header: Mapping[str, Any]
) -> None:
    """Atomically write ``tensors`` with JSON ``header`` values, a format tag and the file's digest."""
    clash = RESERVED & set(header)
    if clash:
        raise ConfigError(f"checkpoint header keys {sorted(clash)} are reserved")
    cpu = {name: t.detach().cpu().contiguous() for name, t in tensors.items()}
    bad = non_finite(cpu)
    if bad is not None:  # a diverged training: the file keeps its last finite contents
        raise DivergedError(
            f"{path}: not written: tensor {bad!r} holds NaN or infinite values (the training diverged); "
            "the file keeps what it held"
        )
    meta = {key: json.dumps(value) for key, value in header.items()}
    meta.update(format=form, format_version=FORMAT_VERSION, kind=kind, sha256=_UNSEALED)
    meta[LEGACY_DIGEST_KEY] = tensor_digest(cpu)
    atomic_write_bytes(path, seal(canonical(st_save(cpu, metadata=meta))))


def _metadata(path: Path, data: bytes, form: str) -> tuple[int, dict[str, str]]:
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
        parsed = jsonfile.loads(data[8 : 8 + size].decode("utf-8"), str(path))
    except (ValueError, RecursionError) as err:  # UnicodeDecodeError and JSONDecodeError are ValueErrors
        raise DataError(f"{path} is not a readable safetensors file (header is not JSON: {err})") from None
    meta = parsed.get("__metadata__") if isinstance(parsed, dict) else None
    if not isinstance(meta, dict) or not all(isinstance(v, str) for v in meta.values()):
        raise DataError(f"{path} is not a {form} file (its header has no string metadata)")
    return size, meta


def file_format(path: Path) -> str | None:
    """The ``format`` tag of a sealed file (e.g. ``progport-grounding``), read from its header only, so a
    command can pick the reader; None for anything unreadable (the reader then says what is wrong)."""
    try:
        with path.open("rb") as handle:
            size = int.from_bytes(handle.read(8), "little")
            if not 0 < size <= MAX_HEADER:
                return None
            meta = json.loads(handle.read(size).decode("utf-8")).get("__metadata__")
    except (OSError, ValueError, AttributeError, RecursionError):
        return None
    form = meta.get("format") if isinstance(meta, dict) else None
    return form if isinstance(form, str) else None


def _read_checked(path: Path, form: str, kind: str) -> tuple[bytes, dict[str, str], bool]:
    """The bytes and ``__metadata__`` of a file written by ``write_tensors``, its format, kind and version
    checked, and whether its whole-file SHA-256 matches (True for version 1, which has none)."""
    try:
        data = path.read_bytes()
    except OSError as err:
        raise DataError(f"cannot read checkpoint {path}: {err.strerror or err}") from None
    size, meta = _metadata(path, data, form)
    if meta.get("format") != form or meta.get("kind") != kind:
        raise DataError(f"{path} is not a {form.replace('-', ' ')} {kind} file")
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
    return data, meta, sealed


def read_header(path: Path, form: str, kind: str) -> dict[str, Any]:
    """The JSON header of a file written by ``write_tensors``, without building its tensors (a command's
    checks before work): a version 2 file whose whole-file SHA-256 matches is read no further; anything
    else is read by ``read_tensors``, which names what is wrong."""
    _, meta, sealed = _read_checked(path, form, kind)
    if meta.get("format_version") != "2" or not sealed:
        return read_tensors(path, form, kind)[1]
    return _header_entries(path, meta)


def read_tensors(path: Path, form: str, kind: str) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """Read and verify a file written by ``write_tensors``; any corruption raises DataError naming it."""
    data, meta, sealed = _read_checked(path, form, kind)
    version = meta["format_version"]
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
    bad = non_finite(tensors)  # a diverged run's weights would load and ground nothing, silently
    if bad is not None:
        raise DataError(
            f"{path}: tensor {bad!r} holds NaN or infinite values (written by a training that diverged?); "
            "use an earlier checkpoint"
        )
    return tensors, _header_entries(path, meta)


def _header_entries(path: Path, meta: Mapping[str, str]) -> dict[str, Any]:
    """The header values ``write_tensors`` was given (every non-reserved metadata entry, parsed as JSON)."""
    header = {}
    for key, value in meta.items():
        if key in RESERVED:
            continue
        try:
            header[key] = jsonfile.loads(value, f"{path}: header entry {key!r}")
        except (ValueError, RecursionError) as err:
            raise DataError(f"{path}: header entry {key!r} is not JSON ({err})") from None
    return header


def non_finite(tensors: Mapping[str, Tensor]) -> str | None:
    """The name of the first floating-point tensor holding NaN or an infinity, or None."""
    for name, tensor in tensors.items():
        if tensor.is_floating_point() and not bool(torch.isfinite(tensor).all()):
            return name
    return None


def header_dict(header: Mapping[str, Any], key: str, path: Path, required: bool = True) -> dict[str, Any]:
    """``header[key]``, which must be a JSON object (absent and not ``required``: {}); else one DataError
    naming the file and the field (a hand-made header can hold anything: the seal is a plain SHA-256)."""
    if key not in header and not required:
        return {}
    value = header.get(key)
    if not isinstance(value, dict):
        raise DataError(f"{path}: header field {key!r} must be a JSON object, not {_kind(value)}")
    return value


def string_list(value: Any, path: Path, field: str) -> list[str]:
    """``value`` as a list of strings, else one DataError naming the file and the field."""
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise DataError(f"{path}: header field {field!r} must be a list of strings, not {_kind(value)}")
    return value


def _kind(value: Any) -> str:
    return "nothing" if value is None else f"{type(value).__name__} {json.dumps(value)[:40]}"


def upgrade_file(path: Path, form: str, kind: str, out: Path | None = None) -> None:
    """Rewrite a version 1 file (checked with its tensor digest) as version 2: same tensors, same header.

    The tensors are copied as they were read (bit-identical); the header entries keep their exact JSON
    text. Writes ``out`` (default: ``path`` itself) atomically.
    """
    data = path.read_bytes()
    _, meta = _metadata(path, data, form)
    tensors, _ = read_tensors(path, form, kind)
    if meta.get("format_version") != "1":
        raise DataError(f"{path} has format version {meta.get('format_version')!r}, not '1'")
    entries = {key: value for key, value in meta.items() if key not in RESERVED}
    entries.update(format=form, format_version=FORMAT_VERSION, kind=kind, sha256=_UNSEALED)
    entries[LEGACY_DIGEST_KEY] = meta[LEGACY_DIGEST_KEY]  # verified by read_tensors above
    atomic_write_bytes(out or path, seal(canonical(st_save(tensors, metadata=entries))))


def optimizer_parts(optimizer: torch.optim.Optimizer) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """An optimizer's state as ``optim.<param>.<key>`` tensors plus a JSON header (groups, scalars)."""
    state = optimizer.state_dict()
    tensors: dict[str, Tensor] = {}
    scalars: dict[str, dict[str, Any]] = {}
    for pid, entries in state["state"].items():
        for key, value in entries.items():
            if isinstance(value, Tensor):
                tensors[f"optim.{pid}.{key}"] = value
            else:
                scalars.setdefault(str(pid), {})[key] = value
    return tensors, {"param_groups": state["param_groups"], "scalars": scalars}


def restore_optimizer(
    optimizer: torch.optim.Optimizer, tensors: dict[str, Tensor], header: dict[str, Any], device: torch.device
) -> None:
    """Load ``optimizer_parts`` output back into ``optimizer`` (moments moved to ``device``)."""
    state: dict[int, dict[str, Any]] = {}
    for name, value in tensors.items():
        if name.startswith("optim."):
            _, pid, key = name.split(".", 2)
            # Adam keeps its step counter on the CPU unless capturable/fused; keep each tensor where it was.
            state.setdefault(int(pid), {})[key] = value if value.dim() == 0 else value.to(device)
    for pid, entries in header["scalars"].items():
        state.setdefault(int(pid), {}).update(entries)
    optimizer.load_state_dict({"state": state, "param_groups": header["param_groups"]})


def training_state_tensors(
    model: torch.nn.Module, optimizer: torch.optim.Optimizer
) -> tuple[dict[str, Tensor], dict[str, Any]]:
    """What a trainer's state file holds of its model and optimizer: the weights as ``model.<name>``
    tensors beside the optimizer's (``optimizer_parts``), and the optimizer's header entry."""
    tensors = {f"model.{name}": value for name, value in model.state_dict().items()}
    optim_tensors, optim_header = optimizer_parts(optimizer)
    tensors.update(optim_tensors)
    return tensors, optim_header


def restore_training_state(
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    tensors: dict[str, Tensor],
    optim_header: dict[str, Any],
    device: torch.device,
) -> None:
    """Load ``training_state_tensors`` output back: every weight (strictly), then the optimizer. Raises
    what ``load_state_dict`` raises (RuntimeError, KeyError, ValueError, TypeError); the caller names its file."""
    weights = {k[len("model.") :]: v for k, v in tensors.items() if k.startswith("model.")}
    model.load_state_dict(weights, strict=True)
    restore_optimizer(optimizer, tensors, optim_header, device)


def check_same_run(path: Path, saved: Mapping[str, Any], wanted: Mapping[str, Any]) -> None:
    """Refuse to resume the state file ``path`` for a run whose record differs from the one it was saved
    with (a ConfigError naming the entries that differ)."""
    if saved == wanted:
        return
    keys = set(saved) | set(wanted)
    changed = sorted(k for k in keys if k not in saved or k not in wanted or saved[k] != wanted[k])
    raise ConfigError(f"{path} was saved with a different {', '.join(changed)}: start a new --out instead")
