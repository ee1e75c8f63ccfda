"""The cliport baseline through the real CLI: train, run, eval, model info, and its option errors."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

import pytest
from heightmaps import heightmap_files

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


@pytest.mark.slow
def test_train_run_eval_a_cliport_baseline(progport: Runner, tmp_path: Path) -> None:
    run, cache = tmp_path / "run", tmp_path / "cache"
    common = ["--tasks", "packing-shapes", "--demos", "2", "--batch", "2", "--out", str(run)]
    done = progport("train", "--action", "cliport", *common, "--iters", "2", cache=cache)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["action"] == "cliport" and summary["grounding"] is None
    assert summary["samples"] == 2 and summary["skipped_steps"] == 0 and summary["iterations"] == 2

    played = progport(
        "run",
        "packing-shapes",
        "--action",
        "cliport",
        "--checkpoint",
        str(run),
        "--episodes",
        "1",
        "--json",
        cache=cache,
    )
    assert played.returncode == 0, played.stderr
    last = json.loads(played.stdout.strip().splitlines()[-1])
    assert 0.0 <= last["score"] <= 100.0

    evaluated = progport("eval", str(run), "--episodes", "1", "--json", cache=cache)
    assert evaluated.returncode == 0, evaluated.stderr
    result = json.loads(evaluated.stdout.strip().splitlines()[-1])
    assert result["grounding"] == "none" and set(result["scores"]) == {"packing-shapes"}
    assert "cliport-minilm (single)" in (run / "eval" / "results.md").read_text()

    info = progport("model", "info", "--checkpoint", str(run), "--json", cache=cache)
    assert info.returncode == 0 and json.loads(info.stdout)["parameters"] > 0

    obs, _, files = heightmap_files("packing-shapes", 10001, tmp_path)
    acted = progport(
        "act", obs.instruction, *files, "--action", "cliport", "--checkpoint", str(run), cache=cache,
    )  # fmt: skip
    assert acted.returncode == 0, acted.stderr
    chosen = json.loads(acted.stdout)
    assert chosen["ok"] and chosen["program_text"] == "" and chosen["primitive"] == "pick_place"

    wrong = progport(
        "run",
        "packing-shapes",
        "--action",
        "transporter",
        "--grounding",
        "gt",
        "--checkpoint",
        str(run),
        cache=cache,
    )
    assert wrong.returncode == 2 and "use --action cliport" in wrong.stderr
    assert len(wrong.stderr.strip().splitlines()) == 1


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["run", "packing-shapes", "--action", "cliport", "--grounding", "gt"], "--grounding does not apply"),
        (["run", "packing-shapes", "--action", "cliport"], "needs a trained run (--checkpoint RUN)"),
        (
            [
                "train",
                "--action",
                "cliport",
                "--tasks",
                "packing-shapes",
                "--grounding",
                "oracle",
                "--out",
                "R",
            ],
            "--grounding does not apply",
        ),
        (
            [
                "train",
                "--action",
                "cliport",
                "--tasks",
                "packing-shapes",
                "--model",
                "place_gate=object",
                "--out",
                "R",
            ],
            "--model place_gate=object: --action cliport sets",
        ),
    ],
)
def test_cliport_option_errors_are_one_line(
    progport: Runner, tmp_path: Path, args: list[str], message: str
) -> None:
    done = progport(*[str(tmp_path / a) if a == "R" else a for a in args], cache=tmp_path / "cache")
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
