"""User lexicons of learned words: what bootstrapping inferred, kept so later parses know it.

A learned file (JSON) lists words with the category and meaning bootstrapping gave them and how
often they were seen::

    {"format": "progport-learned-lexicon", "version": 1,
     "words": [{"word": "hexagon", "category": "N", "semantics": "filter(scene(), hexagon)", "count": 2}]}

``load_with_learned`` adds them to a base lexicon as ordinary entries (checked like any ``.lex``
line); ``check_learned`` validates them against a base lexicon, one message per problem.
(``progport.ccg.learned`` is this module's deprecated alias: "learned" alone is the learned grounding.)
"""

from __future__ import annotations

import json
import os
import re
import unicodedata
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from progport.ccg.lexicon import (
    LEARNED_FORMAT,
    Lexicon,
    LexiconError,
    default_lexicon_path,
    lexicon_from_text,
)
from progport.ccg.results import ParseResult
from progport.errors import DataError
from progport.io import jsonfile
from progport.io.atomic import atomic_write_text
from progport.io.lock import file_lock

FORMAT = LEARNED_FORMAT
VERSION = 1
_LOCATED = re.compile(r"^.*?:(\d+):(\d+): (.*)$", re.S)
_SOURCE_LINE = re.compile(r":(\d+):\d+$")


def _breaks_line(char: str) -> bool:
    """A control character (C0, DEL, C1) or a line or paragraph separator."""
    return unicodedata.category(char) in ("Cc", "Zl", "Zp")


@dataclass(frozen=True)
class LearnedWord:
    """One learned sense: the word, its category and meaning (as written in a ``.lex`` file), sightings."""

    word: str
    category: str
    semantics: str
    count: int = 1

    @property
    def key(self) -> tuple[str, str, str]:
        """The sense without its count."""
        return (self.word, self.category, self.semantics)

    def problem(self) -> str | None:
        """Why this sense cannot be one ``.lex`` line (a field with a line break or another control
        character would add lines of its own: "red" made to mean blue), else None."""
        for name in ("word", "category", "semantics"):
            bad = next((c for c in getattr(self, name) if _breaks_line(c)), None)
            if bad is not None:
                return f"{name!r} contains a line break or control character ({bad!r})"
        return None

    def lex_line(self) -> str:
        """The ``.lex`` entry of this sense."""
        word = self.word if re.fullmatch(r"\w+", self.word) else json.dumps(self.word)
        return f"{word} := {self.category} : {self.semantics}"

    def to_json(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return {
            "word": self.word,
            "category": self.category,
            "semantics": self.semantics,
            "count": self.count,
        }


def _word_from_json(raw: object, where: str) -> LearnedWord:
    if not isinstance(raw, dict):
        raise DataError(f"{where}: expected an object with word, category, semantics, count")
    fields = {"word": str, "category": str, "semantics": str, "count": int}
    for name, kind in fields.items():
        value = raw.get(name)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise DataError(f"{where}: {name!r} must be a {kind.__name__}, got {value!r}")
    extra = sorted(set(raw) - set(fields))
    if extra:
        raise DataError(f"{where}: unknown field(s) {', '.join(map(repr, extra))}")
    if raw["count"] < 1:
        raise DataError(f"{where}: 'count' must be at least 1, got {raw['count']}")
    word = LearnedWord(raw["word"], raw["category"], raw["semantics"], raw["count"])
    problem = word.problem()
    if problem is not None:
        raise DataError(f"{where} ({word.word!r}): {problem}")
    return word


def read_learned(path: str | Path) -> tuple[LearnedWord, ...]:
    """The learned words of ``path`` (a missing file has none); a malformed file is a ``DataError``."""
    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        return ()
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"cannot read learned lexicon {file}: {err}") from None
    try:
        data = jsonfile.loads(text, f"learned lexicon {file}")
    except json.JSONDecodeError as err:
        raise DataError(f"{file}:{err.lineno}:{err.colno}: not JSON: {err.msg}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise DataError(f'{file}: not a learned lexicon (expected "format": "{FORMAT}")')
    if data.get("version") != VERSION:
        raise DataError(
            f"{file}: unsupported version {data.get('version')!r} (this progport reads {VERSION})"
        )
    words = data.get("words")
    if not isinstance(words, list):
        raise DataError(f"{file}: 'words' must be a list")
    return tuple(_word_from_json(raw, f"{file}: word {i}") for i, raw in enumerate(words, 1))


def writable_problem(path: str | Path) -> str | None:
    """Why ``write_learned`` could not write ``path`` (checked before any parsing), else None."""
    file = Path(path)
    if file.is_dir():
        return f"learned lexicon {file} is a directory"
    parent = Path(os.path.realpath(file)).parent  # a symlink is written through: its target's folder
    if not parent.is_dir():
        return f"cannot write learned lexicon {file}: no directory {parent}"
    if not os.access(parent, os.W_OK):
        return f"cannot write learned lexicon {file}: directory {parent} is not writable"
    return None


def write_learned(path: str | Path, words: Sequence[LearnedWord]) -> None:
    """Write ``words`` to ``path`` atomically (a temporary file renamed over it)."""
    file = Path(path)
    for i, word in enumerate(words, 1):
        problem = word.problem()
        if problem is not None:
            raise DataError(f"cannot write learned lexicon {file}: word {i} ({word.word!r}): {problem}")
    body = {"format": FORMAT, "version": VERSION, "words": [w.to_json() for w in words]}
    text = json.dumps(body, ensure_ascii=False, indent=1) + "\n"
    try:
        atomic_write_text(file, text)
    except OSError as err:
        raise DataError(f"cannot write learned lexicon {file}: {err}") from None


def merged(
    now: Sequence[LearnedWord], before: Sequence[LearnedWord], after: Sequence[LearnedWord]
) -> tuple[LearnedWord, ...]:
    """The words of ``now`` (the file as other processes may have left it) with what this run added:
    the sightings of ``after`` beyond those of ``before`` (what this run loaded)."""
    had = {w.key: w.count for w in before}
    found = {w.key: w for w in now}
    for word in after:
        gained = word.count - had.get(word.key, 0)
        if gained > 0:
            seen = found.get(word.key)
            found[word.key] = replace(word, count=gained if seen is None else seen.count + gained)
    return tuple(found.values())


def update_learned(path: str | Path, before: Sequence[LearnedWord], after: Sequence[LearnedWord]) -> None:
    """Add what this run learned (``after`` less ``before``) to ``path``: re-read under an exclusive
    lock (``progport.io.lock.file_lock``), merged, written atomically, so concurrent ``--learn`` runs
    on one file lose no words."""
    with file_lock(path):
        write_learned(path, merged(read_learned(path), before, after))


@dataclass(frozen=True)
class LearnedLexicon:
    """A base lexicon with learned words appended as entries from line ``first_line`` of its text."""

    lexicon: Lexicon
    words: tuple[LearnedWord, ...]
    first_line: int

    def used(self, result: ParseResult) -> list[int]:
        """Indices of the learned words the best reading of ``result`` uses."""
        if not result.ok or not self.words:
            return []
        derivation = result.best.derivation
        found = []
        for leaf in derivation.leaves():
            located = _SOURCE_LINE.search(leaf.source or "")
            if located is not None and 0 <= int(located.group(1)) - self.first_line < len(self.words):
                found.append(int(located.group(1)) - self.first_line)
        return found

    def learn(self, results: Iterable[ParseResult]) -> tuple[LearnedWord, ...]:
        """The learned words after ``results``: counts of used ones and of bootstrapped ones add up."""
        found = {w.key: w for w in self.words}
        for result in results:
            for index in self.used(result):
                old = found[self.words[index].key]
                found[old.key] = replace(old, count=old.count + 1)
            for novel in result.novel_words:
                new = LearnedWord(novel.word, novel.category, novel.semantics)
                seen = found.get(new.key)
                found[new.key] = new if seen is None else replace(seen, count=seen.count + 1)
        return tuple(found.values())


def _combined(base_text: str, words: Sequence[LearnedWord]) -> tuple[str, int]:
    """The base lexicon's text with the learned entries appended, and the line of the first one."""
    head = base_text if base_text.endswith("\n") else base_text + "\n"
    first = head.count("\n") + 2
    return head + "# learned words\n" + "".join(w.lex_line() + "\n" for w in words), first


def _problems(err: LexiconError, words: Sequence[LearnedWord], first: int, name: str) -> list[str]:
    """The lexicon's errors, located at the learned words they are about."""
    out = []
    for problem in err.errors:
        head = problem.splitlines()[0]
        located = _LOCATED.match(head)
        index = int(located.group(1)) - first if located else -1
        if located and 0 <= index < len(words):
            out.append(f"{name}: word {index + 1} ({words[index].word!r}): {located.group(3)}")
        else:
            out.append(f"{name}: {head}")
    return out


def _base_text(base_path: str | Path | None) -> tuple[str, Path]:
    base = Path(base_path) if base_path is not None else default_lexicon_path()
    try:
        return base.read_text(encoding="utf-8"), base
    except FileNotFoundError:
        raise DataError(f"lexicon file {base} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"cannot read lexicon file {base}: {err}") from None


def check_learned(
    words: Sequence[LearnedWord], base_path: str | Path | None = None, name: str = "<learned>"
) -> list[str]:
    """Problems of learned ``words`` on top of the base lexicon (none: they are valid)."""
    problems = []
    seen: dict[tuple[str, str, str], int] = {}
    for i, word in enumerate(words, 1):
        if word.key in seen:
            problems.append(f"{name}: word {i} ({word.word!r}): duplicate of word {seen[word.key]}")
        seen.setdefault(word.key, i)
    base_text, base = _base_text(base_path)
    text, first = _combined(base_text, words)
    try:
        lexicon_from_text(text, str(base))
    except LexiconError as err:
        problems.extend(_problems(err, words, first, name))
    return problems


def load_with_learned(base_path: str | Path | None, path: str | Path) -> LearnedLexicon:
    """The base lexicon plus the learned words of ``path`` (none when it does not exist yet);
    an invalid learned file is a ``DataError`` naming its first problem."""
    words = read_learned(path)
    problems = check_learned(words, base_path, str(path))
    if problems:
        more = f" (and {len(problems) - 1} more; see 'progport lexicon check')" if len(problems) > 1 else ""
        raise DataError(f"invalid learned lexicon: {problems[0]}{more}")
    base_text, base = _base_text(base_path)
    text, first = _combined(base_text, words)
    return LearnedLexicon(lexicon_from_text(text, str(base)), words, first)
