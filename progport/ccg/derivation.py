"""Derivation trees read back from the chart's best back-pointers, and their text rendering."""

from __future__ import annotations

from dataclasses import dataclass

from progport.ccg.bootstrap import NovelSense
from progport.ccg.categories import Category
from progport.ccg.chart import Item
from progport.ccg.lexicon import LexicalEntry
from progport.ccg.rules import RULES
from progport.ccg.semantics import Term


@dataclass(frozen=True)
class Derivation:
    """One node of a derivation: category and meaning over a span, the rule used, its children."""

    category: Category
    meaning: Term
    start: int
    end: int
    words: tuple[str, ...]
    score: float
    count: int
    rule: str | None = None  # None at a leaf
    children: tuple[Derivation, ...] = ()
    source: str | None = None  # lexicon file:line:column of a leaf's entry
    novel: bool = False  # a bootstrapped sense

    @property
    def text(self) -> str:
        """The words of the span."""
        return " ".join(self.words)

    def leaves(self) -> list[Derivation]:
        """The lexical leaves, left to right."""
        if not self.children:
            return [self]
        return [leaf for child in self.children for leaf in child.leaves()]

    def format(self) -> str:
        """An indented tree, one node per line: category, words, rule or origin, meaning."""
        lines: list[str] = []
        self._lines(0, lines)
        return "\n".join(lines)

    def _lines(self, depth: int, out: list[str]) -> None:
        pad = "  " * depth
        if self.rule is None:
            how = "bootstrapped" if self.novel else f"lexicon {self.source}"
        else:
            how = f"{RULES.get(self.rule).symbol} {self.rule}"
        out.append(f"{pad}{self.category}  {self.text!r}  [{how}]  {self.meaning}")
        for child in self.children:
            child._lines(depth + 1, out)


def read_derivation(item: Item, words: tuple[str, ...], start: int = 0) -> Derivation:
    """The best derivation of a chart item starting at token ``start`` (following back-pointers)."""
    children: tuple[Derivation, ...] = ()
    source: str | None = None
    if item.left is not None and item.right is not None:
        left = read_derivation(item.left, words, start)
        children = (left, read_derivation(item.right, words, left.end))
        end = children[1].end
    else:
        end = start + item.width
        if isinstance(item.sense, LexicalEntry):
            source = str(item.sense.source)
    return Derivation(
        category=item.category,
        meaning=item.meaning,
        start=start,
        end=end,
        words=words[start:end],
        score=item.score,
        count=item.count,
        rule=item.rule,
        children=children,
        source=source,
        novel=isinstance(item.sense, NovelSense),
    )


def novel_leaves(
    item: Item, start: int = 0, clause: Category | None = None, around: Term | None = None
) -> list[tuple[int, NovelSense, Term | None]]:
    """(position, sense, clause meaning) of every bootstrapped leaf in the best derivation of
    ``item`` (at ``start``): the meaning of the smallest item of category ``clause`` (``S``: the
    instruction a bootstrapped verb is part of) that contains the leaf, None without one."""
    if not item.novel:
        return []
    if clause is not None and item.category == clause:
        around = item.meaning
    if item.left is not None and item.right is not None:
        return novel_leaves(item.left, start, clause, around) + novel_leaves(
            item.right, start + item.left.width, clause, around
        )
    return [(start, item.sense, around)] if isinstance(item.sense, NovelSense) else []
