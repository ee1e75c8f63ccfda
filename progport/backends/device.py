"""The one reading of a ``--device`` value for every torch backend: ``auto``, ``cpu`` or ``cuda[:n]``."""

from __future__ import annotations

import re

import torch

from progport.errors import ConfigError

DEVICE_PATTERN = re.compile(r"^(auto|cpu|cuda(:\d+)?)$")


def resolve_device(name: str) -> torch.device:
    """``auto`` = cuda when torch sees a GPU, else cpu; asking for cuda without one is a ConfigError."""
    if not DEVICE_PATTERN.match(name):
        raise ConfigError(f"unknown device {name!r} (valid: auto, cpu, cuda, cuda:N)")
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ConfigError(f"device {name!r} was asked for but torch sees no CUDA GPU on this machine")
    return torch.device(name)
