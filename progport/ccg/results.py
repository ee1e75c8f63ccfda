"""What ``Parser.parse`` returns: ranked readings on success, a structured failure otherwise."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from progport.ccg.chart import Item
from progport.ccg.derivation import Derivation, read_derivation
from progport.dsl.jsonform import program_to_json
from progport.dsl.printer import format_program
from progport.dsl.program import Call
from progport.dsl.typecheck import typecheck


@dataclass(frozen=True)
class NovelWord:
    """A word the lexicon did not know and the sense bootstrapping gave it."""

    word: str
    position: int
    category: str
    semantics: str
    log_prior: float
    action: str | None = None  # the Action constant a bootstrapped verb names (None: not a verb)
    trained_action: str | None = None  # the lexicon's (trained) action constant it maps to, if any

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (``action`` and ``trained_action`` only for a verb sense)."""
        out: dict[str, Any] = {
            "word": self.word,
            "position": self.position,
            "category": self.category,
            "semantics": self.semantics,
            "log_prior": round(self.log_prior, 6),
        }
        if self.action is not None:
            out["action"] = self.action
            out["trained_action"] = self.trained_action
        return out

    def action_note(self) -> str | None:
        """``'grab' is no trained action constant (trained: ...)`` for a verb sense, else None."""
        if self.action is None:
            return None
        if self.trained_action is not None:
            return f"verb {self.word!r} maps to the trained action constant {self.trained_action!r}"
        return f"verb {self.word!r} maps to no trained action constant (action {self.action!r} is new)"


@dataclass(frozen=True)
class Reading:
    """One distinct program for the sentence, with its best score and (lazily built) derivation."""

    program: Call
    score: float
    novel_words: tuple[NovelWord, ...]
    derivations: int  # how many derivations the packed chart item stands for
    item: Item = field(repr=False, compare=False)
    words: tuple[str, ...] = field(repr=False, compare=False)

    @cached_property
    def derivation(self) -> Derivation:
        """The best derivation, read from the chart's back-pointers on first access."""
        return read_derivation(self.item, self.words)

    @property
    def program_text(self) -> str:
        """The program in text form."""
        return format_program(self.program)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (program as NODE and as text, novel words, score)."""
        return {
            "program": program_to_json(self.program),
            "program_text": self.program_text,
            "novel_words": [w.word for w in self.novel_words],
            "score": round(self.score, 6),
        }


@dataclass(frozen=True)
class Fragment:
    """A maximal parsed piece of a failed sentence and its best categories."""

    start: int
    end: int
    text: str
    categories: tuple[str, ...]

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"start": self.start, "end": self.end, "text": self.text, "categories": list(self.categories)}


@dataclass(frozen=True)
class UnknownWord:
    """A word no entry covers here: lexicon words spelled like it, phrases it occurs in (if any)."""

    word: str
    position: int
    close_matches: tuple[str, ...]
    in_phrases: tuple[str, ...] = ()  # non-empty: the word is known, but only inside these phrases

    def describe(self) -> str:
        """``'pile' (only in 'pile of')`` or ``'bx' (did you mean 'box'?)``."""
        if self.in_phrases:
            return f"{self.word!r} (only in {' or '.join(repr(p) for p in self.in_phrases)})"
        if self.close_matches:
            return f"{self.word!r} (did you mean {' or '.join(repr(c) for c in self.close_matches)}?)"
        return repr(self.word)

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "word": self.word,
            "position": self.position,
            "close_matches": list(self.close_matches),
            "in_phrases": list(self.in_phrases),
        }


@dataclass(frozen=True)
class FailedCombination:
    """The first adjacent pair of fragments that no rule combines, and why."""

    left: Fragment
    right: Fragment
    reason: str

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {"left": self.left.to_json(), "right": self.right.to_json(), "reason": self.reason}


@dataclass(frozen=True)
class ParseFailure:
    """Why a sentence did not parse: unknown words, the fragment cover, the first failed combination."""

    message: str
    unknown_words: tuple[UnknownWord, ...] = ()
    fragments: tuple[Fragment, ...] = ()
    failed_combination: FailedCombination | None = None

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict (the ``error`` object of ``progport parse --json``)."""
        return {
            "message": self.message,
            "unknown_words": [u.to_json() for u in self.unknown_words],
            "fragments": [f.to_json() for f in self.fragments],
            "failed_combination": self.failed_combination.to_json() if self.failed_combination else None,
        }


@dataclass(frozen=True)
class ParseResult:
    """Readings best first (``ok``) or a ``failure``; ``margin`` = best score minus the runner-up's."""

    text: str
    tokens: tuple[str, ...]  # normalised surface words
    readings: tuple[Reading, ...] = ()
    lemmas: tuple[str, ...] = ()  # the words the lexicon was searched for (plurals singular)
    failure: ParseFailure | None = None
    margin: float | None = None
    near_tie_threshold: float = 0.1

    @property
    def ok(self) -> bool:
        """True when the sentence has at least one reading."""
        return bool(self.readings)

    @property
    def best(self) -> Reading:
        """The best reading (ValueError after a failure)."""
        if not self.readings:
            raise ValueError(f"no reading: {self.failure.message if self.failure else 'not parsed'}")
        return self.readings[0]

    @property
    def program(self) -> Call | None:
        """The best program, or None after a failure."""
        return self.readings[0].program if self.readings else None

    @property
    def program_text(self) -> str | None:
        """The best program in text form, or None."""
        return self.readings[0].program_text if self.readings else None

    @property
    def score(self) -> float | None:
        """The best reading's score (sum of log weights and bootstrapping priors), or None."""
        return self.readings[0].score if self.readings else None

    @property
    def novel_words(self) -> tuple[NovelWord, ...]:
        """Words the best reading bootstrapped."""
        return self.readings[0].novel_words if self.readings else ()

    @property
    def derivation(self) -> Derivation | None:
        """The best reading's derivation, or None."""
        return self.readings[0].derivation if self.readings else None

    @property
    def error(self) -> ParseFailure | None:
        """Alias of ``failure``."""
        return self.failure

    @property
    def near_tie(self) -> bool:
        """True when the runner-up reading scores within the threshold of the best."""
        return self.margin is not None and self.margin < self.near_tie_threshold

    def to_json(self, explain: bool = False) -> dict[str, Any]:
        """The ``progport parse --json`` object of this sentence."""
        if not self.readings:
            assert self.failure is not None
            return {"text": self.text, "ok": False, "error": self.failure.to_json()}
        best = self.readings[0]
        out: dict[str, Any] = {"text": self.text, "ok": True, **best.to_json()}
        out["type"] = str(typecheck(best.program))
        out["bootstrapped"] = [w.to_json() for w in best.novel_words]
        out["margin"] = None if self.margin is None else round(self.margin, 6)
        out["near_tie"] = self.near_tie
        if len(self.readings) > 1:
            out["nbest"] = [r.to_json() for r in self.readings]
        if explain:
            out["derivation"] = best.derivation.format()
        return out
