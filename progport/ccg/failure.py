"""Explaining a failed parse from its chart: the smallest fragment cover and the first failed pair.

The cover is found by dynamic programming over the chart's non-empty spans (a token no entry
covers is a fragment of its own), so every token is accounted for, in time linear in the number of
cells. For the first adjacent pair of fragments the explanation says which rule was closest and
what category it wanted. Categories are shown without features (``N``, not ``N[sg]``): a noun's
number is the parser's bookkeeping, and the messages and fragments read as they always have.
"""

from __future__ import annotations

from collections.abc import Sequence

from progport.ccg.categories import CONJ, EMPTY, Category, Functor, bare
from progport.ccg.chart import Chart
from progport.ccg.results import FailedCombination, Fragment

MAX_CATEGORIES = 4


def fragment_cover(chart: Chart, words: Sequence[str]) -> list[Fragment]:
    """Fewest chart spans covering ``words`` left to right (on ties, each fragment starts as early
    as it can: the last one is the longest).

    A forward pass over the chart's non-empty cells (plus every one-token span), so the cost is
    linear in the number of cells, not quadratic in the number of words.
    """
    n = len(words)
    if n == 0:
        return []
    best = [0] + [n + 1] * n  # best[end]: fewest fragments covering words[:end]
    back = [0] * (n + 1)  # back[end]: where the last of them starts
    rows = chart.rows
    for start in range(n):  # best[start] is final here: every shorter prefix has been extended
        count = best[start] + 1
        if count < best[start + 1]:
            best[start + 1], back[start + 1] = count, start
        for end, cell in rows[start].items():  # starts in increasing order: the earliest wins ties
            if cell and end <= n and count < best[end]:
                best[end], back[end] = count, start
    spans: list[tuple[int, int]] = []
    end = n
    while end > 0:
        spans.append((back[end], end))
        end = back[end]
    spans.reverse()
    return [make_fragment(chart, words, s, e) for s, e in spans]


def make_fragment(chart: Chart, words: Sequence[str], start: int, end: int) -> Fragment:
    """A fragment over ``[start, end)`` with its best distinct categories."""
    items = sorted(chart.items(start, end), key=lambda it: (-it.score, str(bare(it.category))))
    cats: list[str] = []
    for item in items:
        name = str(bare(item.category))
        if name not in cats:
            cats.append(name)
        if len(cats) == MAX_CATEGORIES:
            break
    return Fragment(start, end, " ".join(words[start:end]), tuple(cats))


def best_categories(chart: Chart, fragment: Fragment) -> list[Category]:
    """Categories of a fragment's span, best first."""
    items = sorted(chart.items(fragment.start, fragment.end), key=lambda it: -it.score)
    seen: list[Category] = []
    for item in items:
        if item.category not in seen:
            seen.append(item.category)
    return seen


def explain_pair(chart: Chart, left: Fragment, right: Fragment) -> FailedCombination:
    """Why no rule combines two adjacent fragments."""
    lcats, rcats = best_categories(chart, left), best_categories(chart, right)
    if not lcats or not rcats:
        side = left if not lcats else right
        return FailedCombination(left, right, f"{side.text!r} has no category (unknown word)")
    at_end = right.end == chart.n
    for lc in lcats:
        for rc in rcats:
            matches = chart.matcher.matches(lc, rc, at_end)
            if matches:
                rule = matches[0].rule
                return FailedCombination(
                    left,
                    right,
                    f"{bare(lc)} and {bare(rc)} combine by {rule} only syntactically: their meanings' types do not fit",
                )
    lc, rc = bare(lcats[0]), bare(rcats[0])
    reasons: list[str] = []
    if isinstance(lc, Functor) and lc.slash == "/":
        reasons.append(f"forward application needs {left.text!r} ({lc}) to be followed by {lc.arg}, not {rc}")
    if isinstance(rc, Functor) and rc.slash == "\\":
        reasons.append(f"backward application needs {right.text!r} ({rc}) to follow {rc.arg}, not {lc}")
    if lc == CONJ:
        reasons.append(f"a conjunction must join two constituents of one category, not {rc}")
    if rc == EMPTY and not at_end:
        reasons.append(f"{right.text!r} vanishes only before a constituent or at the end")
    if not reasons:
        reasons.append(
            f"neither {left.text!r} ({lc}) nor {right.text!r} ({rc}) is a function taking the other"
        )
    more = len(lcats) * len(rcats) - 1
    tail = f" (nor any of the other {more} category pair(s))" if more > 0 else ""
    return FailedCombination(left, right, "; ".join(reasons) + tail)
