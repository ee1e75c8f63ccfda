"""Deprecated names (issue 29 item 2: one meaning per name) still import, and warn when they do."""

from __future__ import annotations

import importlib
import sys
from types import ModuleType

import pytest


def fresh_import(name: str) -> ModuleType:
    """Import ``name`` anew (a cached module would not warn again)."""
    sys.modules.pop(name, None)
    return importlib.import_module(name)


def test_executors_is_an_alias_of_runners_and_warns() -> None:
    from progport import runners

    with pytest.warns(DeprecationWarning, match=r"progport\.executors is deprecated: import progport\.runners"):
        old = fresh_import("progport.executors")
    assert old.Executor is runners.WorkPool
    assert old.PoolExecutor is runners.ProcessPool
    assert old.RayExecutor is runners.RayPool
    assert old.ExecutorConfig is runners.PoolConfig
    assert old.open_executor is runners.open_pool
    assert old.WorkerLost is runners.WorkerLost and old.Resources is runners.Resources
    with old.open_executor(old.ExecutorConfig()) as pool:  # the old spelling still runs work
        assert isinstance(pool, runners.WorkPool) and list(pool.map(abs, [-2])) == [(-2, 2)]


def test_the_policy_exception_is_instruction_not_understood_and_parse_failure_warns() -> None:
    import pickle

    import progport
    from progport.ccg import ParseFailure
    from progport.dsl.executor import ExecutionError
    from progport.pipeline.rollout import policy

    assert progport.InstructionNotUnderstood is policy.InstructionNotUnderstood
    assert issubclass(policy.InstructionNotUnderstood, ExecutionError)
    with pytest.warns(DeprecationWarning, match="catch InstructionNotUnderstood"):
        old = policy.ParseFailure
    assert old is policy.InstructionNotUnderstood and old is not ParseFailure  # one ParseFailure: the parser's
    failure = ParseFailure("unknown word 'blorp'")
    err = pickle.loads(pickle.dumps(policy.InstructionNotUnderstood("cannot parse 'blorp': x", failure)))
    assert str(err) == "cannot parse 'blorp': x" and err.failure == failure
    with pytest.raises(AttributeError):
        _ = policy.NoSuchName  # type: ignore[attr-defined]


def test_program_policy_raises_instruction_not_understood_with_the_parsers_failure() -> None:
    """A sentence with no reading: the policy's exception carries the parser's ``ParseFailure``."""
    import numpy as np

    from progport.backends.action import create_action
    from progport.backends.grounding import create_grounding
    from progport.ccg import Parser
    from progport.ccg.results import ParseFailure
    from progport.core.records import Observation
    from progport.dsl.executor import ProgramExecutor
    from progport.pipeline.rollout.parsing import InstructionCache
    from progport.pipeline.rollout.policy import InstructionNotUnderstood, ProgramPolicy

    policy = ProgramPolicy(
        InstructionCache(Parser()), ProgramExecutor(create_grounding("oracle")), create_action("heuristic")
    )
    obs = Observation(np.zeros((320, 160, 3), np.uint8), np.zeros((320, 160), np.float32), "blorp the zyx")
    with pytest.raises(InstructionNotUnderstood, match=r"^cannot parse 'blorp the zyx': ") as caught:
        policy.decide(obs)
    assert isinstance(caught.value.failure, ParseFailure)
    assert str(caught.value) == f"cannot parse 'blorp the zyx': {caught.value.failure.message}"


@pytest.mark.parametrize(
    ("module", "new"),
    [
        ("progport.backends.action.transporter.config", "TransporterTrainConfig"),
        ("progport.backends.grounding.learned.config", "GroundingTrainConfig"),
    ],
)
def test_train_config_is_a_deprecated_alias_in_each_module(module: str, new: str) -> None:
    """Two ``TrainConfig`` classes became two names; the old one imports (``from ... import``) and warns."""
    loaded = importlib.import_module(module)
    with pytest.warns(DeprecationWarning, match=f"TrainConfig is deprecated: use {new}"):
        exec(f"from {module} import TrainConfig as old", namespace := {})
    assert namespace["old"] is getattr(loaded, new)
    assert namespace["old"]().model_dump() == getattr(loaded, new)().model_dump()
    with pytest.raises(AttributeError):
        _ = loaded.NoSuchName


@pytest.mark.parametrize(
    ("old", "new", "names"),
    [
        ("progport.tasks.oracle", "progport.tasks.demonstrator", {"pick_place_action": "pick_place_action"}),
        ("progport.tasks.oracle_run", "progport.tasks.demonstrator_run", {"run_oracle": "run_demonstrator"}),
    ],
)
def test_demonstrator_modules_keep_their_oracle_aliases(old: str, new: str, names: dict[str, str]) -> None:
    """The scripted demonstrator's old module names import (and warn); "oracle" is the grounding's name."""
    current = importlib.import_module(new)
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated: import {new}"):
        module = fresh_import(old)
    for was, now in names.items():
        assert getattr(module, was) is getattr(current, now)


@pytest.mark.parametrize(
    ("old", "new", "names"),
    [
        ("progport.ccg.learned", "progport.ccg.user_lexicon",
         ["FORMAT", "LearnedWord", "read_learned", "write_learned", "load_with_learned", "update_learned",
          "check_learned", "merged", "writable_problem"]),
        ("progport.pipeline.grounding.train", "progport.pipeline.learned_grounding.train",
         ["GroundingTrainRunConfig", "check_grounding_run_folder", "grounding_train_run", "demo_observations"]),
        ("progport.pipeline.grounding.evaluate", "progport.pipeline.learned_grounding.evaluate",
         ["grounding_eval", "miou_interval", "iou_interval", "ConceptScore", "mask_grid_png"]),
    ],
)  # fmt: skip
def test_user_lexicon_and_learned_grounding_old_modules_warn(old: str, new: str, names: list[str]) -> None:
    """The user lexicon and the learned grounding's runs moved (issue 29 item 2); the old modules re-export."""
    current = importlib.import_module(new)
    with pytest.warns(DeprecationWarning, match=f"{old} is deprecated: import {new}"):
        module = fresh_import(old)
    for name in names:
        assert getattr(module, name) is getattr(current, name)
    assert set(module.__all__) <= set(dir(current))
    with pytest.warns(DeprecationWarning, match=r"progport\.pipeline\.grounding is deprecated"):
        fresh_import("progport.pipeline.grounding")


def test_the_user_lexicon_keeps_its_file_format_name() -> None:
    """External scripts read the file: its format name and version stay what they were."""
    from progport.ccg import user_lexicon

    assert (user_lexicon.FORMAT, user_lexicon.VERSION) == ("progport-learned-lexicon", 1)


def test_nothing_in_the_package_imports_a_deprecated_alias() -> None:
    """Only outside code may import the aliases: the library, with deprecations as errors, imports cleanly."""
    import ast
    import subprocess
    import sys
    from pathlib import Path

    aliases = {"progport.executors", "progport.tasks.oracle", "progport.tasks.oracle_run", "progport.ccg.learned",
               "progport.pipeline.grounding"}  # fmt: skip
    root = Path(__file__).resolve().parents[2] / "progport"
    alias_files = {"executors.py", "tasks/oracle.py", "tasks/oracle_run.py", "ccg/learned.py"}
    found = []
    for path in sorted(root.rglob("*.py")):
        where = path.relative_to(root).as_posix()
        if where in alias_files or where.startswith("pipeline/grounding/"):
            continue
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            named = [a.name for a in node.names] if isinstance(node, ast.Import) else []
            if isinstance(node, ast.ImportFrom) and node.module:
                named = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            found += [f"{path.relative_to(root)}: {n}" for n in named if n in aliases
                      or any(n.startswith(a + ".") for a in aliases)]  # fmt: skip
    assert found == []
    commands = "progport.cli, progport.commands.parse, progport.commands.lexicon, progport.commands.grounding"
    code = f"import {commands}, progport.pipeline.clip.evaluate"
    subprocess.run([sys.executable, "-W", "error::DeprecationWarning", "-c", code], check=True, timeout=120)


def test_env_oracle_action_is_the_demonstrator_action_and_warns() -> None:
    """Same action from both names on the same state; the old name warns, and keeps its error text."""
    from progport.errors import ConfigError
    from progport.tasks.env import TabletopEnv

    env = TabletopEnv("put-blocks-in-bowls", split="test")
    try:
        with pytest.raises(ConfigError, match=r"^call reset\(\) before demonstrator_action\(\)$"):
            env.demonstrator_action()
        with pytest.warns(DeprecationWarning), pytest.raises(ConfigError, match=r"before oracle_action\(\)$"):
            env.oracle_action()
        env.reset(seed=10001)
        action = env.demonstrator_action()
        with pytest.warns(DeprecationWarning, match=r"call demonstrator_action\(\)"):
            assert env.oracle_action() == action
    finally:
        env.close()


def test_type_oracle_is_grammar_types_and_warns() -> None:
    """The parser's ``TypeOracle`` (the semantic types a grammar gives its categories) is ``GrammarTypes``."""
    from progport.ccg import rules
    from progport.ccg.parser import Parser

    with pytest.warns(DeprecationWarning, match="TypeOracle is deprecated: use GrammarTypes"):
        old = rules.TypeOracle  # type: ignore[attr-defined]
    assert old is rules.GrammarTypes
    assert isinstance(Parser().matcher.grammar, rules.GrammarTypes)  # what the chart asks for types
