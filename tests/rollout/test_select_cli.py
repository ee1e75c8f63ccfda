"""``progport select``: candidates scored on val (never test), the choice written and stamped (issue 28)."""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess

from progport.backends.action.transporter.backend import default_checkpoint

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py


def test_select_refuses_test_in_one_line(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "sel"
    done = progport(
        "select", "--tasks", "packing-shapes", "--split", "test", "--out", str(out), cache=tmp_path
    )
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert done.stderr.startswith("error: --split test: selection runs on val only")
    assert not out.exists()
    done = progport(
        "select", "--tasks", "packing-shapes", "--seed", "10001", "--out", str(out), cache=tmp_path
    )
    assert done.returncode == 2 and done.stderr.startswith("error: --seed 10001 is not a val seed")


def test_select_names_a_missing_candidate_before_any_episode(progport: Runner, tmp_path: Path) -> None:
    """A candidate file that is not there is one line, exit 2, before the first candidate plays."""
    out = tmp_path / "sel"
    for flag in ("--checkpoint", "--grounding-checkpoint", "--clip-checkpoint"):
        missing = tmp_path / f"missing{flag}"
        done = progport(
            "select", "--tasks", "packing-shapes", "--checkpoint", str(default_checkpoint()), flag, str(missing),
            "--out", str(out), cache=tmp_path,
        )  # fmt: skip
        assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
        assert done.stderr.startswith(f"error: {flag} {missing}: no such file"), done.stderr
        assert not out.exists()


def test_select_scores_candidates_on_val_and_stamps_the_choice(progport: Runner, tmp_path: Path) -> None:
    shipped = default_checkpoint()
    assert shipped is not None
    a, b = tmp_path / "a.safetensors", tmp_path / "b.safetensors"
    shutil.copyfile(shipped, a)
    shutil.copyfile(shipped, b)
    out = tmp_path / "sel"
    done = progport(
        "select", "--tasks", "packing-shapes", "--checkpoint", str(a), "--checkpoint", str(b),
        "--episodes", "2", "--seed", "101", "--out", str(out), "--stamp", "--json", cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    assert summary["split"] == "val" and summary["seeds"] == {
        "split": "val",
        "first": 101,
        "last": 103,
        "count": 2,
    }
    assert summary["chosen"] == f"checkpoint={a}"  # equal scores: the first listed wins
    record = json.loads((out / "selection.json").read_text())
    assert [c["label"] for c in record["candidates"]] == [f"checkpoint={a}", f"checkpoint={b}"]
    first, second = record["candidates"]
    assert first["scores"] == second["scores"]  # the same weights on the same val episodes
    assert set(first["intervals"]["packing-shapes"]) == {"episodes", "stderr", "ci95", "failed", "failures"}
    assert "**checkpoint=" in (out / "selection.md").read_text()
    info = progport("model", "info", str(out / "model.safetensors"), "--json", cache=tmp_path / "cache")
    assert info.returncode == 0, info.stderr
    provenance = json.loads(info.stdout)
    assert provenance["selected_by"]["split"] == "val" and provenance["selected_by"]["seeds"]["first"] == 101
    assert provenance["selected_by"]["candidates"] == [f"checkpoint={a}", f"checkpoint={b}"]
    assert "trained_on" not in provenance or provenance["trained_on"]["split"] == "train"


def test_select_compares_action_options(progport: Runner, tmp_path: Path) -> None:
    """Decoding options are chosen on val too: each --action-options set is a candidate."""
    out = tmp_path / "sel"
    done = progport(
        "select", "--tasks", "packing-shapes", "--action-options", "fit_slack=0.5", "--action-options",
        "fit_slack=1.5", "--episodes", "1", "--out", str(out), "--json", cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "selection.json").read_text())
    assert [c["describes"] for c in record["candidates"]] == [
        {"action_options": ["fit_slack=0.5"]},
        {"action_options": ["fit_slack=1.5"]},
    ]
    assert record["seeds"] == {"split": "val", "first": 1, "last": 1, "count": 1}
    assert record["chosen"] in ("action_options=fit_slack=0.5", "action_options=fit_slack=1.5")
    refused = progport("select", "--tasks", "packing-shapes", "--action-options", "bogus=1", "--out", str(out),
                       cache=tmp_path / "cache")  # fmt: skip
    assert refused.returncode == 2 and "'bogus' is not a transporter action setting" in refused.stderr


def test_select_compares_clip_weights(progport: Runner, tmp_path: Path) -> None:
    """Stand-in (or user) CLIP weights are chosen on val too: each --clip-checkpoint is a candidate."""
    from progport.backends.grounding.maskclip.builtin import builtin_path

    out = tmp_path / "sel"
    done = progport(
        "select", "--tasks", "put-blocks-in-bowls", "--grounding", "maskclip", "--clip-checkpoint", "builtin",
        "--clip-checkpoint", str(builtin_path()), "--episodes", "1", "--threads", "1", "--out", str(out),
        "--json", cache=tmp_path / "cache",
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    record = json.loads((out / "selection.json").read_text())
    assert [c["describes"] for c in record["candidates"]] == [
        {"clip_checkpoint": "builtin"},
        {"clip_checkpoint": str(builtin_path())},
    ]
    scores = [c["scores"] for c in record["candidates"]]
    assert scores[0] == scores[1]  # the same weights, named two ways: the same episodes
    refused = progport("select", "--tasks", "put-blocks-in-bowls", "--grounding", "gt", "--clip-checkpoint",
                       "builtin", "--out", str(tmp_path / "other"), cache=tmp_path / "cache")  # fmt: skip
    assert refused.returncode == 2 and "--clip-checkpoint" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (tmp_path / "other").exists()


def test_select_resumes_from_its_episode_logs_on_two_workers(progport: Runner, tmp_path: Path) -> None:
    """Each candidate's finished episodes are kept in OUT/candidates/NN/: a rerun plays none again and
    gives the same choice and scores (here on two worker processes)."""
    out = tmp_path / "sel"
    args = ("select", "--tasks", "packing-shapes", "--action-options", "", "--action-options", "subpixel=false",
            "--episodes", "2", "--out", str(out), "--workers", "2", "--json")  # fmt: skip
    first = progport(*args, cache=tmp_path / "cache")
    assert first.returncode == 0, first.stderr
    logs = sorted((out / "candidates").glob("*/episodes-*.jsonl"))
    assert [p.parent.name for p in logs] == ["00", "01"]
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in logs}
    again = progport(*args, cache=tmp_path / "cache")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout.splitlines()[-1]) == json.loads(first.stdout.splitlines()[-1])
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in logs} == before  # nothing played again
