"""CKY chart over all spans with packed cells keyed by (category, normal-form meaning).

Each packed item keeps its best score, a back-pointer to the best derivation and the number of
derivations it stands for, so spurious ambiguity costs nothing. Every span [i, j) is combined from
every split point (right- and left-branching alike).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass

from progport.ccg.bootstrap import NovelSense
from progport.ccg.categories import Category
from progport.ccg.lexicon import LexicalEntry
from progport.ccg.rules import Match, Rule, TypeOracle
from progport.ccg.semantics import Term

Key = tuple[Category, Term]
_MISSING = object()
Sense = LexicalEntry | NovelSense
Useful = set[tuple[int, int, Category]]


class Item:
    """One packed chart entry: a category and meaning, its best derivation and derivation count.

    Items do not record their span, so a parser can share the read-only one-word lexical cells
    between sentences; derivations recover positions from the lengths of their leaves.
    """

    __slots__ = ("category", "count", "left", "meaning", "novel", "right", "rule", "score", "sense")

    category: Category
    meaning: Term
    score: float
    count: int
    rule: str | None
    left: Item | None
    right: Item | None
    sense: Sense | None
    novel: bool

    def __init__(
        self,
        category: Category,
        meaning: Term,
        score: float,
        count: int,
        rule: str | None = None,
        left: Item | None = None,
        right: Item | None = None,
        sense: Sense | None = None,
    ) -> None:
        self.category = category
        self.meaning = meaning
        self.score = score
        self.count = count
        self.rule = rule
        self.left = left
        self.right = right
        self.sense = sense
        # whether the best derivation uses a bootstrapped sense
        self.novel = isinstance(sense, NovelSense) or bool(left and left.novel) or bool(right and right.novel)

    @property
    def key(self) -> Key:
        """(category, meaning): what the item is packed under."""
        return (self.category, self.meaning)

    def __repr__(self) -> str:
        return f"Item({self.category} : {self.meaning} score={self.score:.3f} n={self.count})"

    @property
    def width(self) -> int:
        """Number of tokens the item spans."""
        if self.left is not None and self.right is not None:
            return self.left.width + self.right.width
        return len(self.sense.phrase) if self.sense is not None else 0


class MatchCache:
    """Memo of rule matches per (left category, right category, at_end) and of combined meanings.

    Owned by one parser and shared by its sentences, which repeat most sub-combinations ("the
    brown box", "in the brown box"); both memos are bounded.
    """

    MAX_ENTRIES = 200_000

    def __init__(self, rules: Sequence[Rule], grammar: TypeOracle) -> None:
        self.rules = tuple(rules)
        self.grammar = grammar
        self.memo: dict[tuple[Category, Category, bool], tuple[Match, ...]] = {}
        self._meanings: dict[tuple[str, Category, Term, Term], Term | None] = {}
        self._terms: dict[Term, Term] = {}

    def intern(self, term: Term) -> Term:
        """The canonical instance of ``term``: equal meanings become one object, so memo and cell
        lookups succeed on identity instead of comparing term trees."""
        return self._terms.setdefault(term, term)

    def combine(self, match: Match, left: Term, right: Term) -> Term | None:
        """``match.meaning(left, right)`` (interned), memoised; arguments should be interned."""
        key = (match.rule, match.result, left, right)
        memo = self._meanings
        found = memo.get(key, _MISSING)
        if found is not _MISSING:
            return found  # type: ignore[return-value]
        meaning = match.meaning(left, right)
        if meaning is not None:
            meaning = self.intern(meaning)
        if len(memo) >= self.MAX_ENTRIES:
            memo.clear()
            self._terms.clear()
        memo[key] = meaning
        return meaning

    def matches(self, left: Category, right: Category, at_end: bool) -> tuple[Match, ...]:
        """Every rule's match for the pair (memoised)."""
        key = (left, right, at_end)
        found = self.memo.get(key)
        if found is None:
            found = tuple(
                m for m in (r.match(left, right, self.grammar, at_end) for r in self.rules) if m is not None
            )
            if len(self.memo) < 100_000:
                self.memo[key] = found
        return found


@dataclass(frozen=True)
class ChartLimits:
    """Safety limits: items kept per cell (best first) and a wall-clock deadline (seconds)."""

    max_cell_items: int = 400
    time_limit_s: float = 0.5


Cell = dict[Category, dict[Term, Item]]


class Chart:
    """A CKY chart over ``n`` tokens; a cell maps category -> normal-form meaning -> packed item."""

    def __init__(
        self,
        n: int,
        matcher: MatchCache,
        limits: ChartLimits | None = None,
        useful: Useful | None = None,
    ) -> None:
        self.n = n
        self.matcher = matcher
        self.limits = limits or ChartLimits()
        self.useful = useful  # when set, only these (start, end, category) are built
        self.rows: list[dict[int, Cell]] = [{} for _ in range(n + 1)]  # rows[start][end] = cell
        self.sizes: dict[tuple[int, int], int] = {}  # items per cell
        self.oversized: set[tuple[int, int]] = set()  # cells with more than max_cell_items items
        self.timed_out = False
        self.pruned = False

    @property
    def cells(self) -> dict[tuple[int, int], Cell]:
        """Every non-empty cell by span."""
        return {(s, e): cell for s, row in enumerate(self.rows) for e, cell in row.items() if cell}

    def has(self, start: int, end: int) -> bool:
        """True when some item spans ``[start, end)``."""
        return bool(self.rows[start].get(end)) if 0 <= start <= self.n else False

    def cell(self, start: int, end: int) -> dict[Key, Item]:
        """The packed items over ``[start, end)`` keyed by (category, meaning); empty when none."""
        cell = self.rows[start].get(end, {}) if 0 <= start <= self.n else {}
        return {
            (cat, meaning): item for cat, by_meaning in cell.items() for meaning, item in by_meaning.items()
        }

    def items(self, start: int, end: int) -> list[Item]:
        """The packed items over ``[start, end)``."""
        cell = self.rows[start].get(end, {}) if 0 <= start <= self.n else {}
        return [item for by_meaning in cell.values() for item in by_meaning.values()]

    def category_items(self, start: int, end: int, category: Category) -> list[Item]:
        """The items of one category over ``[start, end)``."""
        return list(self.rows[start].get(end, {}).get(category, {}).values())

    def share_cell(self, start: int, cell: Cell, size: int) -> None:
        """Use a prebuilt, read-only one-word cell at ``[start, start + 1)`` (nothing combines into it)."""
        self.rows[start][start + 1] = cell
        self.sizes[(start, start + 1)] = size

    def add_lexical(self, start: int, end: int, sense: Sense) -> None:
        """Seed the chart with one lexical (or bootstrapped) sense over ``[start, end)``."""
        cat = sense.category
        if self.useful is not None and (start, end, cat) not in self.useful:
            return
        by_meaning = self.rows[start].setdefault(end, {}).setdefault(cat, {})
        meaning = self.matcher.intern(sense.semantics)
        item = by_meaning.get(meaning)
        score = sense.log_weight
        if item is None:
            by_meaning[meaning] = Item(cat, meaning, score, 1, sense=sense)
            size = self.sizes[(start, end)] = self.sizes.get((start, end), 0) + 1
            if size > self.limits.max_cell_items:
                self.oversized.add((start, end))
        else:
            item.count += 1
            if score > item.score:
                item.score, item.sense = score, sense
                item.novel = isinstance(sense, NovelSense)

    def fill(self, deadline: float | None = None, max_width: int | None = None) -> bool:
        """Combine all spans (up to ``max_width`` tokens wide); False if ``deadline`` was hit.

        Starts are processed right to left and, for each start, left parts by increasing end, so
        every part is complete before it is combined; only non-empty cells are visited.
        ``deadline`` is a ``time.perf_counter()`` time (default: now + the chart's time limit).
        """
        if deadline is None:
            deadline = time.perf_counter() + self.limits.time_limit_s
        n = self.n
        useful = self.useful
        limit = n if max_width is None else max_width
        max_items = self.limits.max_cell_items
        memo = self.matcher.memo
        matches = self.matcher.matches
        combine = self._combine
        rows = self.rows
        oversized = self.oversized
        ends: list[list[int]] = [[] for _ in range(n + 1)]
        for start in range(n - 1, -1, -1):
            if time.perf_counter() > deadline:
                self.timed_out = True
                return False
            row = rows[start]
            for mid in range(start + 1, min(n, start + limit)):
                left = row.get(mid)
                if not left:
                    continue
                if oversized and (start, mid) in oversized:
                    left = row[mid] = self._prune(left, max_items, (start, mid))
                for end in ends[mid]:
                    if end - start > limit:
                        break
                    right = rows[mid][end]
                    at_end = end == n
                    for lcat, litems in left.items():
                        for rcat, ritems in right.items():
                            found = memo.get((lcat, rcat, at_end))
                            if found is None:
                                found = matches(lcat, rcat, at_end)
                            for match in found:
                                if useful is None or (start, end, match.result) in useful:
                                    cell = row.get(end)
                                    if cell is None:
                                        cell = row[end] = {}
                                    combine(cell, match, litems, ritems, start, end)
            if oversized and (start, n) in oversized:
                row[n] = self._prune(row[n], max_items, (start, n))
            ends[start] = [e for e, cell in sorted(row.items()) if cell]
        return True

    def _combine(
        self,
        cell: Cell,
        match: Match,
        litems: dict[Term, Item],
        ritems: dict[Term, Item],
        start: int,
        end: int,
    ) -> None:
        result = match.result
        combine = self.matcher.combine
        rule = match.rule
        by_meaning = cell.get(result)
        if by_meaning is None:
            by_meaning = cell[result] = {}
        added = 0
        for li in litems.values():
            for ri in ritems.values():
                meaning = combine(match, li.meaning, ri.meaning)
                if meaning is None:
                    continue
                score = li.score + ri.score
                item = by_meaning.get(meaning)
                if item is None:
                    by_meaning[meaning] = Item(result, meaning, score, li.count * ri.count, rule, li, ri)
                    added += 1
                else:
                    item.count += li.count * ri.count
                    if score > item.score:
                        item.score, item.rule, item.left, item.right = score, rule, li, ri
                        item.novel = li.novel or ri.novel
        if added:
            size = self.sizes[(start, end)] = self.sizes.get((start, end), 0) + added
            if size > self.limits.max_cell_items:
                self.oversized.add((start, end))
        elif not by_meaning:
            del cell[result]

    def _prune(self, cell: Cell, max_items: int, span: tuple[int, int]) -> Cell:
        self.pruned = True
        kept = sorted((it for v in cell.values() for it in v.values()), key=lambda it: -it.score)[:max_items]
        out: Cell = {}
        for item in kept:
            out.setdefault(item.category, {})[item.meaning] = item
        self.sizes[span] = len(kept)
        self.oversized.discard(span)
        return out


class SyntaxChart:
    """Category-only CKY: which (span, category) pairs take part in some complete derivation.

    Cheap (no meanings), it lets the semantic chart skip everything that cannot reach the start
    category, and it answers 'does this sentence parse at all' before any meaning is built.
    """

    def __init__(self, n: int, matcher: MatchCache) -> None:
        self.n = n
        self.matcher = matcher
        self.cells: dict[tuple[int, int], set[Category]] = {}
        self.links: dict[tuple[int, int, Category], list[tuple[int, Category, Category]]] = {}

    def add(self, start: int, end: int, cat: Category) -> None:
        """Seed a lexical category."""
        self.cells.setdefault((start, end), set()).add(cat)

    def fill(self, deadline: float) -> bool:
        """Combine all spans (same order as ``Chart.fill``); False if the deadline was hit."""
        n = self.n
        cells = self.cells
        links = self.links
        matches = self.matcher.matches
        ends: list[list[int]] = [[] for _ in range(n + 1)]
        for start in range(n - 1, -1, -1):
            for mid in range(start + 1, n):
                if time.perf_counter() > deadline:
                    return False
                lefts = cells.get((start, mid))
                if not lefts:
                    continue
                for end in ends[mid]:
                    rights = cells[(mid, end)]
                    at_end = end == n
                    for lcat in lefts:
                        for rcat in rights:
                            for match in matches(lcat, rcat, at_end):
                                result = match.result
                                cell = cells.get((start, end))
                                if cell is None:
                                    cell = cells[(start, end)] = set()
                                cell.add(result)
                                links.setdefault((start, end, result), []).append((mid, lcat, rcat))
            ends[start] = [e for e in range(start + 1, n + 1) if cells.get((start, e))]
        return True

    def useful(self, goal: Category) -> Useful:
        """(start, end, category) triples on some derivation of ``goal`` over the whole sentence."""
        root = (0, self.n, goal)
        if goal not in self.cells.get((0, self.n), ()):
            return set()
        seen: Useful = {root}
        stack = [root]
        while stack:
            start, end, cat = stack.pop()
            for mid, lcat, rcat in self.links.get((start, end, cat), ()):
                for node in ((start, mid, lcat), (mid, end, rcat)):
                    if node not in seen:
                        seen.add(node)
                        stack.append(node)
        return seen
