"""Tokeniser and lemmatiser for instructions: NFKC, lower-case, words and inner commas, plurals to singular.

Punctuation, white space and invisible controls separate words and vanish; nothing else does. A
run of symbols (Unicode categories S* and private use: emoji, ``★``, ``+``; not the grave accent,
which quotes) is a token of its own, an unknown word that the parser bootstraps or fails on, so
"pack the 🟥 block" is never read as "pack the block". Combining marks (accents, Indic vowel
signs, emoji variation selectors) and zero-width joiners stay inside the token they follow.

The lemmatiser is driven by the lexicon: a word the lexicon knows is kept (``glass``, ``scissors``);
otherwise suffix rules propose singulars and the first one the lexicon knows wins; an unknown
word loses a plain plural ``-s`` (``hammers`` -> ``hammer``) but never ``-ss``/``-us``/``-is``.
A word whose lemma differs from its surface form was a plural (``is_plural``): the parser gives
its noun senses that number (``N[pl]``), which tells "the black and white sneakers" (black ones
and white ones) from "the black and white sneaker" (one object with both colours).
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

_SYMBOLS = r"$+<=>^|~"  # ASCII symbols (category S*); the grave accent quotes, as punctuation does
_TOKEN = re.compile(rf"[^\W_]+|[{re.escape(_SYMBOLS)}]+")
COMMA = ","
_TOKEN_OR_COMMA = re.compile(rf"[^\W_]+|[{re.escape(_SYMBOLS)}]+|,")
_JOINERS = frozenset("\u200c\u200d")  # zero-width (non-)joiners: inside a token, as marks are
MAX_WORD_CHARS = 64

IRREGULAR: Mapping[str, str] = MappingProxyType(
    {
        "mice": "mouse",
        "knives": "knife",
        "leaves": "leaf",
        "halves": "half",
        "shelves": "shelf",
        "feet": "foot",
        "teeth": "tooth",
        "children": "child",
        "people": "person",
        "men": "man",
        "women": "woman",
        "dice": "die",
    }
)
"""Irregular plurals (applied only when the singular is known or the word is unknown)."""

# (suffix, replacement) candidates for a singular, most specific first.
_SUFFIX_RULES: tuple[tuple[str, str], ...] = (
    ("ies", "y"),
    ("sses", "ss"),
    ("shes", "sh"),
    ("ches", "ch"),
    ("xes", "x"),
    ("zes", "z"),
    ("oes", "o"),
    ("ves", "f"),
    ("es", "e"),
    ("es", ""),
    ("s", ""),
)
_KEEP_ENDINGS = ("ss", "us", "is", "ous", "'s")


@dataclass(frozen=True)
class Token:
    """One word of an instruction: its normalised surface form and its lemma."""

    surface: str
    lemma: str
    index: int


def normalize_text(text: str) -> str:
    """NFKC-normalised, case-folded text (ASCII text is already NFKC: only lower-cased)."""
    if text.isascii():
        return text.lower()
    return unicodedata.normalize("NFKC", text).casefold()


def words(text: str) -> list[str]:
    """The words of ``text`` after normalisation; a comma between two words is a token of its own
    (lists: "the heart, the star and the flower"), so is a run of symbols; other punctuation is
    dropped."""
    text = normalize_text(text)
    found = text.split()
    # plain ASCII words between whitespace (the usual instruction) split as the pattern would
    if not (text.isascii() and "".join(found).isalnum()):
        if not text.isascii():
            found = _scan(text)
        elif "," not in text:
            found = _TOKEN.findall(text)
        else:
            found = _TOKEN_OR_COMMA.findall(text)
        found = _commas(found) if "," in text else found
    if len(text) <= MAX_WORD_CHARS:  # no word can be too long
        return found
    return [w if w == COMMA else w[:MAX_WORD_CHARS] for w in found]


def _scan(text: str) -> list[str]:
    """Words, symbol runs and commas of non-ASCII ``text`` (see the module docstring), one character
    at a time: Python's ``re`` has no class for marks or symbols."""
    found: list[str] = []
    current: list[str] = []
    kind = ""  # what ``current`` holds: "w" letters and digits, "s" symbols
    for char in text:
        if char.isalnum():
            new = "w"
        else:
            category = unicodedata.category(char)
            if category[0] == "M" or char in _JOINERS:
                if current:  # a mark or joiner belongs to the token it follows; alone it is nothing
                    current.append(char)
                continue
            new = "s" if (category[0] == "S" and char != "`") or category == "Co" else ""
        if new != kind and current:
            found.append("".join(current))
            current = []
        kind = new
        if new:
            current.append(char)
        elif char == COMMA:
            found.append(COMMA)
    if current:
        found.append("".join(current))
    return found


def _commas(found: list[str]) -> list[str]:
    """``found`` without commas at either end or after another comma."""
    out: list[str] = []
    for word in found:
        if word != COMMA or (out and out[-1] != COMMA):
            out.append(word)
    if out and out[-1] == COMMA:
        out.pop()
    return out


def lemmatize(word: str, known: Callable[[str], bool]) -> str:
    """Singular of ``word``: lexicon-known forms first, then conservative rules for unknown words."""
    if known(word):
        return word
    irregular = IRREGULAR.get(word)
    if irregular is not None:
        return irregular
    for suffix, repl in _SUFFIX_RULES:
        if word.endswith(suffix) and len(word) > len(suffix) + 1:
            candidate = word[: -len(suffix)] + repl
            if known(candidate):
                return candidate
    if len(word) <= 3 or not word.endswith("s") or word.endswith(_KEEP_ENDINGS):
        return word
    for suffix, repl in (("ies", "y"), ("sses", "ss"), ("shes", "sh"), ("ches", "ch"), ("xes", "x")):
        if word.endswith(suffix):
            return word[: -len(suffix)] + repl
    return word[:-1]


def is_plural(surface: str, lemma: str) -> bool:
    """Whether a word was a plural: the lemmatiser made it singular (``sneakers`` -> ``sneaker``);
    a word the lexicon knows as it is (``glass``, ``scissors``) is singular."""
    return surface != lemma


def surface_and_lemmas(
    text: str, known: Callable[[str], bool], memo: dict[str, str]
) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The surface words and lemmas of ``tokenize(text, known, memo)``, without building ``Token``s."""
    surface = tuple(words(text))
    lemmas = list(map(memo.get, surface))
    if None in lemmas:  # words not seen before
        for i, word in enumerate(surface):
            if lemmas[i] is None:
                lemma = lemmatize(word, known)
                if len(memo) < 100_000:
                    memo[word] = lemma
                lemmas[i] = lemma
    return surface, tuple(lemmas)  # type: ignore[arg-type]


def tokenize(text: str, known: Callable[[str], bool], memo: dict[str, str] | None = None) -> list[Token]:
    """Tokens of ``text`` with lemmas (``known``: does the lexicon have a word; ``memo``: lemma cache)."""
    if memo is None:
        return [Token(w, lemmatize(w, known), i) for i, w in enumerate(words(text))]
    tokens = []
    for i, word in enumerate(words(text)):
        lemma = memo.get(word)
        if lemma is None:
            lemma = lemmatize(word, known)
            if len(memo) < 100_000:
                memo[word] = lemma
        tokens.append(Token(word, lemma, i))
    return tokens
