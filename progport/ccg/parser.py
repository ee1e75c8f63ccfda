"""The CCG parser: tokenise, seed the chart (lexicon + bootstrapped senses), CKY, rank readings.

``Parser(lexicon).parse(text, nbest)`` never raises for any input text: a sentence that does not
parse yields a ``ParseResult`` whose ``failure`` explains why (unknown words with close matches,
the smallest fragment cover, the first failed combination). Its work is bounded by input limits
(``ParserConfig.max_chars``, ``max_words``) and a budget of chart items, never by a clock, so a
sentence gets the same result on every machine.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from progport.ccg.bootstrap import BootstrapModel, NovelSense
from progport.ccg.categories import PLURAL, SINGULAR, AtomicCategory, Category, Functor
from progport.ccg.chart import (
    DEFAULT_MAX_CHART_ITEMS,
    Cell,
    Chart,
    ChartLimits,
    Item,
    MatchCache,
    Sense,
    Signature,
    SyntaxChart,
    Useful,
    WorkBudget,
)
from progport.ccg.derivation import novel_leaves
from progport.ccg.failure import explain_pair, fragment_cover
from progport.ccg.lexicon import START, LexicalEntry, Lexicon, load_lexicon
from progport.ccg.programs import ProgramBuilder
from progport.ccg.results import (
    FailedCombination,
    Fragment,
    NovelWord,
    ParseFailure,
    ParseResult,
    Reading,
    UnknownWord,
)
from progport.ccg.rules import DEFAULT_RULES, GrammarTypes, build_rules
from progport.ccg.semantics import Term, action_constants
from progport.ccg.semtypes import SemType, SemTypeError
from progport.ccg.tokens import is_plural, surface_and_lemmas
from progport.ccg.tokens import words as split_words
from progport.dsl.program import Call
from progport.dsl.types import DslType
from progport.errors import ConfigError

MAX_CHARS = 1000
"""Default limit on an instruction's length in characters (Unicode code points, before tokenising)."""
MAX_WORDS = 60
"""Default limit on an instruction's length in words (after tokenising)."""


@dataclass(frozen=True)
class ParserConfig:
    """Parser options; the input limits and the work budget keep garbage input fast (well under a
    second) with the same outcome on every machine."""

    rules: tuple[str, ...] = DEFAULT_RULES
    bootstrap: bool = True
    alpha: float = 0.5  # add-alpha smoothing of the bootstrapping prior
    max_novel_words: int = 6  # more unknown words than this: no bootstrapping
    max_novel_fraction: float = 0.5  # nor when more than this share of the words is unknown
    max_chars: int = MAX_CHARS  # longer text is not parsed (nor tokenised)
    max_words: int = MAX_WORDS  # more words than this are not parsed (fragments only)
    max_cell_items: int = 400
    max_chart_items: int = DEFAULT_MAX_CHART_ITEMS  # work budget of a sentence (chart items built)
    near_tie: float = 0.1  # margin below which the best reading is flagged as a near tie
    fragment_width: int = 8  # span limit of the fragment chart for over-long input
    prune_with_syntax: bool = True  # bootstrapping: build meanings only where a syntax pass reaches S

    def __post_init__(self) -> None:
        for name in ("max_chars", "max_words", "max_cell_items", "max_chart_items", "fragment_width"):
            if getattr(self, name) < 1:
                raise ConfigError(f"ParserConfig.{name} must be at least 1, got {getattr(self, name)}")
        if self.max_novel_words < 0:
            raise ConfigError(f"ParserConfig.max_novel_words must be >= 0, got {self.max_novel_words}")
        if self.alpha <= 0:
            raise ConfigError(f"ParserConfig.alpha must be positive, got {self.alpha}")

    def length_problem(self, text: str) -> str | None:
        """Why ``text`` is over the input limits (``None`` when it is within them).

        Cheap and checked before any parsing: characters first (no tokenising of huge text), then
        words. Callers such as ``progport parse`` check every input with it before parsing any.
        """
        if len(text) > self.max_chars:
            return f"instruction too long: {len(text)} characters (at most {self.max_chars})"
        n = len(split_words(text))
        if n > self.max_words:
            return f"instruction too long: {n} words (at most {self.max_words})"
        return None


def _final_result(cat: Category) -> Category:
    """The category after all arguments: ``(S/PLACE)/NP`` gives ``S``."""
    while isinstance(cat, Functor):
        cat = cat.result
    return cat


class _Grammar(GrammarTypes):
    """Semantic types of categories under the parser's lexicon."""

    def __init__(self, lexicon: Lexicon) -> None:
        self.lexicon = lexicon

    def semtype(self, cat: Category) -> SemType:
        return self.lexicon.semtype(cat)

    def numbered(self, name: str) -> bool:
        return name in self.lexicon.numbered


class Parser:
    """Parses instructions into DSL programs with a lexicon (default: the shipped benchmark lexicon)."""

    def __init__(self, lexicon: Lexicon | None = None, config: ParserConfig | None = None) -> None:
        self.lexicon = lexicon if lexicon is not None else load_lexicon()
        self.config = config or ParserConfig()
        self.rules = build_rules(self.config.rules)
        self.matcher = MatchCache(self.rules, _Grammar(self.lexicon))
        self.start = self.matcher.category(AtomicCategory(START))
        self.model = BootstrapModel(self.lexicon, self.config.alpha)
        self.limits = ChartLimits(self.config.max_cell_items, self.config.max_chart_items)
        self._known_words = self.lexicon.words
        self._programs: dict[Term, Call] = {}  # memo of meaning -> program conversions
        self._builder = ProgramBuilder(self._programs, right_nest=True)  # chains nested to the right
        # read-only one-word lexical cells: (cell, items, signature), of a singular and a plural word
        self._word_cells: tuple[dict[str, tuple[Cell, int, Signature]], ...] = ({}, {})
        self._numbered: dict[tuple[Category, bool], Category] = {}  # (category, plural) -> with number
        self._single: dict[str, tuple[LexicalEntry, ...]] = {}
        self._phrases_by_first: dict[str, tuple[LexicalEntry, ...]] = {}
        for entry in self.lexicon:
            table = self._single if len(entry.phrase) == 1 else self._phrases_by_first
            table[entry.phrase[0]] = (*table.get(entry.phrase[0], ()), entry)
        self._lemmas: dict[str, str] = {}  # memo of word -> lemma
        in_phrases: dict[str, set[str]] = {}  # word -> the multi-word phrases it occurs in
        for phrase in self.lexicon.phrases:
            if " " in phrase:
                for word in phrase.split():
                    in_phrases.setdefault(word, set()).add(phrase)
        self._in_phrases = {word: tuple(sorted(found)) for word, found in in_phrases.items()}
        # a word's one-word categories (syntax pass), singular and plural
        self._word_syntax: tuple[dict[str, Signature], ...] = ({}, {})
        self._novel_senses: dict[tuple[str, int], NovelSense] = {}  # (word, template index) -> sense
        self._template_categories = tuple(  # an unknown word's, singular and plural
            self.matcher.signature_of(
                tuple({self.number(t.category, plural): None for t in self.model.templates})
            )
            for plural in (False, True)
        )

    def known(self, word: str) -> bool:
        """True when some lexicon entry contains ``word``."""
        return word in self._known_words

    def number(self, category: Category, plural: bool) -> Category:
        """``category`` as a word of that number has it: a primitive with number (``N``) becomes
        ``N[sg]`` or ``N[pl]``, anything else stays (canonical, memoised)."""
        key = (category, plural)
        found = self._numbered.get(key)
        if found is None:
            found = category
            if (
                isinstance(category, AtomicCategory)
                and category.feature is None
                and category.name in self.lexicon.numbered
            ):
                found = AtomicCategory(category.name, PLURAL if plural else SINGULAR)
            found = self._numbered[key] = self.matcher.category(found)
        return found

    def parse(self, text: str, nbest: int = 1) -> ParseResult:
        """Parse one instruction; ``nbest`` distinct programs at most, best first."""
        if nbest < 1:
            raise ConfigError(f"nbest must be at least 1, got {nbest}")
        try:
            return self._parse(text, nbest)
        except RecursionError:  # a custom lexicon whose terms compose into very deep meanings
            return ParseResult(
                text,
                (),
                failure=ParseFailure(
                    "parse abandoned: the meanings of this sentence nest too deeply to build "
                    "(its lexicon's terms are deep; see MAX_NESTING in progport.ccg.syntax)"
                ),
            )

    def _parse(self, text: str, nbest: int) -> ParseResult:
        """``parse`` without its guard against meanings too deep for Python's stack."""
        cfg = self.config
        if len(text) > cfg.max_chars:  # not even tokenised
            too_long = cfg.length_problem(text)
            assert too_long is not None
            return ParseResult(text, (), failure=ParseFailure(too_long))
        budget = WorkBudget(cfg.max_chart_items)
        surface, words = surface_and_lemmas(text, self.known, self._lemmas)
        if not words:
            return ParseResult(
                text, surface, failure=ParseFailure("empty instruction: no words after removing punctuation")
            )
        plural = tuple(map(is_plural, surface, words))
        phrases, covered = self._phrases(words)
        if len(words) > cfg.max_words:  # fragments only, from a chart of short spans
            entries = self._lexical(words)[0]
            fragments = self._chart(words, entries, covered, bootstrap=False, plural=plural)
            fragments.fill(budget, max_width=cfg.fragment_width)
            too_long = f"instruction too long: {len(words)} words (at most {cfg.max_words})"
            failure = self._failure(fragments, words, surface, covered, too_long)
            return ParseResult(text, surface, lemmas=words, failure=failure)
        unknown = covered.count(False)
        bootstrap = (
            cfg.bootstrap
            and 0 < unknown <= cfg.max_novel_words
            and unknown <= cfg.max_novel_fraction * len(words)
        )
        complete = True
        useful: Useful | None = None
        chart: Chart | None = None
        entries = phrases  # all that _chart needs without pruning (one-word senses: shared cells)
        if cfg.prune_with_syntax and bootstrap:  # candidates multiply the chart: prune by syntax first
            entries = self._lexical(words)[0]
            useful, complete = self._useful(words, entries, covered, bootstrap, budget, plural)
        if complete and (useful is None or useful):
            chart = self._chart(words, entries, covered, bootstrap, useful, plural)
            complete = chart.fill(budget)
            readings = self._readings(chart, surface, nbest)
            if readings:
                margin = readings[0].score - readings[1].score if len(readings) > 1 else None
                return ParseResult(
                    text,
                    surface,
                    tuple(readings[:nbest]),
                    lemmas=words,
                    margin=margin,
                    near_tie_threshold=cfg.near_tie,
                )
        # explain the failure with an unpruned chart: with bootstrapping, one that keeps the guessed
        # senses (so a word that fits its neighbours is not blamed), else or when that one runs out
        # of its small extra budget, the lexicon's own senses (the chart just filled when it was that)
        extra = max(cfg.max_chart_items // 4, 1)
        if bootstrap:
            chart = self._chart(words, self._lexical(words)[0], covered, bootstrap=True, plural=plural)
            if not chart.fill(WorkBudget(extra)):
                chart = None
        if chart is None:
            chart = self._chart(words, self._lexical(words)[0], covered, bootstrap=False, plural=plural)
            chart.fill(WorkBudget(extra))
        reason = (
            None
            if complete
            else f"parse abandoned: work budget of {cfg.max_chart_items} chart items exhausted "
            "(too many combinations)"
        )
        failure = self._failure(chart, words, surface, covered, reason, tried=bootstrap)
        return ParseResult(text, surface, lemmas=words, failure=failure)

    # --- chart ---------------------------------------------------------------------------------

    def chart(
        self,
        words: tuple[str, ...],
        bootstrap: bool = True,
        prune: bool = False,
        plural: tuple[bool, ...] | None = None,
    ) -> Chart:
        """A filled chart for lemmatised ``words`` (unpruned by default; for inspection and tests).

        ``plural``: which words were plurals (default: none). The syntax pass and the chart share
        one budget of ``max_chart_items``; ``chart.exhausted`` tells whether the chart stopped on it.
        """
        budget = WorkBudget(self.config.max_chart_items)
        entries, covered = self._lexical(words)
        useful = self._useful(words, entries, covered, bootstrap, budget, plural)[0] if prune else None
        chart = self._chart(words, entries, covered, bootstrap, useful, plural)
        chart.fill(budget)
        return chart

    def lexical_senses(self, words: tuple[str, ...], bootstrap: bool = True) -> list[tuple[int, int, Sense]]:
        """(start, end, sense) of every lexicon sense, plus bootstrapped senses of uncovered words."""
        entries, covered = self._lexical(words)
        senses: list[tuple[int, int, Sense]] = list(entries)
        if bootstrap:
            for i, word in enumerate(words):
                if not covered[i]:
                    senses.extend((i, i + 1, sense) for sense in self.model.candidates(word))
        return senses

    def _lexical(self, words: tuple[str, ...]) -> tuple[list[tuple[int, int, LexicalEntry]], list[bool]]:
        """(start, end, entry) of every lexicon sense in ``words``, and which words they cover."""
        found: list[tuple[int, int, LexicalEntry]] = []
        single = self._single
        covered = [w in single for w in words]
        for i, word in enumerate(words):
            found.extend((i, i + 1, e) for e in single.get(word, ()))
            for entry in self._phrases_by_first.get(word, ()):
                end = i + len(entry.phrase)
                if words[i:end] == entry.phrase:
                    found.append((i, end, entry))
                    covered[i:end] = [True] * (end - i)
        return found, covered

    def _phrases(self, words: tuple[str, ...]) -> tuple[list[tuple[int, int, LexicalEntry]], list[bool]]:
        """(start, end, entry) of every multi-word sense in ``words``, and which words senses cover."""
        found: list[tuple[int, int, LexicalEntry]] = []
        covered = list(map(self._single.__contains__, words))
        by_first = self._phrases_by_first
        if by_first.keys().isdisjoint(words):  # the usual case: no word starts a phrase
            return found, covered
        for i, word in enumerate(words):
            for entry in by_first.get(word, ()):
                end = i + len(entry.phrase)
                if words[i:end] == entry.phrase:
                    found.append((i, end, entry))
                    covered[i:end] = [True] * (end - i)
        return found, covered

    def _chart(
        self,
        words: tuple[str, ...],
        entries: list[tuple[int, int, LexicalEntry]],
        covered: list[bool],
        bootstrap: bool,
        useful: Useful | None = None,
        plural: tuple[bool, ...] | None = None,
    ) -> Chart:
        """The chart of ``words`` seeded with their senses; a sense of a nominal with number gets
        the number of its (last) word, ``plural[i]`` (default: singular)."""
        chart = Chart(len(words), self.matcher, self.limits, useful)
        if plural is None:
            plural = (False,) * len(words)
        number = self.number
        if useful is None:  # share prebuilt one-word cells; add phrases
            built = self._word_cells
            chart.share_cells(
                [
                    built[many].get(word) or self._word_cell(word, many)
                    for word, many in zip(words, plural, strict=True)
                ]
            )
            for start, end, entry in entries:
                if end - start > 1:
                    chart.add_lexical(start, end, entry, number(entry.category, plural[end - 1]))
        else:  # a word's prebuilt cell when the syntax pass keeps all its senses, else the kept ones
            shared = {}
            for i, word in enumerate(words):
                cell = self._word_cells[plural[i]].get(word) or self._word_cell(word, plural[i])
                if cell is not None and all((i, i + 1, cat) in useful for cat in cell[2].categories):
                    shared[i] = cell
            chart.share_cells([shared.get(i) for i in range(len(words))])
            for start, end, entry in entries:
                if end - start > 1 or start not in shared:
                    chart.add_lexical(start, end, entry, number(entry.category, plural[end - 1]))
        if bootstrap:
            for i, word in enumerate(words):
                if covered[i]:
                    continue
                for index, template in enumerate(self.model.templates):  # only those the syntax allows
                    category = number(template.category, plural[i])
                    if useful is None or (i, i + 1, category) in useful:
                        chart.add_lexical(i, i + 1, self._novel_sense(word, index), category)
        return chart

    def _novel_sense(self, word: str, index: int) -> NovelSense:
        """The bootstrapping template ``index`` instantiated with ``word`` (memoised)."""
        found = self._novel_senses.get((word, index))
        if found is None:
            found = self.model.instantiate(word, self.model.templates[index])
            if len(self._novel_senses) < 100_000:
                self._novel_senses[(word, index)] = found
        return found

    def _word_cell(self, word: str, plural: bool = False) -> tuple[Cell, int, Signature] | None:
        """The one-word lexical cell of ``word`` (a plural or not), its size and signature (built
        once; None when no single-word sense)."""
        built = self._word_cells[plural]
        found = built.get(word)
        if found is None:
            senses = self._single.get(word)
            if not senses:
                return None
            scratch = Chart(1, self.matcher, self.limits)
            for entry in senses:
                scratch.add_lexical(0, 1, entry, self.number(entry.category, plural))
            cell = scratch.rows[0][1]
            found = (cell, scratch.sizes[(0, 1)], self.matcher.signature(cell))
            if len(built) < 100_000:
                built[word] = found
        return found

    def _useful(
        self,
        words: tuple[str, ...],
        entries: list[tuple[int, int, LexicalEntry]],
        covered: list[bool],
        bootstrap: bool,
        budget: WorkBudget,
        plural: tuple[bool, ...] | None = None,
    ) -> tuple[Useful, bool]:
        if plural is None:
            plural = (False,) * len(words)
        syntax = SyntaxChart(len(words), self.matcher)
        for start, end, entry in entries:
            if end - start > 1:
                syntax.add(start, end, self.number(entry.category, plural[end - 1]))
        for i, word in enumerate(words):  # one-word senses: all categories of a word at once
            if word in self._single:
                syntax.seed(i, i + 1, self._word_categories(word, plural[i]))
            elif bootstrap and not covered[i]:
                syntax.seed(i, i + 1, self._template_categories[plural[i]])
        complete = syntax.fill(budget)
        return syntax.useful(self.start), complete

    def _word_categories(self, word: str, plural: bool = False) -> Signature:
        """The categories of the one-word senses of a lexicon ``word`` (a plural or not; memoised)."""
        built = self._word_syntax[plural]
        found = built.get(word)
        if found is None:
            cats = {self.number(entry.category, plural) for entry in self._single[word]}
            found = self.matcher.signature_of(tuple(cats))
            if len(built) < 100_000:
                built[word] = found
        return found

    def _roots(self, chart: Chart) -> list[Item]:
        roots = chart.category_items(0, chart.n, self.start)
        if len(roots) > 1:
            roots.sort(key=lambda it: -it.score)  # stable: ties keep chart order (deterministic)
        return roots

    def _readings(self, chart: Chart, surface: tuple[str, ...], nbest: int) -> list[Reading]:
        readings: list[Reading] = []
        seen: dict[Call, int] = {}  # program -> index in readings
        for item in self._roots(chart):
            try:  # arity, argument types and root type Plan (a lexicon bug would surface here)
                program = self._builder.convert(item.meaning, expected=DslType.PLAN)
            except SemTypeError:
                continue
            if readings:  # another bracketing of a chain is the same reading, with more derivations
                if not seen:
                    seen = {r.program: i for i, r in enumerate(readings)}
                first = seen.get(program)
                if first is not None:
                    readings[first] = replace(
                        readings[first], derivations=readings[first].derivations + item.count
                    )
                    continue
                seen[program] = len(readings)
            novel = (
                tuple(
                    self._novel_word(pos, sense, clause)
                    for pos, sense, clause in novel_leaves(item, clause=self.start)
                )
                if item.novel
                else ()
            )
            readings.append(Reading(program, item.score, novel, item.count, item, surface))
            if len(readings) >= max(nbest, 2):
                break
        return readings

    def _novel_word(self, position: int, sense: NovelSense, clause: Term | None = None) -> NovelWord:
        """What a reading reports of a bootstrapped word (for a verb: the action constant it maps to).

        A verb sense that names no action of its own (the pick verb of "grab X and put it in Y")
        maps to the action of ``clause``, the meaning of the smallest instruction it is part of.
        """
        actions = action_constants(sense.semantics)
        if not actions and clause is not None and _final_result(sense.category) == self.start:
            actions = action_constants(clause)
        action = actions[0] if actions else None
        trained = action if action in self.lexicon.action_constants else None
        return NovelWord(
            sense.word,
            position,
            sense.category_text,
            sense.semantics_text,
            sense.template.log_prior,
            action,
            trained,
        )

    # --- failures ------------------------------------------------------------------------------

    def _failure(
        self,
        chart: Chart,
        words: tuple[str, ...],
        surface: tuple[str, ...],
        covered: list[bool],
        reason: str | None,
        tried: bool = False,
    ) -> ParseFailure:
        unknown = tuple(self._unknown(w, surface[i], i) for i, w in enumerate(words) if not covered[i])
        fragments = tuple(fragment_cover(chart, surface))
        failed = None
        if len(fragments) > 1:
            failed = explain_pair(chart, fragments[0], fragments[1])
        if reason is None:
            reason = self._reason(words, unknown, fragments, failed, tried)
        return ParseFailure(reason, unknown, fragments, failed)

    def _unknown(self, lemma: str, word: str, position: int) -> UnknownWord:
        phrases = self._in_phrases.get(lemma, ())
        close = () if phrases or position >= 20 else tuple(self.lexicon.close_words(lemma))
        return UnknownWord(word, position, close, phrases)

    def _reason(
        self,
        words: tuple[str, ...],
        unknown: tuple[UnknownWord, ...],
        fragments: tuple[Fragment, ...],
        failed: FailedCombination | None,
        tried: bool,
    ) -> str:
        parts: list[str] = []
        fitted: list[str] = []
        if tried:  # an unknown word inside a longer fragment got a sense that fits: not to blame
            alone = {f.start for f in fragments if f.end - f.start == 1}
            fitted = [
                f"{u.word!r} (in {f.text!r})"
                for u in unknown
                for f in fragments
                if f.start <= u.position < f.end and u.position not in alone
            ]
            unknown = tuple(u for u in unknown if u.position in alone)
        if unknown:
            distinct = list({u.word: u for u in unknown}.values())
            listed = ", ".join(u.describe() for u in distinct[:8])
            more = f" and {len(distinct) - 8} more" if len(distinct) > 8 else ""
            if tried:
                parts.append(f"no sense of the unknown word(s) {listed}{more} lets the sentence parse")
            elif self.config.bootstrap and len(words) <= self.config.max_words:
                parts.append(
                    f"too many unknown words to bootstrap ({len(unknown)} of {len(words)}; at most "
                    f"{self.config.max_novel_words} and {self.config.max_novel_fraction:.0%}): {listed}{more}"
                )
            else:
                parts.append(f"unknown word(s) {listed}{more}")
        if len(fragments) == 1 and fragments[0].categories:
            cats = ", ".join(fragments[0].categories)
            parts.append(f"the whole text parses only as {cats}, not as an instruction ({START})")
        elif failed is not None:
            pieces = " | ".join(f"{f.text} ({', '.join(f.categories[:2]) or '?'})" for f in fragments[:8])
            parts.append(
                f"it splits into {len(fragments)} fragments: {pieces}; first failure: {failed.reason}"
            )
        if fitted:
            parts.append(f"bootstrapped to fit: {', '.join(dict.fromkeys(fitted))}")
        return "no parse: " + "; ".join(parts)
