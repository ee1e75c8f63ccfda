"""Syntactic bootstrapping: candidate senses for a word the lexicon does not know.

Following the paper, the prior over senses comes from the lexicon itself: p(category) is the
category's share of entries and p(template | category) the template's share within the category,
both add-alpha smoothed. A candidate is a (category, template) pair instantiated with the word as
a new constant; the chart keeps those with which the sentence parses, and the parser ranks full
parses by log p(category) + log p(template | category) + the parse score.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass
from functools import cached_property

from progport.ccg.categories import CONJ, EMPTY, AtomicCategory, Category
from progport.ccg.lexicon import Lexicon
from progport.ccg.semantics import Term, constants, fill_word, normalize


@dataclass(frozen=True)
class SenseTemplate:
    """A (category, template) pair the lexicon uses, with its smoothed log prior."""

    category: Category
    template: Term
    count: int
    log_p_category: float
    log_p_template: float

    @property
    def log_prior(self) -> float:
        """log p(category) + log p(template | category)."""
        return self.log_p_category + self.log_p_template


@dataclass(frozen=True)
class NovelSense:
    """A bootstrapped sense of an unknown word: the template filled with the word."""

    word: str
    category: Category
    semantics: Term
    template: SenseTemplate

    @property
    def log_weight(self) -> float:
        """The sense's score contribution: its log prior."""
        return self.template.log_prior

    @property
    def phrase(self) -> tuple[str, ...]:
        """The one word, as a phrase (like ``LexicalEntry.phrase``)."""
        return (self.word,)

    @property
    def text(self) -> str:
        """The word."""
        return self.word

    @cached_property
    def category_text(self) -> str:
        """``str(category)``, formatted once (results report it for every reading)."""
        return str(self.category)

    @cached_property
    def semantics_text(self) -> str:
        """``str(semantics)``, formatted once."""
        return str(self.semantics)


def _fixed_meaning(template: Term, category: Category) -> bool:
    """A template without ``$WORD`` that is a whole object (an atomic category) or names a constant."""
    if fill_word(template, "\x00") != template:
        return False
    return isinstance(category, AtomicCategory) or bool(constants(template))


class BootstrapModel:
    """p(semantics | syntax) estimated from a lexicon's single-word entries.

    Conj and empty entries are excluded, every sense of a word that has a conj sense (the
    two-goal "and"), and fixed meanings (``_fixed_meaning``): a generic
    noun (``object := N : scene()``) or a synonym of another constant (``place := verb(put)``) is
    no template for an unknown word, which must not silently become ``scene()`` or ``put``.
    """

    def __init__(self, lexicon: Lexicon, alpha: float = 0.5) -> None:
        if alpha <= 0:
            raise ValueError(f"alpha must be positive, got {alpha}")
        self.alpha = alpha
        pairs: Counter[tuple[Category, Term]] = Counter()
        conjunctions = {e.phrase for e in lexicon.entries if e.category == CONJ}
        for entry in lexicon.entries:
            if entry.template is None or entry.category in (CONJ, EMPTY) or len(entry.phrase) != 1:
                continue
            if entry.phrase in conjunctions:  # "and", ",": their other senses are structural too
                continue
            if _fixed_meaning(entry.template, entry.category):
                continue
            pairs[(entry.category, entry.template)] += 1
        per_cat: Counter[Category] = Counter()
        kinds: Counter[Category] = Counter()
        for (cat, _), n in pairs.items():
            per_cat[cat] += n
            kinds[cat] += 1
        total = sum(per_cat.values())
        n_cats = len(per_cat)
        templates = []
        for (cat, template), n in pairs.items():
            log_c = math.log((per_cat[cat] + alpha) / (total + alpha * n_cats))
            log_t = math.log((n + alpha) / (per_cat[cat] + alpha * kinds[cat]))
            templates.append(SenseTemplate(cat, template, n, log_c, log_t))
        templates.sort(key=lambda t: (-t.log_prior, str(t.category), str(t.template)))
        self.templates = tuple(templates)

    def instantiate(self, word: str, template: SenseTemplate) -> NovelSense:
        """``template`` filled with ``word`` as a new constant."""
        return NovelSense(word, template.category, normalize(fill_word(template.template, word)), template)

    def candidates(self, word: str) -> list[NovelSense]:
        """Every template instantiated with ``word``, best prior first."""
        return [self.instantiate(word, t) for t in self.templates]
