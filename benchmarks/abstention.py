"""Calibrate ``--min-confidence``: how often the learned grounding abstains, per threshold, on val scenes.

For the first observation of the first episodes of each basic task, in two splits (``heldout``: train
words on scenes never demonstrated; ``val``: the unseen test words, for selection), three sets:

- ``ordinary``: the episode's own instruction, which it should act on (on ``heldout``, whose words
  the grounding was trained on, nearly always);
- ``zorp``: a made-up word put in place of a colour (else a noun) of that instruction;
- ``absent``: the instruction's colour word replaced by a benchmark colour no object of the scene has.

A case does not act at threshold P when it does not parse, when nothing in the scene matches a word,
or when some grounded concept's mask peaks below P (``progport.pipeline.api.concept_steps``).
Only parsing and grounding run (no action module: it does not change the peaks).

    OMP_NUM_THREADS=1 python benchmarks/abstention.py [--episodes 5] [--tasks a,b]
"""

from __future__ import annotations

import argparse
import re
import time

import numpy as np

from progport.core.records import Observation
from progport.core.vocabulary import COLORS
from progport.dsl.executor import NothingMatches
from progport.dsl.program import Constant
from progport.pipeline.api import Policy, concept_steps
from progport.pipeline.rollout.policy import ProgramPolicy
from progport.tasks.env import TabletopEnv
from progport.tasks.registry import BASIC_TASKS
from progport.tasks.seeds import split_seed

GRID = (0.0, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.65, 0.7, 0.75, 0.8, 0.9)
MADE_UP = "zorp"


def min_peak(policy: ProgramPolicy, obs: Observation, text: str) -> tuple[float, bool]:
    """(the lowest concept peak of ``text`` on ``obs``, whether every word is known); -1: no parse,
    0: nothing matches a word."""
    parsed = policy.parses.parse(text)
    if parsed.program is None:
        return -1.0, False
    known = not parsed.novel_words
    try:
        trace = policy.executor.execute(parsed.program, Observation(obs.rgb, obs.height, text)).trace
    except NothingMatches:
        return 0.0, known
    peaks = [conf.peak for _, _, conf in concept_steps(trace)]
    return (min(peaks) if peaks else 1.0), known


def substituted(text: str, word: str, new: str) -> str | None:
    """``text`` with its first ``word`` (or plural) replaced by ``new``; None when absent."""
    pattern = re.compile(rf"\b{re.escape(word)}(e?s)?\b")
    replaced, n = pattern.subn(new, text, count=1)
    return replaced if n else None


def variants(policy: ProgramPolicy, text: str, scene_colours: set[str]) -> tuple[str | None, str | None]:
    """(the zorp variant, the absent-colour variant) of ``text``; None where none can be made."""
    words = text.lower().split()
    colours = [w for w in words if w in COLORS]
    parsed = policy.parses.parse(text)
    nouns = []
    if parsed.program is not None:
        nouns = [
            a.name for node in parsed.program.walk() if node.op == "filter"
            for a in node.args if isinstance(a, Constant) and a.name not in COLORS
        ]  # fmt: skip
    zorp = None
    for word in [*colours, *nouns]:
        zorp = substituted(text, word, MADE_UP)
        if zorp is not None:
            break
    absent = None
    missing = [c for c in COLORS if c not in scene_colours]
    if colours and missing:
        absent = substituted(text, colours[0], missing[0])
    return zorp, absent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    parser.add_argument("--tasks", default=",".join(BASIC_TASKS))
    args = parser.parse_args()
    started = time.perf_counter()
    policy = Policy.load(grounding="learned", action="heuristic").inner
    assert isinstance(policy, ProgramPolicy)
    sets: dict[str, list[float]] = {
        f"{split} {kind}": [] for split in ("heldout", "val") for kind in ("ordinary", "zorp", "absent")
    }
    for split in ("heldout", "val"):
        for task in args.tasks.split(","):
            env = TabletopEnv(task, split=split)
            try:
                for k in range(args.episodes):
                    env.begin(split_seed(split, k))
                    obs, privileged = env.current()
                    scene = {c for o in privileged.objects.values() for c in o.concepts if c in COLORS}
                    peak, _ = min_peak(policy, obs, obs.instruction)
                    sets[f"{split} ordinary"].append(peak)
                    zorp, absent = variants(policy, obs.instruction, scene)
                    if zorp is not None:
                        sets[f"{split} zorp"].append(min_peak(policy, obs, zorp)[0])
                    if absent is not None:
                        sets[f"{split} absent"].append(min_peak(policy, obs, absent)[0])
                    print(f"# {split} {task} {k}: {obs.instruction!r} peak {peak:.3f} | {zorp!r} | {absent!r}",
                          flush=True)  # fmt: skip
            finally:
                env.close()
    print(f"# {time.perf_counter() - started:.0f} s; share of each set NOT acted on at threshold P:")
    names = list(sets)
    print("| P | " + " | ".join(f"{n} (n={len(sets[n])})" for n in names) + " |")
    print("|---|" + "---|" * len(names))
    for p in GRID:
        cells = []
        for n in names:
            peaks = np.asarray(sets[n])
            cells.append(f"{float((peaks < p).mean() if p > 0 else (peaks <= 0).mean()) * 100:.0f}%" if peaks.size else "-")
        print(f"| {p:g} | " + " | ".join(cells) + " |")
    for n in names:
        peaks = np.asarray(sets[n])
        if peaks.size:
            print(f"# {n}: no parse {int((peaks < 0).sum())}, nothing matches {int((peaks == 0).sum())}, "
                  f"peaks quartiles {np.percentile(peaks[peaks > 0], [0, 25, 50, 75]).round(3).tolist() if (peaks > 0).any() else []}")  # fmt: skip


if __name__ == "__main__":
    main()
