"""Tokeniser and lemmatiser for instructions: NFKC, lower-case, words and inner commas, plurals to singular.

The lemmatiser is driven by the lexicon: a word the lexicon knows is kept (``glass``, ``scissors``);
otherwise suffix rules propose singulars and the first one the lexicon knows wins; an unknown
word loses a plain plural ``-s`` (``hammers`` -> ``hammer``) but never ``-ss``/``-us``/``-is``.
"""

from __future__ import annotations

import re
import unicodedata
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

_TOKEN = re.compile(r"[^\W_]+")
COMMA = ","
_TOKEN_OR_COMMA = re.compile(r"[^\W_]+|,")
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
    (lists: "the heart, the star and the flower"), other punctuation and symbols are dropped."""
    text = normalize_text(text)
    found = text.split()
    # plain ASCII words between whitespace (the usual instruction) split as the pattern would
    if not (text.isascii() and "".join(found).isalnum()):
        found = _TOKEN.findall(text) if "," not in text else _commas(_TOKEN_OR_COMMA.findall(text))
    if len(text) <= MAX_WORD_CHARS:  # no word can be too long
        return found
    return [w if w == COMMA else w[:MAX_WORD_CHARS] for w in found]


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
