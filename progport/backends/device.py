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
    if name.startswith("cuda:") and int(name[5:]) >= torch.cuda.device_count():
        count = torch.cuda.device_count()  # torch.device takes any index: the first tensor moved there failed
        raise ConfigError(
            f"device {name!r}: this machine has {count} CUDA GPU(s), cuda:0 to cuda:{count - 1}"
        )
    return torch.device(name)
