"""CKY chart over all spans with packed cells keyed by (category, normal-form meaning).

Each packed item keeps its best score, a back-pointer to the best derivation and the number of
derivations it stands for, so spurious ambiguity costs nothing. Every span [i, j) is combined from
every split point (right- and left-branching alike). A ``WorkBudget`` counts the chart items a
parse builds, so an over-ambiguous sentence stops at the same point on every machine.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from heapq import heapify, heappop, heappush

from progport.ccg.bootstrap import NovelSense
from progport.ccg.categories import Category, Functor
from progport.ccg.lexicon import LexicalEntry
from progport.ccg.rules import GrammarTypes, Match, Rule
from progport.ccg.semantics import App, Const, Lam, Op, Term

Key = tuple[Category, Term]
MAX_CATEGORY_CHARS = 256
"""Longest category (in printed characters) a combination may build; longer results are dropped.

Coordination doubles a category (``conj X => X\\X``), so "and and ... and red" would build
categories of exponential size (2^k for k nested coordinations) long before any budget of chart
items is spent. 256 characters allow five nested coordinations of ``N/N``; no sensible sentence
needs two (the shipped lexicon's categories print in at most 11).
"""
_MISSING = object()
_NOT_COMBINED: Term = Const("<not yet combined>")  # a typed "missing" for the meaning memos
Sense = LexicalEntry | NovelSense
Useful = set[tuple[int, int, Category]]


class Item:
    """One packed chart entry: a category and meaning, its best derivation and derivation count.

    Items do not record their span, so a parser can share the read-only one-word lexical cells
    between sentences; derivations recover positions from the lengths of their leaves.
    """

    __slots__ = ("category", "count", "left", "meaning", "novel", "right", "rule", "score", "sense", "size")

    category: Category
    meaning: Term
    score: float
    count: int
    rule: str | None
    left: Item | None
    right: Item | None
    sense: Sense | None
    novel: bool
    size: int  # term nodes of the lexical meanings of its first derivation (its cost, see WorkBudget)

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
        size: int | None = None,
    ) -> None:
        self.category = category
        self.meaning = meaning
        self.size = term_size(meaning) if size is None else size
        self.score = score
        self.count = count
        self.rule = rule
        self.left = left
        self.right = right
        self.sense = sense
        # whether the best derivation uses a bootstrapped sense
        self.novel = (
            (left is not None and left.novel)
            or (right is not None and right.novel)
            or isinstance(sense, NovelSense)
        )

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


def term_size(term: Term) -> int:
    """Number of nodes of ``term`` (iteratively: a meaning can be deeper than Python's stack)."""
    size = 0
    stack = [term]
    pop, push, extend = stack.pop, stack.append, stack.extend
    while stack:
        t = pop()
        size += 1
        kind = type(t)
        if kind is Op:
            extend(t.args)  # type: ignore[attr-defined]
        elif kind is App:
            push(t.fn)  # type: ignore[attr-defined]
            push(t.arg)  # type: ignore[attr-defined]
        elif kind is Lam:
            push(t.body)  # type: ignore[attr-defined]
    return size


Pair = tuple[Category, Category, Match, dict[tuple[Term, Term], Term | None], Category, str, "Signature"]
"""A combinable category pair: left and right category, the rule's match, its meaning memo, the
match's result category and rule name, and the signature of a cell holding only that category."""


class Signature:
    """The categories of a chart cell, in cell order, with the category pairs it forms with others.

    Interned by ``MatchCache.signature``, so the pairs two cells can form are looked up once per
    (left signature, right signature) instead of once per category pair; identity-hashed.
    """

    __slots__ = ("categories", "partners")

    MAX_PARTNERS = 4096

    def __init__(self, categories: tuple[Category, ...]) -> None:
        self.categories = categories
        # partners[at_end][right signature] = the pairs that combine, left-major in cell order
        self.partners: tuple[dict[Signature, tuple[Pair, ...]], dict[Signature, tuple[Pair, ...]]] = ({}, {})

    def __repr__(self) -> str:
        return f"Signature({', '.join(map(str, self.categories))})"


class MatchCache:
    """Memo of rule matches per (left category, right category, at_end) and of combined meanings.

    Owned by one parser and shared by its sentences, which repeat most sub-combinations ("the
    brown box", "in the brown box"); all memos are bounded.
    """

    MAX_ENTRIES = 200_000
    MAX_SIGNATURES = 20_000

    def __init__(self, rules: Sequence[Rule], grammar: GrammarTypes) -> None:
        self.rules = tuple(rules)
        self.grammar = grammar
        self.memo: dict[tuple[Category, Category, bool], tuple[Match, ...]] = {}
        # meanings[(rule, result)][(left meaning, right meaning)] = the combined meaning (or None)
        self._meanings: dict[tuple[str, Category], dict[tuple[Term, Term], Term | None]] = {}
        self._n_meanings = 0
        self._terms: dict[Term, Term] = {}
        self._sizes: dict[Term, int] = {}  # term_size of lexical meanings
        self._categories: dict[Category, Category] = {}
        # id(category object) -> (that object, its canonical instance): most lookups are of the same
        # few objects (a lexicon's entries), found here without hashing or comparing categories
        self._canonical_by_id: dict[int, tuple[Category, Category]] = {}
        # signatures by the ids of their categories (each signature keeps its categories alive)
        self._signatures: dict[tuple[int, ...], Signature] = {}

    def category(self, cat: Category) -> Category:
        """The canonical instance of ``cat`` (its parts canonical too): the chart's categories are
        canonical, so cell and memo lookups succeed on identity instead of comparing categories."""
        seen = self._canonical_by_id.get(id(cat))
        if seen is not None and seen[0] is cat:
            return seen[1]
        found = self._categories.get(cat)
        if found is None:
            canonical = cat
            if isinstance(cat, Functor):
                result, arg = self.category(cat.result), self.category(cat.arg)
                if result is not cat.result or arg is not cat.arg:
                    canonical = Functor(result, cat.slash, arg)
            found = self._categories[canonical] = canonical
        if len(self._canonical_by_id) < 100_000:  # the entry keeps cat alive, so its id stays unique
            self._canonical_by_id[id(cat)] = (cat, found)
        return found

    def intern(self, term: Term) -> Term:
        """The canonical instance of ``term``: equal meanings become one object, so memo and cell
        lookups succeed on identity instead of comparing term trees."""
        return self._terms.setdefault(term, term)

    def size(self, term: Term) -> int:
        """``term_size(term)``, memoised (the size of a lexical item, see ``WorkBudget``)."""
        found = self._sizes.get(term)
        if found is None:
            found = term_size(term)
            if len(self._sizes) < self.MAX_ENTRIES:
                self._sizes[term] = found
        return found

    def meanings(self, match: Match) -> dict[tuple[Term, Term], Term | None]:
        """The memo of ``match``'s meanings, shared by every match with its rule and result."""
        key = (match.rule, match.result)
        found = self._meanings.get(key)
        if found is None:
            found = self._meanings[key] = {}
        return found

    def compute(
        self, match: Match, memo: dict[tuple[Term, Term], Term | None], left: Term, right: Term
    ) -> Term | None:
        """``match.meaning(left, right)``, interned and stored in ``memo`` (from ``meanings``)."""
        meaning = match.meaning(left, right)
        if self._n_meanings >= self.MAX_ENTRIES:
            for table in self._meanings.values():
                table.clear()  # in place: signatures' pairs hold these tables
            self._terms.clear()
            self._n_meanings = 0
        if meaning is not None:
            meaning = self._terms.setdefault(meaning, meaning)  # intern
        memo[(left, right)] = meaning
        self._n_meanings += 1
        return meaning

    def combine(self, match: Match, left: Term, right: Term) -> Term | None:
        """``match.meaning(left, right)`` (interned), memoised; arguments should be interned."""
        memo = self.meanings(match)
        found = memo.get((left, right), _MISSING)
        if found is not _MISSING:
            return found  # type: ignore[return-value]
        return self.compute(match, memo, left, right)

    def matches(self, left: Category, right: Category, at_end: bool) -> tuple[Match, ...]:
        """Every rule's match for the pair (memoised), but none whose category is longer than
        ``MAX_CATEGORY_CHARS`` (printed; the length is cached, so checking it costs nothing)."""
        key = (left, right, at_end)
        found = self.memo.get(key)
        if found is None:
            found = tuple(
                m
                if m.result is (canonical := self.category(m.result))
                else Match(m.rule, canonical, m.meaning)
                for m in (r.match(left, right, self.grammar, at_end) for r in self.rules)
                if m is not None and len(str(m.result)) <= MAX_CATEGORY_CHARS
            )
            if len(self.memo) < 100_000:
                self.memo[key] = found
        return found

    def signature(self, cell: Cell) -> Signature:
        """The interned signature of a cell's categories (in cell order)."""
        return self.signature_of(tuple(cell))

    def signature_of(self, categories: tuple[Category, ...]) -> Signature:
        """The interned signature of these categories (in cell order)."""
        key = tuple(map(id, categories))  # no category hashing (canonical categories share ids)
        found = self._signatures.get(key)
        if found is None:
            if len(self._signatures) >= self.MAX_SIGNATURES:
                self._signatures.clear()
            found = self._signatures[key] = Signature(categories)
        return found

    def pairs(self, left: Signature, right: Signature, at_end: bool) -> tuple[Pair, ...]:
        """The category pairs of two cells that some rule combines, in the chart's order (memoised)."""
        partners = left.partners[at_end]
        found = partners.get(right)
        if found is None:
            found = tuple(
                (
                    lcat,
                    rcat,
                    match,
                    self.meanings(match),
                    match.result,
                    match.rule,
                    self.signature_of((match.result,)),
                )
                for lcat in left.categories
                for rcat in right.categories
                for match in self.matches(lcat, rcat, at_end)
            )
            if len(partners) < Signature.MAX_PARTNERS:
                partners[right] = found
        return found


DEFAULT_MAX_CHART_ITEMS = 20_000
"""Default work budget of one sentence, in chart items built (see ``WorkBudget``).

No sentence of the benchmark templates or of the tests needs more than 300; coordinating seven
modifiers ("the red and blue and ... and cyan blocks") needs about 10,400; at 20,000 the slowest
input found within the length limits stops after 0.2-0.3 s of CPU time on the 2-core
development machine (docs/parser.md, "Limits").
"""
NODES_PER_ITEM = 4
"""Term nodes of the lexical meanings combined that cost one more chart item (big meanings cost more)."""


@dataclass(frozen=True)
class ChartLimits:
    """Safety limits: items kept per cell (best first) and the work budget in chart items built."""

    max_cell_items: int = 400
    max_chart_items: int = DEFAULT_MAX_CHART_ITEMS


class WorkBudget:
    """How many chart items a parse may still build; shared by the charts of one sentence.

    A semantic chart spends one item per pair of items it combines (whether the pair makes a new
    item, merges into one or fails to type-check), plus one per ``NODES_PER_ITEM`` term nodes of
    the lexical meanings the two items are built from, since building a meaning takes time in
    proportion to its size (and a meaning is about as big as its lexical parts together); a
    category-only chart spends one per category pair it links. The count depends only on the
    sentence and the lexicon, never on the machine, its load or what the parser's memos hold, so a
    sentence parses, or runs out of budget, identically everywhere.
    """

    __slots__ = ("limit", "used")

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.used = 0

    @property
    def exhausted(self) -> bool:
        """True once a chart stopped because the next step would have gone over the limit."""
        return self.used > self.limit

    def __repr__(self) -> str:
        return f"WorkBudget(used={self.used}, limit={self.limit})"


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
        # signatures[start][end]: the finished cell's signature (set by fill and share_cell)
        self.signatures: list[dict[int, Signature]] = [{} for _ in range(n + 1)]
        self.sizes: dict[tuple[int, int], int] = {}  # items per cell
        self.oversized: set[tuple[int, int]] = set()  # cells with more than max_cell_items items
        self.exhausted = False  # fill stopped on its work budget
        self.budget: WorkBudget | None = None  # the budget of the last fill (its ``used`` is the work)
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

    def share_cell(self, start: int, cell: Cell, size: int, signature: Signature | None = None) -> None:
        """Use a prebuilt, read-only one-word cell at ``[start, start + 1)`` (nothing combines into it).

        ``signature``: the cell's ``MatchCache.signature``, if the caller keeps it with the cell.
        """
        self.rows[start][start + 1] = cell
        self.sizes[(start, start + 1)] = size
        if signature is not None:
            self.signatures[start][start + 1] = signature

    def share_cells(self, cells: Sequence[tuple[Cell, int, Signature] | None]) -> None:
        """``share_cell`` for every word: ``cells[i]`` is (cell, size, signature) of ``[i, i + 1)`` or None."""
        rows, sizes, signatures = self.rows, self.sizes, self.signatures
        for start, shared in enumerate(cells):
            if shared is not None:
                end = start + 1
                rows[start][end], sizes[(start, end)], signatures[start][end] = shared

    def add_lexical(self, start: int, end: int, sense: Sense, category: Category | None = None) -> None:
        """Seed the chart with one lexical (or bootstrapped) sense over ``[start, end)``.

        ``category``: the sense's category as it occurs here (with the number of its noun,
        ``N[pl]``), if not the sense's own.
        """
        cat = self.matcher.category(sense.category if category is None else category)
        if self.useful is not None and (start, end, cat) not in self.useful:
            return
        by_meaning = self.rows[start].setdefault(end, {}).setdefault(cat, {})
        meaning = self.matcher.intern(sense.semantics)
        item = by_meaning.get(meaning)
        score = sense.log_weight
        if item is None:
            by_meaning[meaning] = Item(cat, meaning, score, 1, sense=sense, size=self.matcher.size(meaning))
            size = self.sizes[(start, end)] = self.sizes.get((start, end), 0) + 1
            if size > self.limits.max_cell_items:
                self.oversized.add((start, end))
        else:
            item.count += 1
            if score > item.score:
                item.score, item.sense = score, sense
                item.novel = isinstance(sense, NovelSense)

    def fill(self, budget: WorkBudget | None = None, max_width: int | None = None) -> bool:
        """Combine all spans (up to ``max_width`` tokens wide); False if ``budget`` ran out.

        Starts are processed right to left and, for each start, left parts by increasing end, so
        every part is complete before it is combined; only non-empty cells are visited, and each
        pair of cells looks up the category pairs it forms by the cells' signatures. The first pair
        of items that would take ``budget`` over its limit is not built: the chart keeps what it
        has and ``budget.exhausted`` is set (default budget: the chart's ``max_chart_items``).
        """
        if budget is None:
            budget = WorkBudget(self.limits.max_chart_items)
        self.budget = budget
        used, allowed = budget.used, budget.limit
        n = self.n
        useful = self.useful
        limit = n if max_width is None else max_width
        max_items = self.limits.max_cell_items
        signature = self.matcher.signature
        pairs = self.matcher.pairs
        compute = self.matcher.compute
        nodes = NODES_PER_ITEM
        new_item = object.__new__
        rows = self.rows
        signatures = self.signatures
        sizes = self.sizes
        oversized = self.oversized
        for start in range(n - 1, -1, -1):
            row = rows[start]
            row_signatures = signatures[start]
            max_end = start + limit
            stop = max_end if max_end < n else n  # left parts end before stop
            todo = list(row)  # a heap of the row's cells still to use as left parts (ends >= stop skipped)
            heapify(todo)
            while todo:
                mid = heappop(todo)
                left = row[mid]
                if not left or mid >= stop:
                    continue
                if oversized and (start, mid) in oversized:
                    left = row[mid] = self._prune(left, max_items, (start, mid))
                    row_signatures.pop(mid, None)
                lsig = row_signatures.get(mid)
                if lsig is None:  # (start, mid) is complete: every split point below mid is done
                    lsig = row_signatures[mid] = signature(left)
                partners = lsig.partners
                right_row = rows[mid]
                # the finished non-empty cells starting at mid: their signatures were set when row mid
                # was done; any order of ends is fine, as each end is a different target cell
                for end, rsig in signatures[mid].items():
                    if end > max_end:
                        continue
                    at_end = end == n
                    found = partners[at_end].get(rsig)
                    if found is None:
                        found = pairs(lsig, rsig, at_end)
                    if not found:
                        continue
                    right = right_row[end]
                    for lcat, rcat, match, meanings, result, rule, alone in found:
                        if useful is not None and (start, end, result) not in useful:
                            continue
                        # the cell's signature is kept exact: set with its first category, dropped
                        # (to be recomputed) when another category comes or one goes
                        cell = row.get(end)
                        if cell is None:
                            cell = row[end] = {}
                            if end < stop:
                                heappush(todo, end)
                            by_meaning = cell[result] = {}
                            row_signatures[end] = alone
                        else:
                            existing = cell.get(result)
                            if existing is None:
                                existing = cell[result] = {}
                                row_signatures.pop(end, None)
                            by_meaning = existing
                        ritems = right[rcat]
                        added = 0
                        over = False
                        for li in left[lcat].values():
                            lmeaning = li.meaning
                            lsize = li.size
                            for ri in ritems.values():
                                # a pair costs one item, plus one per `nodes` nodes of its lexical meanings
                                used += 1 + (lsize + ri.size) // nodes
                                if used > allowed:  # over budget: this pair is not built
                                    over = True
                                    break
                                meaning = meanings.get((lmeaning, ri.meaning), _NOT_COMBINED)
                                if meaning is _NOT_COMBINED:
                                    meaning = compute(match, meanings, lmeaning, ri.meaning)
                                if meaning is None:
                                    continue
                                score = li.score + ri.score
                                item = by_meaning.get(meaning) if by_meaning else None
                                if item is None:  # a new item (Item.__init__ inlined: the hottest allocation)
                                    item = new_item(Item)
                                    item.category = result
                                    item.meaning = meaning
                                    item.score = score
                                    item.count = li.count * ri.count
                                    item.rule = rule
                                    item.left = li
                                    item.right = ri
                                    item.sense = None
                                    item.novel = li.novel or ri.novel
                                    item.size = lsize + ri.size
                                    by_meaning[meaning] = item
                                    added += 1
                                else:
                                    item.count += li.count * ri.count
                                    if score > item.score:
                                        item.score, item.rule, item.left, item.right = score, rule, li, ri
                                        item.novel = li.novel or ri.novel
                            if over:
                                break
                        if added:
                            span = (start, end)
                            size = sizes[span] = sizes.get(span, 0) + added
                            if size > max_items:
                                oversized.add(span)
                        elif not by_meaning:
                            del cell[result]
                            row_signatures.pop(end, None)
                        if over:  # the chart keeps what it has built
                            budget.used = used
                            self.exhausted = True
                            return False
            if oversized and (start, n) in oversized:
                row[n] = self._prune(row[n], max_items, (start, n))
                row_signatures.pop(n, None)
            if start:  # the row is finished: sign every non-empty cell (start 0 is never a right part)
                for end, cell in row.items():
                    if cell and end not in row_signatures:
                        row_signatures[end] = signature(cell)
        budget.used = used
        return True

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
        self._seeded: dict[tuple[int, int], Signature] = {}  # signatures of cells seeded whole

    def add(self, start: int, end: int, cat: Category) -> None:
        """Seed a lexical category."""
        self.cells.setdefault((start, end), set()).add(self.matcher.category(cat))
        self._seeded.pop((start, end), None)

    def seed(self, start: int, end: int, signature: Signature) -> None:
        """Seed every (canonical) category of ``signature``, e.g. all senses of a word, at once."""
        cell = self.cells.get((start, end))
        if cell is None:
            self.cells[(start, end)] = set(signature.categories)
            self._seeded[(start, end)] = signature
        else:
            cell.update(signature.categories)
            self._seeded.pop((start, end), None)

    def fill(self, budget: WorkBudget) -> bool:
        """Combine all spans (same order as ``Chart.fill``); False if ``budget`` ran out.

        Each category pair linked costs one item; a cell pair whose links would take the budget
        over its limit is not linked, and the pass stops (its ``useful`` is then incomplete).
        """
        used, allowed = budget.used, budget.limit
        n = self.n
        cells = self.cells
        links = self.links
        signature_of = self.matcher.signature_of
        pairs = self.matcher.pairs
        rows: list[dict[int, set[Category]]] = [{} for _ in range(n + 1)]  # rows[start][end] = cells[...]
        for (start, end), cats in cells.items():
            rows[start][end] = cats
        # signatures[start][end]: a finished cell's categories in set order; the category pairs of two
        # cells are looked up by their signatures (in the order of iterating both sets)
        signatures: list[dict[int, Signature]] = [{} for _ in range(n + 1)]
        for (start, end), signature in self._seeded.items():
            signatures[start][end] = signature  # nothing combines into a seeded one-word cell
        for start in range(n - 1, -1, -1):
            row, row_signatures = rows[start], signatures[start]
            todo = list(row)  # a heap of the row's cells to use as left parts, by increasing end
            heapify(todo)
            while todo:
                mid = heappop(todo)
                lefts = row[mid]
                if mid >= n or not lefts:
                    continue
                lsig = row_signatures.get(mid)
                if lsig is None:  # (start, mid) is complete
                    lsig = row_signatures[mid] = signature_of(tuple(lefts))
                partners = lsig.partners
                for end, rsig in signatures[mid].items():  # any order: each end is another cell
                    at_end = end == n
                    found = partners[at_end].get(rsig)
                    if found is None:
                        found = pairs(lsig, rsig, at_end)
                    if not found:
                        continue
                    used += len(found)
                    if used > allowed:
                        budget.used = used
                        return False
                    for lcat, rcat, _, _, result, _, _ in found:
                        cell = row.get(end)
                        if cell is None:
                            cell = row[end] = cells[(start, end)] = set()
                            heappush(todo, end)
                        cell.add(result)
                        links.setdefault((start, end, result), []).append((mid, lcat, rcat))
            if start:  # sign the finished row (start 0 is never a right part)
                for end, cell in row.items():
                    if cell and end not in row_signatures:
                        row_signatures[end] = signature_of(tuple(cell))
        budget.used = used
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
