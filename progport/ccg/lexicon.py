"""The CCG lexicon: word senses (category, semantics, weight) loaded from a ``.lex`` file with checks.

Load-time checks report every problem with file:line:column: syntax errors, undeclared categories,
unknown families, $WORD outside families, duplicate senses, bad weights, and entries whose term
does not have the semantic type of their category.
"""

from __future__ import annotations

import difflib
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from importlib import resources
from pathlib import Path

from progport.ccg.categories import BUILTIN_PRIMITIVES, CONJ, EMPTY, NUMBERS, Category
from progport.ccg.semantics import NOTHING, Const, Term, abstract_word, action_constants, fill_word, normalize
from progport.ccg.semtypes import SemType, SemTypeError, category_type, check_type
from progport.ccg.syntax import (
    CategoryDecl,
    CcgSyntaxError,
    CcgSyntaxErrors,
    Direct,
    EmptyRhs,
    EntryDecl,
    FamilyDecl,
    FamilyUse,
    Pos,
    RawCategory,
    build_category,
    category_primitives,
    fail,
    read_statements,
    resolve_term,
)
from progport.ccg.tokens import COMMA
from progport.ccg.tokens import words as split_words
from progport.dsl.signatures import SIGNATURES
from progport.dsl.types import DslType
from progport.errors import DataError, ProgportError

START = "S"
NUMBER_FEATURE = "num"
"""``category N[num] : Object`` declares that N carries a number (``N[sg]``, ``N[pl]``)."""
_WORD = re.compile(r"\w+")


def _one_token(word: str) -> bool:
    """True for a comma or one token as the tokeniser makes it (a symbol such as ``🟥``, a word with
    combining marks), so that a word bootstrapping learned can be loaded back."""
    return word == COMMA or split_words(word) == [word]


class LexiconError(ProgportError, ValueError):
    """A lexicon file is invalid; ``errors`` lists every problem as ``file:line:column: message``."""

    def __init__(self, errors: Sequence[str]) -> None:
        self.errors = list(errors)
        head = (
            self.errors[0]
            if len(self.errors) == 1
            else f"{len(self.errors)} problems:\n" + "\n".join(self.errors)
        )
        super().__init__(f"invalid lexicon: {head}")


@dataclass(frozen=True)
class SourceRef:
    """Where a statement was written."""

    path: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.path}:{self.line}:{self.column}"


@dataclass(frozen=True)
class Family:
    """A named sense template: ``family adj := N/N : lambda x. filter(x, $WORD)``."""

    name: str
    category: Category
    template: Term
    source: SourceRef


@dataclass(frozen=True)
class LexicalEntry:
    """One sense of a word or phrase: category, normal-form meaning, weight and origin."""

    phrase: tuple[str, ...]
    category: Category
    semantics: Term
    weight: float
    template: Term | None  # the meaning with the word abstracted ($WORD); None for conj/empty
    family: str | None
    source: SourceRef
    log_weight: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "log_weight", math.log(self.weight))

    @property
    def text(self) -> str:
        """The word or phrase as written."""
        return " ".join(self.phrase)

    def __str__(self) -> str:
        return f"{self.text} := {self.category} : {self.semantics} @ {self.weight:g}"


class Lexicon:
    """Entries indexed by their first word, with the primitive categories' semantic types."""

    def __init__(
        self,
        entries: Sequence[LexicalEntry],
        primitives: Mapping[str, SemType],
        families: Mapping[str, Family],
        path: str = "<memory>",
        numbered: frozenset[str] = frozenset(),
    ) -> None:
        self.entries = tuple(entries)
        self.primitives = dict(primitives)
        self.numbered = numbered  # primitive categories with a number feature (declared ``[num]``)
        self.families = dict(families)
        self.path = path
        index: dict[str, list[LexicalEntry]] = {}
        for entry in self.entries:
            index.setdefault(entry.phrase[0], []).append(entry)
        self._index = index
        self.max_phrase = max((len(e.phrase) for e in self.entries), default=1)
        self._types: dict[Category, SemType] = {}

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self) -> Iterator[LexicalEntry]:
        return iter(self.entries)

    @cached_property
    def words(self) -> frozenset[str]:
        """Every word that occurs in some entry's phrase."""
        return frozenset(w for e in self.entries for w in e.phrase)

    @cached_property
    def phrases(self) -> frozenset[str]:
        """Every word or phrase with at least one entry."""
        return frozenset(e.text for e in self.entries)

    @cached_property
    def action_constants(self) -> frozenset[str]:
        """The Action constants the entries name (``put`` for "put", "place", "pick up" ...)."""
        return frozenset(name for e in self.entries for name in action_constants(e.semantics))

    def senses(self, phrase: str) -> list[LexicalEntry]:
        """All entries of a word or phrase (space-separated)."""
        words = tuple(phrase.split())
        return [e for e in self._index.get(words[0], []) if e.phrase == words] if words else []

    def semtype(self, cat: Category) -> SemType:
        """Semantic type of a category under this lexicon's primitive types (cached)."""
        found = self._types.get(cat)
        if found is None:
            found = category_type(cat, self.primitives)
            self._types[cat] = found
        return found

    def close_words(self, word: str, n: int = 3) -> list[str]:
        """Lexicon words spelled like ``word`` (for 'did you mean')."""
        return difflib.get_close_matches(word, sorted(self.words), n=n, cutoff=0.7)


def default_lexicon_path() -> Path:
    """Path of the shipped benchmark lexicon."""
    return Path(str(resources.files("progport.ccg.lexicons").joinpath("benchmark.lex")))


def load_lexicon(path: str | Path | None = None) -> Lexicon:
    """Load and check a lexicon file (None: the shipped benchmark lexicon)."""
    file = Path(path) if path is not None else default_lexicon_path()
    try:
        text = file.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DataError(f"lexicon file {file} does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise DataError(f"cannot read lexicon file {file}: {err}") from None
    return lexicon_from_text(text, str(file))


LEARNED_FORMAT = "progport-learned-lexicon"
"""The ``format`` of a learned lexicon (``progport parse --learn``), a JSON file, not a ``.lex`` one."""
_LEARNED_HEAD = re.compile(r'"format"\s*:\s*"' + LEARNED_FORMAT + '"')


def json_problem(text: str, source: str) -> str | None:
    """Why ``text`` is no ``.lex`` file but JSON (a learned lexicon, or any JSON), or None.

    A ``.lex`` statement never starts with ``{`` or ``[``, so the first character decides; the learned
    format is recognised by its ``format`` field near the start, without reading the JSON (a deeply
    nested file must not exhaust the stack here).
    """
    if text.lstrip("\ufeff \t\r\n")[:1] not in ("{", "["):
        return None
    if _LEARNED_HEAD.search(text[:4096]):
        return (
            f"{source} is a learned lexicon (the words 'progport parse --learn' keeps), not a .lex lexicon: "
            f"load it with --learn {source}"
        )
    return f"{source} is JSON, not a .lex lexicon file (docs/lexicon.md describes the format)"


def lexicon_from_text(text: str, source: str = "<string>") -> Lexicon:
    """Build a lexicon from the text of a ``.lex`` file; all problems raise one ``LexiconError``
    (JSON, such as a learned lexicon given where a ``.lex`` file belongs, a one-line ``DataError``)."""
    problem = json_problem(text, source)
    if problem is not None:
        raise DataError(problem)
    try:
        statements = read_statements(text, source)
    except CcgSyntaxErrors as err:  # every syntax error; the other checks need a parsed file
        raise LexiconError([str(e) for e in err.errors]) from None
    except CcgSyntaxError as err:
        raise LexiconError([str(err)]) from None
    return _Loader(text, source).load(statements)


class _Loader:
    """Checks statements in order and collects every error."""

    def __init__(self, text: str, source: str) -> None:
        self.text = text
        self.source = source
        self.errors: list[str] = []
        self.primitives: dict[str, SemType] = {}
        self.numbered: set[str] = set()
        self.families: dict[str, Family] = {}
        self.entries: list[LexicalEntry] = []
        self.seen: dict[tuple[tuple[str, ...], Category, Term], SourceRef] = {}

    def ref(self, pos: Pos) -> SourceRef:
        return SourceRef(self.source, pos.line, pos.column)

    def error(self, message: str, pos: Pos) -> None:
        self.errors.append(str(fail(message, pos, self.text, self.source)))

    def load(self, statements: Sequence[CategoryDecl | FamilyDecl | EntryDecl]) -> Lexicon:
        for st in statements:
            if isinstance(st, CategoryDecl):
                self.declare(st)
        if START not in self.primitives and not self.errors:
            self.error(
                f"the lexicon declares no start category {START} (add 'category {START} : Plan')", Pos(1, 1)
            )
        elif self.primitives.get(START, DslType.PLAN) != DslType.PLAN:
            self.error(
                f"category {START} must have semantic type Plan, not {self.primitives[START]}", Pos(1, 1)
            )
        for st in statements:
            if isinstance(st, FamilyDecl):
                self.family(st)
        for st in statements:
            if isinstance(st, EntryDecl):
                self.entry(st)
        if self.errors:
            raise LexiconError(self.errors)
        if not self.entries:
            raise LexiconError([f"{self.source}: the lexicon has no entries"])
        return Lexicon(self.entries, self.primitives, self.families, self.source, frozenset(self.numbered))

    def declare(self, st: CategoryDecl) -> None:
        if st.name in BUILTIN_PRIMITIVES:
            self.error(f"{st.name!r} is a built-in category and cannot be declared", st.pos)
        elif st.name in self.primitives:
            self.error(f"category {st.name} is declared twice", st.pos)
        else:
            self.primitives[st.name] = st.semtype
            if st.feature == NUMBER_FEATURE:
                self.numbered.add(st.name)
            elif st.feature is not None:
                self.error(
                    f"unknown feature [{st.feature}] of category {st.name} (the only one is [{NUMBER_FEATURE}]: "
                    f"a number, {', '.join(NUMBERS)})",
                    st.feature_pos or st.pos,
                )

    def category(self, raw: RawCategory, allow_conj: bool = False) -> Category | None:
        prims = category_primitives(raw)
        ok = True
        for prim in prims:
            if prim.name == CONJ.name and allow_conj and len(prims) == 1:
                continue
            if prim.name in BUILTIN_PRIMITIVES:
                how = "use ':= empty'" if prim.name == EMPTY.name else "use it alone, as 'conj : <operation>'"
                self.error(
                    f"built-in category {prim.name!r} cannot be part of a category here ({how})", prim.pos
                )
                ok = False
            elif prim.name not in self.primitives:
                close = difflib.get_close_matches(prim.name, list(self.primitives), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                valid = ", ".join(sorted(self.primitives)) or "none"
                self.error(f"undeclared category {prim.name!r}{hint} (declared: {valid})", prim.pos)
                ok = False
            elif prim.feature is not None and (prim.name not in self.numbered or prim.feature not in NUMBERS):
                how = (
                    f"one of {', '.join(NUMBERS)}"
                    if prim.name in self.numbered
                    else f"none: declare 'category {prim.name}[{NUMBER_FEATURE}] : ...' for a number"
                )
                self.error(
                    f"category {prim.name} has no feature [{prim.feature}] (its features: {how})", prim.pos
                )
                ok = False
        return build_category(raw) if ok else None

    def typed(self, term: Term, cat: Category, pos: Pos, what: str) -> bool:
        try:
            check_type(term, category_type(cat, self.primitives))
        except SemTypeError as err:
            self.error(f"{what}: {err}", pos)
            return False
        return True

    def family(self, st: FamilyDecl) -> None:
        if st.name in self.families:
            self.error(
                f"family {st.name!r} is defined twice (first at {self.families[st.name].source})", st.pos
            )
            return
        cat = self.category(st.category)
        try:
            template = resolve_term(st.term, True, self.text, self.source)
        except CcgSyntaxError as err:
            self.errors.append(str(err))
            return
        if cat is None:
            return
        if self.typed(template, cat, st.pos, f"family {st.name!r} ({cat})"):
            self.families[st.name] = Family(st.name, cat, normalize(template), self.ref(st.pos))

    def entry(self, st: EntryDecl) -> None:
        if st.weight <= 0 or not math.isfinite(st.weight):
            self.error(f"weight must be a positive number, got {st.weight:g}", st.weight_pos or st.pos)
            return
        for word, pos in st.words:
            phrase = tuple(word.split())
            bad = [w for w in phrase if not (_WORD.fullmatch(w) or _one_token(w)) or w != w.casefold()]
            if not phrase or bad:
                self.error(f"{word!r} is not a lower-case word or phrase of words (or a comma)", pos)
                continue
            self.sense(phrase, st, pos)

    def sense(self, phrase: tuple[str, ...], st: EntryDecl, pos: Pos) -> None:
        text = " ".join(phrase)
        rhs = st.rhs
        template: Term | None
        cat: Category
        meaning: Term
        family: str | None = None
        if isinstance(rhs, EmptyRhs):
            cat, meaning, template = EMPTY, NOTHING, None
        elif isinstance(rhs, FamilyUse):
            fam = self.families.get(rhs.family)
            if fam is None:
                close = difflib.get_close_matches(rhs.family, list(self.families), n=1)
                hint = f"; did you mean {close[0]!r}?" if close else ""
                self.error(
                    f"unknown family {rhs.family!r}{hint} (families: {', '.join(self.families) or 'none'})",
                    rhs.pos,
                )
                return
            cat, template, family = fam.category, fam.template, fam.name
            meaning = normalize(fill_word(fam.template, rhs.constant or "_".join(phrase)))
        else:
            assert isinstance(rhs, Direct)
            maybe_cat = self.category(rhs.category, allow_conj=True)
            try:
                term = resolve_term(rhs.term, False, self.text, self.source)
            except CcgSyntaxError as err:
                self.errors.append(str(err))
                return
            if maybe_cat is None:
                return
            cat = maybe_cat
            if cat == CONJ:
                if not self.conjunction(term, pos):
                    return
                meaning, template = term, None
            else:
                if not self.typed(term, cat, pos, f"{text!r} := {cat}"):
                    return
                meaning = normalize(term)
                template = abstract_word(meaning, text.replace(" ", "_")) if len(phrase) == 1 else meaning
        key = (phrase, cat, meaning)
        if key in self.seen:
            self.error(f"duplicate sense of {text!r} (first at {self.seen[key]})", pos)
            return
        self.seen[key] = self.ref(pos)
        self.entries.append(LexicalEntry(phrase, cat, meaning, st.weight, template, family, self.ref(pos)))

    def conjunction(self, term: Term, pos: Pos) -> bool:
        sig = SIGNATURES.get(term.name) if isinstance(term, Const) else None
        if sig is None or len(sig.params) != 2 or sig.repeated is not None or len(set(sig.params)) != 1:
            binary = [
                s.name for s in SIGNATURES.values() if len(s.params) == 2 and s.params == (s.result, s.result)
            ]
            self.error(
                f"a conj entry's semantics must name a binary operation over one type ({', '.join(binary)}), got {term}",
                pos,
            )
            return False
        if sig.params[0] != sig.result:
            self.error(f"conj operation {sig.name} must return the type of its arguments", pos)
            return False
        return True
