"""The plugin registry: decorator registration, entry-point discovery, helpful unknown-name errors."""

from __future__ import annotations

import pytest

from progport.backends.action import ACTION
from progport.backends.grounding import GROUNDING
from progport.errors import ConfigError, UnknownNameError
from progport.registry import Registry


def test_register_and_get() -> None:
    reg: Registry[int] = Registry("widget")
    reg.register("a")(1)
    reg.add("b", 2)
    assert reg.get("a") == 1
    assert reg.names() == ["a", "b"]
    assert "a" in reg and "zzz" not in reg


def test_duplicate_registration_is_an_error() -> None:
    reg: Registry[int] = Registry("widget")
    reg.add("a", 1)
    with pytest.raises(ConfigError, match="registered twice"):
        reg.add("a", 2)


def test_unknown_name_lists_choices_and_suggests() -> None:
    reg: Registry[int] = Registry("widget")
    reg.add("oracle", 1)
    reg.add("maskclip", 2)
    with pytest.raises(UnknownNameError) as err:
        reg.get("orcale")
    message = str(err.value)
    assert "did you mean 'oracle'" in message
    assert "valid: maskclip, oracle" in message


def test_builtin_backends_come_from_entry_points() -> None:
    assert {"gt", "oracle", "maskclip"} <= set(GROUNDING.names())
    assert {"heuristic", "transporter"} <= set(ACTION.names())
    assert GROUNDING.get("oracle").name == "oracle"
    assert ACTION.get("heuristic").name == "heuristic"
