"""``act``, ``run`` and ``serve`` map their shared policy flags through one helper,
``progport.commands._options.policy_config`` (issue 29): the same ``RunConfig`` as the two steps it
replaced, and each command's checks in their old order (``serve``: the privileged-grounding refusal
comes before the flags are mapped)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
from cli_checks import refused

from progport.commands import _options as opt
from progport.errors import ConfigError

COMMANDS = {"act": "learned", "run": "oracle", "serve": "learned"}  # each command's default grounding


def _flags(**given: Any) -> dict[str, Any]:
    flags: dict[str, Any] = {
        "grounding": None,
        "action": "heuristic",
        "device": "cpu",
        "checkpoint": None,
        "clip_checkpoint": None,
        "grounding_checkpoint": None,
        "grounding_options": None,
        "lexicon": None,
    }
    return flags | given


@pytest.mark.parametrize(
    "given",
    [
        {},
        {"grounding": "gt"},
        {"grounding": "learned", "grounding_options": ["flip_average=true"]},
        {"action": "cliport"},  # reads the instruction: no grounding
    ],
)
@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_policy_config_is_the_two_steps_it_replaced(command: str, given: dict[str, Any]) -> None:
    flags = _flags(**given)
    grounding = opt.chosen_grounding(flags["grounding"], flags["action"], COMMANDS[command])
    before = opt.run_config(**{**flags, "grounding": grounding})
    chosen, config = opt.policy_config(COMMANDS[command], **flags)
    assert chosen == grounding
    assert config.model_dump(mode="json") == before.model_dump(mode="json")


def test_check_sees_the_chosen_grounding_before_the_config_is_built(tmp_path: Path) -> None:
    seen: list[str | None] = []

    def check(grounding: str | None) -> None:
        seen.append(grounding)
        raise ConfigError("checked first")

    bad = _flags(lexicon=tmp_path / "missing.lex")  # run_config would refuse this lexicon
    with pytest.raises(ConfigError, match="checked first"):
        opt.policy_config("oracle", **bad, check=check)
    assert seen == ["oracle"]
    with pytest.raises(ConfigError, match="--lexicon"):
        opt.policy_config("oracle", **bad)


def test_serve_refuses_a_privileged_grounding_before_mapping_its_flags(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    """Both mistakes given: the refusal of ``--grounding gt`` is the one line, as before the helper."""
    refused(
        capsys,
        ["serve", "--port", "0", "--grounding", "gt", "--action", "heuristic", "--lexicon", str(tmp_path / "no.lex")],
        "--grounding gt reads the simulator's segmentation",
    )


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_the_commands_map_their_flags_through_policy_config(command: str) -> None:
    import importlib
    import inspect

    source = inspect.getsource(importlib.import_module(f"progport.commands.{command}"))
    assert "opt.policy_config(" in source and "opt.run_config(" not in source
