"""Builds the open_clip model for MaskCLIP and fills it with user-supplied weights, offline.

The architecture is built with ``pretrained=None`` (random weights), then a local checkpoint is
loaded safely (safetensors, or ``torch.load(weights_only=True)``); OpenAI's TorchScript files are read
by ``openai_archive`` (tensors only, architecture from their shapes). No path unpickles Python objects.
Nothing is downloaded: a ``pretrained`` option must name a local file (``MaskCLIPConfig`` refuses tags).
"""

from __future__ import annotations

import difflib
import logging
import os
import pickle
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final, Literal

import open_clip
import torch
from open_clip.model import resize_pos_embed
from safetensors import SafetensorError
from torch import nn

from progport.backends.device import resolve_device
from progport.backends.grounding.maskclip.builtin import (
    WEIGHTS_DIR,
    builtin_available,
    builtin_path,
    is_builtin,
)
from progport.backends.grounding.maskclip.checkpoint import read_architecture
from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, RN50, VIT_B16, MaskCLIPConfig
from progport.backends.grounding.maskclip.openai_archive import (
    infer_architecture,
    is_torchscript,
    read_torchscript_state,
)
from progport.errors import ConfigError, DataError, UnknownNameError

log = logging.getLogger(__name__)

STATE_DICT_SUFFIXES: Final = (".safetensors", ".pt", ".pth", ".bin")
_NOT_WEIGHTS: Final = ("input_resolution", "context_length", "vocab_size")  # ints in OpenAI files
_READ_ERRORS: Final = (OSError, RuntimeError, ValueError, EOFError, pickle.UnpicklingError, SafetensorError)


@dataclass(frozen=True)
class WeightsSource:
    """Where the CLIP weights come from: a local file, and who said so."""

    kind: Literal["checkpoint"]
    value: str
    origin: str


@dataclass(frozen=True)
class LoadedCLIP:
    """An open_clip CLIP model in eval mode on its device, its tokenizer, and where its weights came from."""

    model: open_clip.CLIP
    tokenizer: Callable[[list[str]], torch.Tensor]
    source: WeightsSource
    device: torch.device


def missing_weights_message(model_name: str) -> str:
    """The error shown when no weights were given: how to give them."""
    return (
        f"MaskCLIP needs CLIP weights: pass --clip-checkpoint PATH or set {CHECKPOINT_ENV} "
        f"(a .safetensors/.pt/.pth/.bin state dict or an OpenAI TorchScript .pt of {model_name}, or 'builtin' "
        "for progport's pretrained stand-in); "
        "progport never downloads them (a pretrained tag such as 'openai' is refused)"
    )


def resolve_weights(
    config: MaskCLIPConfig, environ: Mapping[str, str] | None = None, builtin: Path = WEIGHTS_DIR
) -> WeightsSource:
    """The checkpoint option, else the pretrained option (a local file), else the environment variable,
    else the stand-in shipped in ``builtin`` (with a notice); ``builtin`` as a value names the stand-in.
    None of them: ConfigError."""
    env = os.environ if environ is None else environ
    given = [
        (str(config.checkpoint) if config.checkpoint is not None else None, "option checkpoint"),
        (config.pretrained, "option pretrained"),
        (env.get(CHECKPOINT_ENV, "").strip() or None, f"${CHECKPOINT_ENV}"),
    ]
    for value, origin in given:
        if value is not None:
            if is_builtin(value):
                return WeightsSource("checkpoint", str(builtin_path(builtin)), f"{origin} (the builtin stand-in)")
            return WeightsSource("checkpoint", value, origin)
    if builtin_available(builtin):
        log.warning(
            "MaskCLIP: no CLIP weights given (--clip-checkpoint or $%s); using the builtin stand-in pretrained by "
            "progport (docs/vl-pretraining.md), not OpenAI's CLIP",
            CHECKPOINT_ENV,
        )
        return WeightsSource("checkpoint", str(builtin_path(builtin)), "the builtin stand-in (no weights given)")
    raise ConfigError(missing_weights_message(config.clip_model))


def build_architecture(config: MaskCLIPConfig) -> open_clip.CLIP:
    """The configured CLIP with random weights (what ``pretrained=None`` builds): nothing is downloaded."""
    if config.architecture is not None:
        architecture, label = dict(config.architecture), "architecture"
    else:
        check_model_name(config.clip_model)
        architecture, label = (
            open_clip.get_model_config(config.clip_model),
            f"open_clip model {config.clip_model}",
        )
    build = open_clip.CustomTextCLIP if architecture.pop("custom_text", False) else open_clip.CLIP
    try:
        return build(**architecture)
    except (TypeError, ValueError, AssertionError, KeyError) as error:
        raise ConfigError(f"{label}: not an open_clip CLIP config MaskCLIP can build: {error}") from None


def check_model_name(name: str) -> None:
    """An ``UnknownNameError`` with a did-you-mean when open_clip has no config called ``name``."""
    known = open_clip.list_models()
    if name not in known:
        by_lower = {known_name.lower(): known_name for known_name in known}
        close = difflib.get_close_matches(name.lower(), list(by_lower), n=1)
        hint = f"; did you mean {by_lower[close[0]]!r}?" if close else ""
        raise UnknownNameError(
            f"unknown open_clip model {name!r}{hint} (MaskCLIP is built for {VIT_B16} and {RN50}; "
            "open_clip.list_models() lists every name)"
        )


def read_error_reason(error: BaseException) -> str:
    """One line saying why a file did not load (torch's weights-only messages span many lines)."""
    text = re.sub(r"\x1b\[[0-9;]*m", "", str(error))
    marker = "WeightsUnpickler error:"
    if marker in text:
        detail = next((line.strip() for line in text.split(marker, 1)[1].splitlines() if line.strip()), "")
        return f"not a weights-only torch file of tensors ({detail.split('. Please use')[0]})"
    first = next((line.strip() for line in text.splitlines() if line.strip()), type(error).__name__)
    return first[:300]


def read_state_dict(path: Path) -> dict[str, torch.Tensor]:
    """Tensors of a safetensors / torch.save state dict (``weights_only=True``); unreadable -> DataError."""
    try:
        if path.suffix == ".safetensors":
            from safetensors.torch import load_file

            raw: Any = load_file(str(path), device="cpu")
        else:
            raw = torch.load(path, map_location="cpu", weights_only=True)
    except _READ_ERRORS as error:
        raise DataError(f"cannot read CLIP checkpoint {path}: {read_error_reason(error)}") from None
    if isinstance(raw, dict) and isinstance(raw.get("state_dict"), dict):
        raw = raw["state_dict"]  # open_clip training checkpoints
    if not isinstance(raw, dict) or not raw:
        raise DataError(f"CLIP checkpoint {path} holds a {type(raw).__name__}, not a state dict of tensors")
    state = {str(key).removeprefix("module."): value for key, value in raw.items()}
    for key in _NOT_WEIGHTS:
        state.pop(key, None)
    for key, value in state.items():
        if not isinstance(value, torch.Tensor):
            raise DataError(
                f"CLIP checkpoint {path}: entry {key!r} is a {type(value).__name__}, not a tensor"
            )
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise DataError(f"CLIP checkpoint {path}: entry {key!r} holds non-finite values")
    # half-precision files (the shipped stand-in, OpenAI's fp16 weights) run in float32 on the CPU
    return {key: value.float() if value.is_floating_point() else value for key, value in state.items()}


def load_state_into(model: nn.Module, state: dict[str, torch.Tensor], path: Path, label: str) -> None:
    """Load ``state`` strictly (BatchNorm counters aside); any mismatch is a DataError listing it."""
    resize_pos_embed(state, model)  # checkpoints made for another input size
    expected = model.state_dict()
    if "logit_scale" in state and "logit_scale" in expected:
        state["logit_scale"] = state["logit_scale"].reshape(expected["logit_scale"].shape)
    missing = [k for k in expected if k not in state and not k.endswith("num_batches_tracked")]
    unexpected = [k for k in state if k not in expected and not k.endswith("num_batches_tracked")]
    mismatched = [
        f"{k}: checkpoint {tuple(state[k].shape)} vs model {tuple(v.shape)}"
        for k, v in expected.items()
        if k in state and state[k].shape != v.shape
    ]
    if missing or unexpected or mismatched:
        looks = "a CLIP ResNet" if any(k.startswith("visual.layer1.") for k in state) else "a CLIP ViT"
        hint = (
            f"the file looks like {looks}: choose the matching clip_model ({VIT_B16} or {RN50})"
            if any(k.startswith("visual.") for k in state)
            else "the file holds no image tower (visual.*): not a CLIP (a progport grounding or transporter model?)"
        )
        parts = [
            f"{len(items)} {what} ({', '.join(items[:3])}{', ...' if len(items) > 3 else ''})"
            for what, items in (
                ("missing keys", missing),
                ("unexpected keys", unexpected),
                ("shape mismatches", mismatched),
            )
            if items
        ]
        raise DataError(
            f"CLIP checkpoint {path} does not fit model {label!r}: {'; '.join(parts)}; {hint}"
        )
    model.load_state_dict(state, strict=False)


def load_checkpoint_file(config: MaskCLIPConfig, source: WeightsSource) -> tuple[nn.Module, bool]:
    """(model, built from the ``clip_model`` name?) from a local file; TorchScript files and files with
    a stored architecture (``checkpoint.save_clip_checkpoint``) bring their own."""
    path = Path(source.value).expanduser()
    if not path.is_file():
        raise DataError(f"CLIP checkpoint {path} (from {source.origin}) does not exist or is not a file")
    if path.suffix not in STATE_DICT_SUFFIXES:
        raise DataError(
            f"CLIP checkpoint {path} (from {source.origin}) has suffix {path.suffix!r}; "
            f"expected one of {', '.join(STATE_DICT_SUFFIXES)}"
        )
    if is_torchscript(path):
        try:
            state = read_torchscript_state(path)
        except (*_READ_ERRORS, KeyError) as error:
            raise DataError(
                f"cannot load OpenAI TorchScript CLIP {path}: {read_error_reason(error)}"
            ) from None
        state = {key: value for key, value in state.items() if not key.endswith("attn_mask")}
        architecture = infer_architecture(state, path)
        model = build_architecture(config.model_copy(update={"architecture": architecture}))
        load_state_into(model, state, path, "OpenAI TorchScript")
        return model, False
    state = read_state_dict(path)  # before building: a bad file fails fast
    if config.architecture is None and (stored := read_architecture(path)) is not None:
        config = config.model_copy(update={"architecture": stored})  # a self-describing file
    model = build_architecture(config)
    named = config.architecture is None
    load_state_into(model, state, path, config.clip_model if named else "architecture")
    return model, named


def load_clip(
    config: MaskCLIPConfig, environ: Mapping[str, str] | None = None, builtin: Path = WEIGHTS_DIR
) -> LoadedCLIP:
    """The CLIP model MaskCLIP runs on, with weights from the configured source (``resolve_weights``),
    in eval mode on its device."""
    source = resolve_weights(config, environ, builtin)
    device = resolve_device(config.device)
    model, named = load_checkpoint_file(config, source)
    tokenizer = (
        open_clip.get_tokenizer(config.clip_model)
        if named
        else open_clip.SimpleTokenizer(context_length=int(getattr(model, "context_length", 77)))
    )
    log.info("MaskCLIP weights: %s %s (from %s)", source.kind, source.value, source.origin)
    return LoadedCLIP(model.to(device).eval(), tokenizer, source, device)
