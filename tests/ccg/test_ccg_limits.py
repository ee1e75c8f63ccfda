"""The parser's deterministic limits and the CLI's input checks (regressions of a bug report).

* a work budget counted in chart items replaces the wall-clock deadline;
* instructions over ``max_chars`` / ``max_words`` are refused (``progport parse``: one line, exit 2,
  for a TEXT argument; an error record of its own for a ``--file`` line, and the batch goes on);
* long input stays fast (the fragment cover is linear in the chart's cells);
* invalid UTF-8 in argv is an error naming where, on a line of stdin or a file that line's error
  record, and output is always UTF-8;
* lexicon terms nested too deeply are a located error, not a RecursionError;
* every syntax error of a lexicon file is reported, one line each.
"""

from __future__ import annotations

import functools
import io
import itertools
import json
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from progport.ccg import LexiconError, Parser, ParserConfig, ParseResult, lexicon_from_text
from progport.ccg.chart import DEFAULT_MAX_CHART_ITEMS, MAX_CATEGORY_CHARS, Chart
from progport.ccg.failure import fragment_cover
from progport.ccg.results import Fragment
from progport.ccg.syntax import MAX_NESTING, CcgSyntaxError, parse_text, read_category, read_term
from progport.cli import build_app
from progport.commands.parse import decode_lines
from progport.errors import ConfigError
from progport.testing.timing import cpu_seconds

RUNNER = CliRunner()
APP = build_app()
T = TypeVar("T")

RELATIVES = "pack the flower in the brown box left of the star right of the diamond"
VOCAB = [
    "pack", "the", "red", "blue", "and", "and", "block", "box", "in", "into", "left", "right", "of",
    "star", "all", "a", "letter", "shape", "hole", "to", "then", "pile", "dax",
]  # fmt: skip
# 60 words (the limit) of known words that combine in very many ways: the slowest inputs found
WORST = [
    " ".join(("and and of " * 20).split()[:60]),
    " ".join(("and and star " * 20).split()[:60]),
    " ".join(("of and and " * 20).split()[:60]),
    " ".join(("butterfinger and and " * 20).split()[:60]),
    " ".join(("red and blue and " * 15).split()[:60]),
    " ".join(("left and " * 30).split()[:60]),
    " ".join(("red and " * 30).split()[:60]),
    " ".join(("a and " * 30).split()[:60]),
]


def cli(
    *args: str | bytes, stdin: bytes = b"", env: dict[str, str] | None = None
) -> subprocess.CompletedProcess[bytes]:
    """``python -m progport.cli ARGS`` in a subprocess, with raw bytes in and out."""
    return subprocess.run(
        [sys.executable, "-m", "progport.cli", *args],
        input=stdin,
        capture_output=True,
        timeout=120,
        check=False,
        env=env,
    )


def one_error_line(proc: subprocess.CompletedProcess[bytes]) -> str:
    """The single ``error: ...`` line of a command that must have refused its input."""
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == b""
    text = proc.stderr.decode("utf-8")  # strict: the message itself is valid UTF-8
    assert "Traceback" not in text
    lines = text.strip().splitlines()
    assert len(lines) == 1, text
    return lines[0]


def same_outcome(a: ParseResult, b: ParseResult) -> None:
    assert (a.ok, a.program_text, a.tokens) == (b.ok, b.program_text, b.tokens)
    assert [r.score for r in a.readings] == [r.score for r in b.readings]
    if a.failure is not None and b.failure is not None:
        assert a.failure.message == b.failure.message
        assert a.failure.fragments == b.failure.fragments


# --- 1. the work budget -------------------------------------------------------------------------


def test_no_time_based_option_is_left() -> None:
    assert not any("time" in name for name in ParserConfig.__dataclass_fields__)
    with pytest.raises(TypeError):
        ParserConfig(time_limit_s=0.5)  # type: ignore[call-arg]
    assert ParserConfig().max_chart_items == DEFAULT_MAX_CHART_ITEMS
    with pytest.raises(ConfigError, match="max_chart_items must be at least 1, got 0"):
        ParserConfig(max_chart_items=0)


def test_budget_is_an_exact_threshold(parser: Parser) -> None:
    # the budget a sentence needs is a number: with it the sentence parses, with one less it does not
    need = parser.chart(tuple(RELATIVES.split()), bootstrap=False).budget.used  # type: ignore[union-attr]
    assert 0 < need < DEFAULT_MAX_CHART_ITEMS // 100
    enough = Parser(parser.lexicon, ParserConfig(max_chart_items=need)).parse(RELATIVES)
    assert enough.ok and enough.program == parser.parse(RELATIVES).program

    def parses(budget: int) -> bool:
        return Parser(parser.lexicon, ParserConfig(max_chart_items=budget)).parse(RELATIVES).ok

    # the least budget that parses (the chart's last pairs may be ones the parse does not need)
    low, high = 1, need
    while low < high:
        mid = (low + high) // 2
        low, high = (low, mid) if parses(mid) else (mid + 1, high)
    short = Parser(parser.lexicon, ParserConfig(max_chart_items=low - 1)).parse(RELATIVES)
    assert short.failure is not None
    assert short.failure.message == (
        f"parse abandoned: work budget of {low - 1} chart items exhausted (too many combinations)"
    )


def test_exhausted_budget_message_names_the_budget_not_seconds(parser: Parser) -> None:
    result = parser.parse(" ".join(("red and " * 30).split()[:60]))
    assert result.failure is not None
    assert result.failure.message == (
        f"parse abandoned: work budget of {DEFAULT_MAX_CHART_ITEMS} chart items exhausted (too many combinations)"
    )
    assert not re.search(r"\d s\b|second", result.failure.message)


@pytest.mark.parametrize("text", WORST, ids=range(len(WORST)))
def test_worst_inputs_at_the_limits_are_fast_and_repeatable(parser: Parser, text: str) -> None:
    assert ParserConfig().length_problem(text) is None  # within the limits: really parsed
    fresh = Parser(parser.lexicon)
    result, seconds = cpu_seconds(lambda: fresh.parse(text))
    assert seconds < 1.0, seconds
    # the modifier chains stop on the budget; "and and ..." fails at once, since a conjunction half
    # is never coordinated again (progport.ccg.rules.Coordination)
    assert result.failure is not None
    assert ("work budget" in result.failure.message) == ("and and" not in text)
    same_outcome(result, parser.parse(text))  # a warm parser (other memos) stops at the same point
    same_outcome(result, fresh.parse(text))


def test_nested_coordination_cannot_grow_categories_exponentially(parser: Parser) -> None:
    # conj X => X\\X doubles a category: "and and ... and red" built categories of 2^k characters;
    # a conjunction half is no conjunct, so halves do not nest (MAX_CATEGORY_CHARS stays as a cap)
    for n in (20, 40, 59):
        result, seconds = cpu_seconds(functools.partial(parser.parse, "and " * n + "red"))
        assert seconds < 1.0, (n, seconds)
        assert result.failure is not None and len(result.failure.message) < 1000
    chart = parser.chart(tuple(["and"] * 8 + ["red"]))
    longest = max(
        len(str(it.category)) for s in range(9) for e in range(s + 1, 10) for it in chart.items(s, e)
    )
    lexical = max(len(str(e.category)) for e in parser.lexicon)
    assert longest <= 2 * lexical + 5 < MAX_CATEGORY_CHARS  # one level: X\\X of a lexical X at most


def test_seven_way_coordination_fits_the_default_budget(parser: Parser) -> None:
    colours = ["red", "blue", "green", "yellow", "brown", "gray", "cyan", "black"]
    seven = parser.parse("pack the " + " and ".join(colours[:7]) + " blocks into the brown box")
    assert seven.ok, seven.failure
    eight = parser.parse("pack the " + " and ".join(colours) + " blocks into the brown box")
    assert eight.failure is not None and "work budget" in eight.failure.message


_WARM: dict[int, Parser] = {}  # one parser per budget, shared by the examples (their memos fill up)


def _warm(budget: int) -> Parser:
    if budget not in _WARM:
        lexicon = next(iter(_WARM.values())).lexicon if _WARM else None
        _WARM[budget] = Parser(lexicon, ParserConfig(max_chart_items=budget))
    return _WARM[budget]


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.sampled_from(VOCAB), min_size=1, max_size=10),
    st.sampled_from([1, 3, 10, 30, 100, 1000]),
)
def test_outcome_depends_on_the_budget_only_not_on_memos(words: list[str], budget: int) -> None:
    text = " ".join(words)
    warm = _warm(budget)
    fresh = Parser(warm.lexicon, warm.config)
    same_outcome(warm.parse(text), fresh.parse(text))


# --- 2. input length limits ----------------------------------------------------------------------


def test_length_limits_are_checked_before_parsing() -> None:
    config = ParserConfig()
    assert (config.max_chars, config.max_words) == (1000, 60)
    assert config.length_problem("a " * 60) is None
    assert config.length_problem("a " * 61) == "instruction too long: 61 words (at most 60)"
    assert config.length_problem("x" * 1000) is None
    assert config.length_problem("x" * 1001) == "instruction too long: 1001 characters (at most 1000)"
    small = ParserConfig(max_chars=10, max_words=2)
    assert small.length_problem("a b c") == "instruction too long: 3 words (at most 2)"
    assert small.length_problem("?!" * 6) == "instruction too long: 12 characters (at most 10)"


def test_parser_refuses_text_over_max_chars_without_tokenising(parser: Parser) -> None:
    result = parser.parse("red " * 20_000)
    assert result.failure is not None and result.tokens == ()
    assert result.failure.message == "instruction too long: 80000 characters (at most 1000)"


def test_cli_refuses_too_many_words_with_one_line() -> None:
    line = one_error_line(cli("parse", "pack the flower in the brown box", "a " * 70))
    assert line == "error: argument 2: instruction too long: 70 words (at most 60)"


def json_records(proc: subprocess.CompletedProcess[bytes]) -> list[dict[str, object]]:
    """The JSON lines of a ``parse --json`` batch that must have gone through (exit 0, no stderr)."""
    assert proc.returncode == 0 and proc.stderr == b"", proc.stderr
    return [json.loads(line) for line in proc.stdout.decode("utf-8").splitlines()]


def input_error(message: str, text: str) -> dict[str, object]:
    """The record of a line that cannot be parsed: the shape of every other failure's record."""
    error: dict[str, object] = {"message": message, "unknown_words": [], "fragments": [], "failed_combination": None}
    return {"text": text, "ok": False, "error": error}


def test_an_over_long_line_is_an_error_record_and_the_batch_goes_on(tmp_path: Path) -> None:
    # it stopped the whole batch: 0 JSON lines for 17 inputs and exit 2 (issue 27, item 16)
    file = tmp_path / "in.txt"
    lines = ["pack the flower in the brown box"] * 8 + ["red " * 20_000, "a " * 70] + ["pack the wug"] * 7
    file.write_text("\n".join(lines) + "\n", encoding="utf-8")
    records = json_records(cli("parse", "--json", "--file", str(file)))
    assert [r["text"] for r in records] == [line.strip() for line in lines]
    assert records[8] == input_error(
        f"--file {file} line 9: instruction too long: 79999 characters (at most 1000)", lines[8].strip()
    )
    assert records[9] == input_error(f"--file {file} line 10: instruction too long: 70 words (at most 60)",
                                     lines[9].strip())  # fmt: skip
    assert all(r["ok"] for r in records[:8]) and set(records[10]) == set(records[9])
    plain = cli("parse", "--file", str(file))
    assert plain.returncode == 0 and b"line 9: instruction too long" in plain.stdout, plain.stderr


# --- 3. long input is fast ------------------------------------------------------------------------


def test_a_20000_word_line_is_refused_fast(parser: Parser) -> None:
    result, seconds = cpu_seconds(lambda: parser.parse(" ".join(["red"] * 20_000)))
    assert result.failure is not None and seconds < 0.05, seconds


@pytest.mark.parametrize(
    "text", ["red " * 20_000, " ".join(f"w{i}" for i in range(20_000)), "a and " * 10_000]
)
def test_fragments_of_20000_words_are_linear(parser: Parser, text: str) -> None:
    # with max_chars raised, a 20,000-word line gets its fragment cover (it was quadratic: 39 s)
    roomy = Parser(parser.lexicon, ParserConfig(max_chars=len(text)))
    result, seconds = cpu_seconds(lambda: roomy.parse(text))
    assert seconds < 3.0, seconds
    assert result.failure is not None and result.failure.message.startswith("instruction too long: ")
    fragments = result.failure.fragments
    assert fragments[0].start == 0 and fragments[-1].end == len(result.tokens)
    assert all(a.end == b.start for a, b in itertools.pairwise(fragments))


def _quadratic_cover(chart: Chart, n: int) -> list[tuple[int, int]]:
    """The cover the old, quadratic dynamic programme found (the reference for ties)."""
    best = [0] + [n + 1] * n
    back = [0] * (n + 1)
    for end in range(1, n + 1):
        for start in range(end):
            if best[start] + 1 < best[end] and (chart.has(start, end) or end == start + 1):
                best[end], back[end] = best[start] + 1, start
    spans = []
    end = n
    while end > 0:
        spans.append((back[end], end))
        end = back[end]
    return spans[::-1]


@settings(max_examples=150, deadline=None)
@given(
    st.lists(st.sampled_from([*VOCAB, "wug"]), min_size=1, max_size=12),
    st.sampled_from([5, 50, DEFAULT_MAX_CHART_ITEMS]),
)
def test_linear_fragment_cover_equals_the_quadratic_one(words: list[str], budget: int) -> None:
    parser = _warm(budget)
    chart = parser.chart(tuple(words), bootstrap=False)  # partial when the budget runs out
    cover: list[Fragment] = fragment_cover(chart, words)
    assert [(f.start, f.end) for f in cover] == _quadratic_cover(chart, len(words))


# --- 4. UTF-8 in, UTF-8 out -----------------------------------------------------------------------


def test_invalid_utf8_on_stdin_is_that_lines_record_naming_the_byte_offset() -> None:
    data = b"pack the flower in the brown box\npack the \xff box\npack the flower in the brown box\n"
    records = json_records(cli("parse", "--json", "--file", "-", stdin=data))
    assert [r["ok"] for r in records] == [True, False, True]
    message = "--file - line 2: not valid UTF-8: byte 0xff at byte offset 9 of the line (42 of the input)"
    assert records[1] == input_error(message, "pack the \\xff box")


def test_invalid_utf8_in_a_file_names_line_and_byte_offset(tmp_path: Path) -> None:
    file = tmp_path / "in.txt"
    file.write_bytes(b"pack the box\r\n\r\npush the caf\xc3 block\r\n")
    proc = cli("parse", "--file", str(file))
    assert proc.returncode == 0, proc.stderr
    assert (
        f"--file {file} line 3: not valid UTF-8: byte 0xc3 at byte offset 12 of the line (28 of the input)"
        in proc.stdout.decode("utf-8")
    )


def test_invalid_utf8_in_argv_is_refused() -> None:
    # on Linux, argv bytes reach Python as surrogateescape'd str: they must not be echoed back
    line = one_error_line(cli("parse", "--json", "pack the box", b"pack the \xffbox"))
    assert line == "error: argument 2 is not valid UTF-8: byte 0xff at byte offset 9"


def test_output_is_utf8_whatever_the_locale_encoding() -> None:
    import os

    env = {**os.environ, "PYTHONIOENCODING": "ascii"}
    stdin = "pack the café flower in the brown box ✓\n".encode()
    proc = cli("parse", "--json", "--file", "-", "pack the naïve star in the box", stdin=stdin, env=env)
    assert proc.returncode == 0, proc.stderr
    lines = [json.loads(line) for line in proc.stdout.decode("utf-8").splitlines()]  # strict decoding
    assert [d["text"] for d in lines] == [
        "pack the naïve star in the box",
        "pack the café flower in the brown box ✓",
    ]
    plain = cli("parse", "pack the café flower", env=env)
    assert plain.returncode == 0 and "café" in plain.stdout.decode("utf-8")


def _universal_lines(data: bytes, encoding: str = "utf-8-sig") -> list[str]:
    """Lines as Python's text files read them (the reference for ``decode_lines``)."""
    return io.TextIOWrapper(io.BytesIO(data), encoding=encoding, newline=None).read().split("\n")


@settings(max_examples=300, deadline=None)
@given(
    st.lists(st.one_of(st.binary(max_size=12), st.text(max_size=8).map(str.encode)), max_size=6).flatmap(
        lambda parts: st.sampled_from([b"\n", b"\r\n", b"\r"]).map(lambda nl: nl.join(parts))
    )
)
def test_decode_lines_accepts_utf8_and_locates_the_first_bad_byte(data: bytes) -> None:
    decoded = decode_lines(data, "-")
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as err:
        bad = [line for line in decoded if line.problem is not None]
        message = bad[0].problem
        assert message is not None
        found = re.fullmatch(
            r"--file - line (\d+): not valid UTF-8: byte 0x([0-9a-f]{2}) at byte offset (\d+) of the "
            r"line \((\d+) of the input\)",
            message,
        )
        assert found, message
        line, byte, in_line, offset = int(found[1]), int(found[2], 16), int(found[3]), int(found[4])
        assert offset == err.start and byte == data[offset]
        before = _universal_lines(data[:offset], "utf-8")  # offsets count a byte-order mark too
        assert line == len(before) and in_line == len(before[-1].encode("utf-8"))
        assert bad[0].origin == f"--file - line {line}"
        good = [(line.origin, line.text) for line in decoded if line.problem is None]
        valid = [(i, raw.decode("utf-8", "replace")) for i, raw in enumerate(re.split(rb"\r\n?|\n", data), 1)]
        assert all(text.strip() == dict(valid)[int(at.rsplit(" ", 1)[1])].removeprefix("\ufeff").strip()
                   for at, text in good)  # fmt: skip
    else:
        lines = _universal_lines(data)
        assert [(line.origin, line.text, line.problem) for line in decoded] == [
            (f"--file - line {i}", s.strip(), None) for i, s in enumerate(lines, 1) if s.strip()
        ]


def test_parse_command_imports_no_torch_or_pybullet(tmp_path: Path) -> None:
    learned = str(tmp_path / "learned.json")
    probe = (
        "import sys\nfrom progport.cli import main\nfor args in (['parse', '--json', 'pack the flower in "
        f"the brown box'], ['parse', '--learn', {learned!r}, 'pack the daxy in the box'], "
        f"['lexicon', 'check', {learned!r}]):\n"
        "    try:\n        main(args)\n    except SystemExit:\n        pass\n"
        "print(sorted(m for m in ('torch', 'pybullet') if m in sys.modules))"
    )
    proc = subprocess.run(
        [sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True
    )
    assert proc.stdout.strip().splitlines()[-1] == "[]"


# --- 5. nesting too deep for Python's stack --------------------------------------------------------

HEADER = "category S : Plan\ncategory N : Object\n"


def _deep_lambdas(n: int) -> str:
    return "".join(f"lambda x{i}. " for i in range(n)) + "x0"


def test_lexicon_check_of_3000_nested_lambdas_is_one_located_error(tmp_path: Path) -> None:
    file = tmp_path / "deep.lex"
    file.write_text(HEADER + "red := N : " + _deep_lambdas(3000) + "\n", encoding="utf-8")
    proc = cli("lexicon", "check", str(file))
    assert proc.returncode == 2 and b"Traceback" not in proc.stderr, proc.stderr[-500:]
    assert proc.stdout.decode().splitlines() == [
        f"{file}:3:12: term nested too deeply: 3001 levels (at most {MAX_NESTING})",
        f"{file}: invalid (1 problem(s))",
    ]
    # loading it for parsing is the same single line, no traceback
    line = one_error_line(cli("parse", "--lexicon", str(file), "pack the box"))
    assert (
        line
        == f"error: invalid lexicon: {file}:3:12: term nested too deeply: 3001 levels (at most {MAX_NESTING})"
    )


@pytest.mark.parametrize(
    ("line", "where"),
    [
        (
            "red := N : " + "filter(" * 3000 + "scene()" + ", red)" * 3000,
            "3:12: term nested too deeply: 3002 levels",
        ),
        (
            "red := N : lambda g. g(" + ", ".join(["x"] * 3000) + ")",
            "3:12: term nested too deeply: 3003 levels",
        ),
        (
            "red := " + "/".join(["N"] * 3000) + " : lambda x. x",
            "3:8: category nested too deeply: 3001 levels",
        ),
        ("red := " + "(" * 3000 + "N" + ")" * 3000 + " : x", "3:8: category nested too deeply: 3002 levels"),
        (
            "category T : " + " -> ".join(["Object"] * 3000),
            "3:14: semantic type nested too deeply: 3001 levels",
        ),
        ("family f := N : " + _deep_lambdas(3000), "3:17: term nested too deeply: 3001 levels"),
    ],
    ids=["calls", "curried", "slashes", "parentheses", "arrows", "family"],
)
def test_every_kind_of_deep_nesting_is_a_located_error(line: str, where: str) -> None:
    with pytest.raises(LexiconError) as info:
        lexicon_from_text(HEADER + line + "\n", "x.lex")
    assert info.value.errors == [f"x.lex:{where} (at most {MAX_NESTING})"]


def test_reading_deep_terms_and_categories_is_a_syntax_error() -> None:
    with pytest.raises(CcgSyntaxError, match=r"^1:1: term nested too deeply: 3001 levels"):
        read_term(_deep_lambdas(3000))
    with pytest.raises(CcgSyntaxError, match=r"^1:1: category nested too deeply: 3001 levels"):
        read_category("/".join(["N"] * 3000))


def _in_a_deep_stack(frames: int, work: Callable[[], T]) -> T:
    """``work()`` called ``frames`` calls deep (a caller such as pytest or the CLI uses some stack)."""
    return work() if frames == 0 else _in_a_deep_stack(frames - 1, work)


def test_nesting_at_the_limit_loads_and_parses() -> None:
    calls = MAX_NESTING - 2  # lambda x. filter(filter(...(x, red)...)): calls + 2 levels
    text = (
        HEADER
        + "category NP : Object\nthe := NP/N : lambda x. x\nbox := N : filter(scene(), box)\n"
        + "go := S/NP : lambda o. do(goal(o, o, in), go)\n"
        + "red := N/N : lambda x. "
        + "filter(" * calls
        + "x"
        + ", red)" * calls
        + "\n"
    )
    lexicon = _in_a_deep_stack(200, lambda: lexicon_from_text(text, "x.lex"))
    result = _in_a_deep_stack(200, lambda: Parser(lexicon).parse("go the red red box"))
    assert result.ok, result.failure
    with pytest.raises(LexiconError, match=f"term nested too deeply: {MAX_NESTING + 1} levels"):
        lexicon_from_text(
            text.replace("x. filter(", "x. filter(filter(", 1).replace("red)\n", "red), red)\n"), "x.lex"
        )
    # sentences compose such meanings ever deeper: the parser fails cleanly instead of raising
    for n in (10, 20, 40):
        long = Parser(lexicon).parse("go the " + "red " * n + "box")
        assert long.ok or long.failure is not None


# --- 6. every syntax error of a lexicon file --------------------------------------------------------

GOOD_LINES = [
    "red := N : filter(scene(), red)",
    "# a comment",
    "",
    "go := S/N : lambda o. do(goal(o, o, in), go)",
    "blue, green := N : filter(scene(), thing) @ 0.5",
]
BAD_LINES = [
    "red := N : filter(scene(), red",  # unexpected end of line
    "blue := N/ : x",  # unexpected ':'
    "category T : Obj",  # unknown DSL type (found while transforming)
    "green := N : filter(scene(), green) @",  # no weight
    ")) := ((",  # unexpected character at the start
    "deep := N : " + _deep_lambdas(MAX_NESTING + 5),  # nested too deeply
]


def test_lexicon_check_reports_every_syntax_error_one_line_each(tmp_path: Path) -> None:
    file = tmp_path / "bad.lex"
    file.write_text(
        HEADER + "\n".join([BAD_LINES[0], GOOD_LINES[0], *BAD_LINES[1:4]]) + "\n", encoding="utf-8"
    )
    result = RUNNER.invoke(APP, ["lexicon", "check", str(file)])
    assert result.exit_code == 2
    assert result.stdout.splitlines() == [
        f"{file}:3:31: unexpected end of line, expected ')', ','",
        f"{file}:5:12: unexpected ':', expected '(', name",
        f"{file}:6:14: unknown DSL type 'Obj' (valid: Object, ObjProp, ObjRel, Action, Goal, Plan)",
        f"{file}:7:38: unexpected end of line, expected number",
        f"{file}: invalid (4 problem(s))",
    ]


def _whole_text_error(text: str) -> str:
    with pytest.raises(CcgSyntaxError) as info:
        parse_text(text, "lexicon", "x.lex")
    return str(info.value)


@settings(max_examples=120, deadline=None)
@given(
    st.lists(
        st.one_of(st.sampled_from(GOOD_LINES), st.sampled_from(BAD_LINES)), min_size=1, max_size=8
    ).filter(lambda lines: any(line in BAD_LINES for line in lines)),
    st.booleans(),
)
def test_each_bad_line_is_reported_as_if_it_were_the_only_one(lines: list[str], final_newline: bool) -> None:
    text = HEADER + "\n".join(lines) + ("\n" if final_newline else "")
    with pytest.raises(LexiconError) as info:
        lexicon_from_text(text, "x.lex")
    bad = [i for i, line in enumerate(lines) if line in BAD_LINES]
    assert [int(e.split(":")[1]) for e in info.value.errors] == [i + 3 for i in bad]
    for i, error in zip(bad, info.value.errors, strict=True):
        alone = [line if j == i else "# fine" for j, line in enumerate(lines)]
        assert error == _whole_text_error(HEADER + "\n".join(alone) + ("\n" if final_newline else ""))
