"""Backend options: each backend class declares a frozen pydantic ``Options`` model, validated once."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError

from progport.errors import ConfigError


class NoOptions(BaseModel):
    """The options of a backend that takes none (any option given is an error)."""

    model_config = ConfigDict(frozen=True, extra="forbid")


def validation_message(error: ValidationError, model: type[BaseModel], where: str) -> str:
    """One line naming each bad field of ``error`` and what is wrong with it."""
    valid = ", ".join(sorted(model.model_fields)) or "none"
    parts = []
    for item in error.errors():
        field = ".".join(str(part) for part in item["loc"]) or "options"
        if item["type"] == "extra_forbidden":
            parts.append(f"unknown option {field!r} (valid: {valid})")
        elif not item["loc"]:  # a check of the whole model names its fields itself
            parts.append(str(item["msg"]).removeprefix("Value error, "))
        else:
            parts.append(f"option {field!r}: {str(item['msg']).removeprefix('Value error, ')}")
    return f"{where}: {'; '.join(parts)}"


def validated_options(cls: type, where: str, options: Mapping[str, Any] | BaseModel | None) -> BaseModel:
    """``options`` as ``cls.Options`` (a model instance passes through); problems -> one ConfigError."""
    model: type[BaseModel] = getattr(cls, "Options", NoOptions)
    if isinstance(options, model):
        return options
    try:
        return model(**dict(options or {}))
    except ValidationError as error:
        raise ConfigError(validation_message(error, model, where)) from None
    except ConfigError as error:  # models that describe their own errors (MaskCLIPConfig)
        raise ConfigError(f"{where}: {error}") from None
