"""``parse --learn FILE`` under faults (issue 27, items 3, 4 and 14): concurrent learners lose no
words, a symlink is written through and a file's mode kept, control characters in a learned file's
fields are refused (they would add lexicon lines of their own)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from progport.ccg.user_lexicon import LearnedWord, merged, read_learned, write_learned
from progport.cli import build_app
from progport.errors import DataError

RUNNER = CliRunner()
APP = build_app()
WORDS = ["blicket", "dax", "wug", "fep", "toma", "zorp", "kiki", "bouba"]


def _learn(learned: Path, *sentences: str) -> None:
    done = RUNNER.invoke(APP, ["parse", "--json", "--learn", str(learned), *sentences])
    assert done.exit_code == 0, done.output


def _words(learned: Path) -> dict[str, int]:
    return {w["word"]: w["count"] for w in json.loads(learned.read_text(encoding="utf-8"))["words"]}


def test_concurrent_learners_keep_every_word(tmp_path: Path) -> None:
    """8 processes at once, each learning its own word twice over: every word kept, every sighting counted."""
    learned = tmp_path / "me.json"
    env = {**os.environ, "PROGPORT_CACHE": str(tmp_path / "cache")}
    procs = [
        subprocess.Popen(
            [
                sys.executable,
                "-m",
                "progport.cli",
                "parse",
                "--learn",
                str(learned),
                f"pack the {word} block in the brown box",
                f"put the {word} block in the green bowl",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for word in WORDS
    ]
    for proc in procs:
        _, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err
    assert _words(learned) == dict.fromkeys(WORDS, 2)
    assert not list(tmp_path.glob(".me.json.*.tmp"))


def test_merged_adds_this_runs_sightings_to_what_others_wrote() -> None:
    a, b, c = (LearnedWord(w, "N/N", f"lambda x. filter(x, {w})") for w in ("aa", "bb", "cc"))
    before = (a,)
    after = (a.__class__(a.word, a.category, a.semantics, 3), b)  # a seen twice more, b learned
    now = (a.__class__(a.word, a.category, a.semantics, 5), c)  # another run: a seen 4 more, c learned
    assert [(w.word, w.count) for w in merged(now, before, after)] == [("aa", 7), ("cc", 1), ("bb", 1)]


def test_learn_through_a_symlink_keeps_the_link_and_the_mode(tmp_path: Path) -> None:
    real = tmp_path / "store" / "me.json"
    real.parent.mkdir()
    _learn(real, "pack the dax block in the brown box")
    os.chmod(real, 0o600)
    link = tmp_path / "link.json"
    link.symlink_to(real)
    _learn(link, "pack the wug block in the brown box")
    assert link.is_symlink() and link.readlink() == real
    assert set(_words(real)) == {"dax", "wug"}
    assert real.stat().st_mode & 0o777 == 0o600
    assert sorted(p.name for p in real.parent.iterdir()) == [".me.json.lock", "me.json"]


INJECTED = [
    ("semantics", "lambda x. filter(x, red)\nred := N/N : lambda x. filter(x, blue)", "'\\n'"),
    ("semantics", "lambda x. filter(x, red)\rred := N/N : lambda x. filter(x, blue)", "'\\r'"),
    ("category", "N/N\u2028red := N/N", "'\\u2028'"),
    ("word", "da\x1bx", "'\\x1b'"),
    ("semantics", "lambda x. filter(x, red)\x85", "'\\x85'"),
]


@pytest.mark.parametrize(("field", "value", "shown"), INJECTED)
def test_a_control_character_in_a_learned_field_is_refused(
    tmp_path: Path, field: str, value: str, shown: str
) -> None:
    bad = tmp_path / "bad.json"
    word = {"word": "dax", "category": "N/N", "semantics": "lambda x. filter(x, dax)", "count": 1}
    words = [word, {**word, field: value} | ({} if field == "word" else {"word": "zz"})]
    bad.write_text(json.dumps({"format": "progport-learned-lexicon", "version": 1, "words": words}))
    name = "da\x1bx" if field == "word" else "zz"
    message = f"{bad}: word 2 ({name!r}): {field!r} contains a line break or control character ({shown})"
    check = RUNNER.invoke(APP, ["lexicon", "check", str(bad)])
    assert check.exit_code == 2 and message in check.stdout, check.stdout
    assert "ok:" not in check.stdout
    parse = RUNNER.invoke(APP, ["parse", "--learn", str(bad), "pack the red block in the brown box"])
    assert isinstance(parse.exception, DataError) and message in str(parse.exception)
    assert "\n" not in str(parse.exception)


def test_a_control_character_is_refused_on_write(tmp_path: Path) -> None:
    target = tmp_path / "me.json"
    sneaky = LearnedWord("zz", "N/N", "lambda x. filter(x, red)\nred := N/N : lambda x. filter(x, blue)")
    with pytest.raises(DataError, match=r"word 1 \('zz'\): 'semantics' contains a line break"):
        write_learned(target, [sneaky])
    assert not target.exists() and read_learned(target) == ()
