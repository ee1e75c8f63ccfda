"""``check_task``: the checks a task must pass (as ManiSkill's and Gymnasium's env checkers do).

Three checks, each a ``Check`` with ``ok`` and a one-line ``detail``:

- ``instructions``: the words the task declares (``Task.words``) are in the lexicon, and every
  instruction its template can produce (every filler of every slot, in every split the task
  offers) parses with the shipped lexicon and its program type-checks as a plan. Needs no simulator.
- ``determinism``: two resets with the same seed give identical observation bytes and instruction.
- ``oracle``: the scripted demonstrator succeeds (total reward > 0.99) on the first ``seeds`` seeds
  of the task's first split; the detail gives the rate.

It lives in ``pipeline`` because the instruction check needs the parser (``ccg``) and the simulator
(``tasks``), which sit side by side below it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from progport.errors import ConfigError

if TYPE_CHECKING:
    from progport.ccg.lexicon import Lexicon
    from progport.ccg.parser import Parser
    from progport.tasks.task import Task

MAX_CHECK_SEEDS = 1000  # oracle episodes a check may ask for (each takes seconds)
NO_TEMPLATE = 'the task declares no instruction template (set template = "..." on its class)'


@dataclass(frozen=True)
class Check:
    """The outcome of one check of one task."""

    name: str
    ok: bool
    detail: str


@dataclass(frozen=True)
class TaskReport:
    """Every check of one task; ``ok`` when all passed."""

    task: str
    checks: tuple[Check, ...]

    @property
    def ok(self) -> bool:
        """Whether every check passed."""
        return all(c.ok for c in self.checks)


def missing_words(words: Iterable[str], lexicon: Lexicon) -> list[str]:
    """The words of ``words`` the lexicon does not know (as they are or as a plural) and no vocabulary lists."""
    from progport.ccg.tokens import lemmatize
    from progport.core import vocabulary as vocab

    known = lexicon.words | vocab.all_words()
    return [w for w in words if lemmatize(w.lower(), known.__contains__) not in known]


def check_instructions(task: str | type[Task], parser: Parser | None = None) -> Check:
    """Parse and type-check every instruction ``task`` (an id or a task class) can produce, in every split.

    First the task's declared ``words`` must all be known to the lexicon: a parse could otherwise
    succeed by bootstrapping a word the lexicon was meant to have.
    """
    from progport.ccg import Parser, load_lexicon
    from progport.dsl.errors import DslTypeError
    from progport.dsl.typecheck import typecheck
    from progport.tasks.instruction_sets import covering_instructions
    from progport.tasks.registry import get_task

    cls = get_task(task) if isinstance(task, str) else task
    if not cls.template:
        return Check("instructions", False, NO_TEMPLATE)
    parser = parser if parser is not None else Parser(load_lexicon())
    missing = missing_words(cls.words, parser.lexicon)
    if missing:
        names = ", ".join(repr(w) for w in missing)
        return Check("instructions", False, f"the task's words {names} are not in the lexicon (add entries)")
    count = 0
    for split in cls.splits:
        try:
            texts = list(covering_instructions(cls, split))
        except ConfigError as err:
            return Check("instructions", False, f"{split}: {err}")
        except (KeyError, IndexError, ValueError) as err:
            return Check("instructions", False, f"{split}: {cls.template!r} cannot be filled ({err!r})")
        for text in texts:
            count += 1
            result = parser.parse(text)
            if not result.ok or result.program is None:
                why = result.failure.message if result.failure is not None else "no program"
                return Check("instructions", False, f"{split}: {text!r} does not parse ({why})")
            try:
                typecheck(result.program)
            except DslTypeError as err:
                return Check("instructions", False, f"{split}: {text!r} does not type-check ({err})")
    return Check("instructions", True, f"{count} instructions parse and type-check ({', '.join(cls.splits)})")


def check_determinism(task: str, seed: int, cache_dir: str | None = None) -> Check:
    """Reset ``task`` twice to ``seed``: the observations' bytes and the instruction must match."""
    from progport.tasks.env import TabletopEnv

    env = TabletopEnv(task, cache_dir=cache_dir)
    try:
        runs = []
        for _ in range(2):
            obs = env.begin(seed).observation
            runs.append(({"rgb": obs.rgb.tobytes(), "height": obs.height.tobytes()}, obs.instruction))
    finally:
        env.close()
    (obs_a, text_a), (obs_b, text_b) = runs
    if text_a != text_b:
        return Check("determinism", False, f"seed {seed}: instruction {text_a!r} then {text_b!r}")
    differ = sorted(k for k in obs_a if obs_a[k] != obs_b.get(k))
    if differ:
        return Check("determinism", False, f"seed {seed}: observation {', '.join(differ)} differs")
    return Check("determinism", True, f"seed {seed}: same observation bytes and instruction twice")


def check_oracle(task: str, seeds: int, cache_dir: str | None = None) -> Check:
    """Run the scripted demonstrator on the first ``seeds`` seeds of the task's first split."""
    from progport.tasks.demonstrator_run import run_demonstrator
    from progport.tasks.env import TabletopEnv
    from progport.tasks.seeds import split_seed

    env = TabletopEnv(task, cache_dir=cache_dir)
    try:
        split = env.config.split_name
        failed = [s for s in (split_seed(split, i) for i in range(seeds)) if not run_demonstrator(env, s).success]
    finally:
        env.close()
    rate = (seeds - len(failed)) / seeds
    detail = f"{seeds - len(failed)}/{seeds} {split} seeds succeed ({100 * rate:.1f}%)"
    if failed:
        detail += f"; failed seeds: {', '.join(map(str, failed[:10]))}" + (" ..." if len(failed) > 10 else "")
    return Check("oracle", not failed, detail)


def check_task(task: str, seeds: int = 3, cache_dir: str | None = None) -> TaskReport:
    """All three checks of ``task`` (ConfigError for an unknown task or a seed count out of range)."""
    from progport.tasks.registry import get_task
    from progport.tasks.seeds import split_seed

    first = get_task(task).splits[0]  # an unknown id fails here, before any work
    if not 1 <= seeds <= MAX_CHECK_SEEDS:
        raise ConfigError(f"--seeds must be between 1 and {MAX_CHECK_SEEDS}, got {seeds}")
    checks = (
        check_instructions(task),
        check_determinism(task, split_seed(first, 0), cache_dir),
        check_oracle(task, seeds, cache_dir),
    )
    return TaskReport(task, checks)
