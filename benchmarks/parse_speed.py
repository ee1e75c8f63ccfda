"""Parse speed of progport's CCG against NLTK's CCG chart parser on generated benchmark instructions.

Run: ``.venv/bin/python benchmarks/parse_speed.py [--sentences 3000] [--nltk-sentences 400]``.

It samples task instructions from the 16 templates (``progport.testing.templates``), parses the
distinct ones in-process and prints sentences/s (wall clock and CPU time) and p50/p99 latency.
It then converts the lexicon automatically into an NLTK CCG lexicon and parses the same
sentences with ``nltk.ccg.chart.CCGChartParser`` (application rules), interleaved sentence by
sentence with a fresh progport parser so that load changes on a shared machine hit both alike,
and checks that both give the same meaning. NLTK has no empty categories, no
phrases, no coordination rule and no bootstrapping, so the converter (1) deletes the words progport's
best derivation uses as ``empty`` from the token list, (2) joins the phrases it uses into one token
(``and_then``), (3) expands
each ``conj`` entry into one ``(X\\X)/X`` entry per coordinable category X of the lexicon with the
same pointwise meaning, (4) spells digits in primitive names as words (NLTK's are letters only:
``GOALS3`` -> ``GOALSThree``), and (5) skips sentences with words outside the lexicon (e.g. "ring").
"""

from __future__ import annotations

import argparse
import math
import os
import re
import statistics
import sys
import time
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from progport.ccg import Lexicon, Parser, load_lexicon
from progport.ccg.categories import CONJ, EMPTY, Category, Functor
from progport.ccg.programs import program_to_term
from progport.ccg.rules import coordinate
from progport.ccg.semantics import App, Const, Lam, Op, Term, Var
from progport.ccg.semtypes import arguments, final_result
from progport.ccg.tokens import tokenize
from progport.dsl.signatures import SIGNATURES
from progport.testing.templates import TemplateSentence, sample_sentences


def to_nltk_logic(term: Term, scope: tuple[str, ...] = (), tag: int = 0) -> str:
    """A term in NLTK's logic syntax: ``\\X10.filter(X10,c_red)``; constants get a ``c_`` prefix.

    Variables are named ``X<tag><depth>``, a different ``tag`` per converted entry, so that derivation
    traces stay readable (NLTK renames clashing variables itself).
    """
    if isinstance(term, Var):
        return scope[-1 - term.index]
    if isinstance(term, Lam):
        name = f"X{tag}{len(scope)}"
        return f"\\{name}.{to_nltk_logic(term.body, (*scope, name), tag)}"
    if isinstance(term, App):
        fn = to_nltk_logic(term.fn, scope, tag)
        fn = f"({fn})" if isinstance(term.fn, Lam) else fn
        return f"{fn}({to_nltk_logic(term.arg, scope, tag)})"
    if isinstance(term, Op):
        if not term.args:
            return term.op
        return f"{term.op}({','.join(to_nltk_logic(a, scope, tag) for a in term.args)})"
    assert isinstance(term, Const)
    return "c_" + "".join(ch if ch.isalnum() else "_" for ch in term.name)


def _subcategories(cat: Category) -> Iterable[Category]:
    yield cat
    if isinstance(cat, Functor):
        yield from _subcategories(cat.result)
        yield from _subcategories(cat.arg)


_DIGITS = ("Zero", "One", "Two", "Three", "Four", "Five", "Six", "Seven", "Eight", "Nine")


def nltk_category(cat: Category | str) -> str:
    """A category in NLTK's syntax, where primitive names are letters only: ``GOALS3`` -> ``GOALSThree``."""
    return re.sub(r"[0-9]", lambda m: _DIGITS[int(m.group())], str(cat))


def nltk_lexicon_text(lexicon: Lexicon) -> str:
    """The lexicon in NLTK's ``word => category {semantics}`` format (see the module docstring)."""
    prims = sorted(lexicon.primitives, key=lambda p: (p != "S", p))  # the first primitive is the start
    lines = [":- " + ", ".join(map(nltk_category, prims))]
    categories = {c for e in lexicon for c in _subcategories(e.category)} - {CONJ, EMPTY}
    tag = 0
    for entry in lexicon:
        token = "_".join(entry.phrase)
        if entry.category == EMPTY:
            continue
        if entry.category == CONJ:
            assert isinstance(entry.semantics, Const)
            op = entry.semantics.name
            for cat in sorted(categories, key=str):
                ctype = lexicon.semtype(cat)
                if final_result(ctype) != SIGNATURES[op].result:
                    continue
                # conj X => X\X : lambda x. op(x, X) becomes  and => (X\X)/X : lambda y. lambda x. op(x, y);
                # inside coordinate's term y is under lambda x and one lambda per argument of X
                body = coordinate(op, Var(len(arguments(ctype)) + 1, "y"), ctype)
                assert body is not None
                meaning = Lam(body, "y")
                functor = Functor(Functor(cat, "\\", cat), "/", cat)
                tag += 1
                lines.append(f"{token} => {nltk_category(functor)} {{{to_nltk_logic(meaning, tag=tag)}}}")
            continue
        tag += 1
        lines.append(
            f"{token} => {nltk_category(entry.category)} {{{to_nltk_logic(entry.semantics, tag=tag)}}}"
        )
    return "\n".join(lines)


def nltk_tokens(lexicon: Lexicon, parser: Parser, text: str) -> list[str] | None:
    """The token list NLTK parses (None: a word outside the lexicon).

    The words of progport's best derivation: lemmas, the phrases it uses joined ("and_then"), the
    words it uses as ``empty`` dropped (a word may have empty and other senses: "all", "object").
    """
    words = [t.lemma for t in tokenize(text, parser.known)]
    result = parser.parse(text)
    if not result.ok or result.novel_words:
        return None
    leaves = result.best.derivation.leaves()
    return ["_".join(words[leaf.start : leaf.end]) for leaf in leaves if leaf.category != EMPTY]


@dataclass(frozen=True)
class Timing:
    """Per-sentence wall-clock latencies and the CPU time of the whole run."""

    per_sentence_s: list[float]
    cpu_s: float

    @property
    def rate(self) -> float:
        """Sentences per wall-clock second."""
        return len(self.per_sentence_s) / sum(self.per_sentence_s)

    @property
    def cpu_rate(self) -> float:
        """Sentences per CPU second (insensitive to other processes on a shared machine)."""
        return len(self.per_sentence_s) / self.cpu_s

    def quantile_ms(self, q: float) -> float:
        """The ``q`` quantile of the latencies, in milliseconds."""
        values = sorted(self.per_sentence_s)
        return 1000 * values[min(len(values) - 1, math.ceil(q * len(values)) - 1)]

    def line(self, label: str) -> str:
        """One report line."""
        return (
            f"  {label}{len(self.per_sentence_s):5d} sentences  {self.rate:8.0f} sentences/s (wall)  "
            f"{self.cpu_rate:8.0f} sentences/s (CPU)  p50 {self.quantile_ms(0.5):7.3f} ms  "
            f"p99 {self.quantile_ms(0.99):7.3f} ms"
        )


def time_ours(parser: Parser, sentences: Sequence[TemplateSentence]) -> tuple[Timing, int]:
    """Parse every sentence; return the timing and how many gave exactly the expected program."""
    times, correct = [], 0
    cpu = time.process_time()
    for s in sentences:
        start = time.perf_counter()
        result = parser.parse(s.text)
        times.append(time.perf_counter() - start)
        correct += int(result.program == s.program)
    return Timing(times, time.process_time() - cpu), correct


def distinct(sentences: Iterable[TemplateSentence]) -> list[TemplateSentence]:
    """Sentences without repeats (so that no measurement profits from parsing a sentence twice)."""
    return list({s.text: s for s in sentences}.values())


def report_paraphrases(parser: Parser) -> None:
    """Time the everyday-phrasing set (tests/ccg/paraphrases.py) and print role-exact rates by family."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "ccg"))
    from paraphrases import paraphrase_set  # type: ignore[import-not-found]

    cases = paraphrase_set()
    sentences = [TemplateSentence(c.family, c.text, c.program, ()) for c in cases]
    timing, _ = time_ours(parser, sentences)
    total: Counter[str] = Counter()
    exact: Counter[str] = Counter()
    for case in cases:
        total[case.family] += 1
        exact[case.family] += int(parser.parse(case.text).program == case.program)
    print(f"\nparaphrase set (tests/ccg/paraphrases.py: {len(cases)} everyday phrasings of all 16 tasks)")
    print(timing.line("phrasings ") + f"  role-exact: {sum(exact.values())}/{len(cases)}")
    for family in total:
        rate = exact[family] / total[family]
        print(f"    {family:22s} {exact[family]:4d}/{total[family]:<4d} {100 * rate:6.1f}%")


def main(argv: Sequence[str] | None = None) -> None:
    """Run the benchmark and print its table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sentences", type=int, default=3000, help="sentences for progport's parser")
    ap.add_argument("--nltk-sentences", type=int, default=400, help="of those, how many NLTK parses too")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lexicon", default=None, help="lexicon file (default: the shipped one)")
    args = ap.parse_args(argv)

    from nltk.ccg import chart as nltk_chart
    from nltk.ccg import lexicon as nltk_lexicon
    from nltk.sem.logic import Expression

    lexicon = load_lexicon(args.lexicon)
    parser = Parser(lexicon)
    rng = np.random.default_rng(args.seed)
    warm = sample_sentences(np.random.default_rng(args.seed + 1), 200, "train")
    train = distinct(sample_sentences(rng, args.sentences, "train"))
    test = distinct(sample_sentences(rng, max(args.sentences // 3, 1), "test"))
    warm = [s for s in warm if s.text not in {t.text for t in train}]
    for s in warm:  # warm-up on other sentences (rule-match memo, lazily built tables)
        parser.parse(s.text)

    print(f"load average: {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} CPU(s)")
    print(
        f"sampled {args.sentences} train and {max(args.sentences // 3, 1)} test instructions; distinct ones are timed"
    )
    ours_train, ok_train = time_ours(parser, train)
    ours_test, ok_test = time_ours(parser, test)
    print("\nprogport CCG (in-process, one sentence at a time; distinct sentences)")
    print(ours_train.line("train  ") + f"  expected program: {ok_train}/{len(train)}")
    print(ours_test.line("test*  ") + f"  expected program: {ok_test}/{len(test)}")
    print("  (* test split: unseen words, parsed through syntactic bootstrapping)")
    report_paraphrases(parser)

    nltk_lex = nltk_lexicon.fromstring(nltk_lexicon_text(lexicon), include_semantics=True)
    nltk_parser = nltk_chart.CCGChartParser(nltk_lex, nltk_chart.ApplicationRuleSet)
    subset = [(s, toks) for s in train if (toks := nltk_tokens(lexicon, parser, s.text)) is not None]
    skipped = len(train) - len(subset)
    subset = subset[: args.nltk_sentences]
    fresh = Parser(lexicon)  # a parser that has not seen these sentences
    for s in warm:
        fresh.parse(s.text)
    for _, toks in subset[:20]:  # warm-up
        list(nltk_parser.parse(toks))
    # interleaved: each sentence is timed with both parsers back to back, so load changes on a
    # shared machine hit both alike
    nltk_wall, nltk_cpu, ours_wall, ours_cpu = [], 0.0, [], 0.0
    agree, parse_counts, timeouts = 0, [], 0
    for s, toks in subset:
        c0, w0 = time.process_time(), time.perf_counter()
        fresh.parse(s.text)
        c1, w1 = time.process_time(), time.perf_counter()
        try:
            trees = list(nltk_parser.parse(toks))
            meanings = {str(t.label()[0].semantics().simplify()) for t in trees}
        except TimeoutError:
            timeouts += 1
            trees, meanings = [], set()
        c2, w2 = time.process_time(), time.perf_counter()
        ours_wall.append(w1 - w0)
        ours_cpu += c1 - c0
        nltk_wall.append(w2 - w1)
        nltk_cpu += c2 - c1
        parse_counts.append(len(trees))
        expected = Expression.fromstring(to_nltk_logic(program_to_term(s.program)))
        agree += int(len(meanings) == 1 and Expression.fromstring(next(iter(meanings))) == expected)
    nltk_timing = Timing(nltk_wall, nltk_cpu)
    ours_subset = Timing(ours_wall, ours_cpu)
    print(
        f"\nNLTK {__import__('nltk').__version__} CCGChartParser (application rules) on {len(subset)} of the train sentences"
    )
    print(f"  ({skipped} of {len(train)} skipped: words outside the lexicon, e.g. 'ring')")
    print(nltk_timing.line("NLTK:     ") + f"  timeouts {timeouts}")
    print(ours_subset.line("progport: ") + "  (same sentences, fresh parser, interleaved)")
    print(f"  same meaning (one distinct NLTK meaning equal to progport's program): {agree}/{len(subset)}")
    print(
        f"  NLTK derivation trees per sentence: mean {statistics.mean(parse_counts):.2f}, max {max(parse_counts)} "
        "(progport packs them into one item per meaning)"
    )
    print(
        f"  speed ratio progport / NLTK: {ours_subset.rate / nltk_timing.rate:.1f}x (wall clock), "
        f"{ours_subset.cpu_rate / nltk_timing.cpu_rate:.1f}x (CPU time)"
    )


if __name__ == "__main__":
    main()
