"""OpenAI's CLIP release files (TorchScript archives) as an open_clip architecture and a state dict.

The archive is opened with TorchScript's own loader (its restricted C++ unpickler, never Python's
pickle), only its tensors are kept, and the architecture is inferred from their shapes as OpenAI's
``build_model`` does. open_clip's own reader of these files is gone in open_clip 4, so this works on
every supported open_clip release alike.
"""

from __future__ import annotations

import re
import warnings
import zipfile
from pathlib import Path
from typing import Any

import torch

from progport.errors import DataError

_HEAD_WIDTH = 64  # OpenAI's CLIPs use 64-wide attention heads in both towers


def is_torchscript(path: Path) -> bool:
    """Whether ``path`` is a TorchScript archive (a zip holding ``code/`` and ``constants.pkl``)."""
    if not zipfile.is_zipfile(path):
        return False
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    return any(name.endswith("/constants.pkl") or "/code/" in name for name in names)


def read_torchscript_state(path: Path) -> dict[str, torch.Tensor]:
    """Float32 tensors of a TorchScript CLIP archive, keyed as in OpenAI's (= open_clip's) state dict."""
    load = getattr(torch.jit, "load", None)
    if load is None:
        raise DataError(
            f"{path} is an OpenAI TorchScript file, which this torch ({torch.__version__}) cannot open; "
            "convert it to .safetensors with an older torch (see docs/maskclip.md)"
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # torch.jit's deprecation notices
        module = load(str(path), map_location="cpu")
    state = {key: value.detach() for key, value in module.state_dict().items()}
    return {key: value.float() if value.is_floating_point() else value for key, value in state.items()}


def _count(state: dict[str, Any], pattern: str) -> int:
    """How many distinct indices ``{i}`` the keys matching ``pattern`` (a regex with one group) hold."""
    regex = re.compile(pattern)
    return len({match.group(1) for key in state if (match := regex.match(key))})


def _shape(state: dict[str, torch.Tensor], key: str, path: Path) -> tuple[int, ...]:
    if key not in state:
        raise DataError(f"OpenAI CLIP file {path} lacks {key!r}: not a CLIP checkpoint")
    return tuple(state[key].shape)


def infer_architecture(state: dict[str, torch.Tensor], path: Path) -> dict[str, Any]:
    """The open_clip CLIP config (``CLIP(**config)``) whose state dict has the shapes of ``state``."""
    if "visual.proj" in state:
        width, _, patch, _ = _shape(state, "visual.conv1.weight", path)
        tokens = _shape(state, "visual.positional_embedding", path)[0]
        grid = round((tokens - 1) ** 0.5)
        vision: dict[str, Any] = {
            "image_size": patch * grid,
            "patch_size": patch,
            "width": width,
            "layers": _count(state, r"visual\.transformer\.resblocks\.(\d+)\.attn\.in_proj_weight$"),
            "head_width": _HEAD_WIDTH,
        }
    else:
        width = _shape(state, "visual.layer1.0.conv1.weight", path)[0]
        grid = round((_shape(state, "visual.attnpool.positional_embedding", path)[0] - 1) ** 0.5)
        vision = {
            "image_size": grid * 32,
            "width": width,
            "layers": [_count(state, rf"visual\.layer{block}\.(\d+)\.") for block in (1, 2, 3, 4)],
            "head_width": _HEAD_WIDTH,
        }
    text_width = _shape(state, "ln_final.weight", path)[0]
    text = {
        "context_length": _shape(state, "positional_embedding", path)[0],
        "vocab_size": _shape(state, "token_embedding.weight", path)[0],
        "width": text_width,
        "heads": max(1, text_width // _HEAD_WIDTH),
        "layers": _count(state, r"transformer\.resblocks\.(\d+)\."),
    }
    embed_dim = _shape(state, "text_projection", path)[1]
    return {"embed_dim": embed_dim, "quick_gelu": True, "vision_cfg": vision, "text_cfg": text}
