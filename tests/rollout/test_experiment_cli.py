"""``progport experiment``: a tiny configuration of every table through the real CLI, resumption, errors."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from subprocess import CompletedProcess
from typing import Any

import pytest

from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV

Runner = Callable[..., CompletedProcess[str]]  # the `progport` fixture of conftest.py
TINY = ["--demos", "2", "--iters", "2", "--batch", "2", "--episodes", "2", "--settings", "single", "--json"]
ROW_KEYS = {"method", "setting", "demos", "grounding", "task", "score", "episodes", "trained_with"}


def _summary(done: CompletedProcess[str], episodes: int = 2) -> dict:  # type: ignore[type-arg]
    assert done.returncode == 0, done.stderr
    summary: dict = json.loads(done.stdout.strip().splitlines()[-1])  # type: ignore[type-arg]
    assert set(summary) == {"table", "out", "rows", "trained", "reused"}
    assert all(set(row) == ROW_KEYS for row in summary["rows"])
    assert all(0.0 <= row["score"] <= 100.0 and row["episodes"] == episodes for row in summary["rows"])
    return summary


def _files(out: Path) -> dict:  # type: ignore[type-arg]
    assert (out / "results.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "results.md").read_text().startswith("# Table ")
    results: dict = json.loads((out / "results.json").read_text())  # type: ignore[type-arg]
    return results


@pytest.mark.slow
def test_zero_shot_tiny_then_resumed(progport: Runner, tmp_path: Path) -> None:
    out, cache = tmp_path / "zs", tmp_path / "cache"
    args = ["experiment", "zero-shot", "--out", str(out), "--tasks", "packing-shapes", *TINY]
    first = _summary(progport(*args, cache=cache))
    assert first["trained"] == 2 and first["reused"] == 0
    assert {(r["method"], r["grounding"]) for r in first["rows"]} == {
        ("progport", "oracle"),
        ("cliport", "none"),
    }
    results = _files(out)
    assert {u["grounding"]: u["reason"] for u in results["unavailable"]} == {
        "maskclip": "needs CLIP weights (--clip-checkpoint)",
        "clip": "needs CLIP weights (--clip-checkpoint)",
    }
    row = results["rows"][0]
    assert row["profile"] == "cpu-small" and row["iterations"] == 2 and row["train_seconds"] > 0
    assert row["split"] == "test" and row["first_seed"] == 10001 and row["episodes"] == 2  # issue 28
    assert row["ci95"][0] <= row["score"] <= row["ci95"][1] and "failed" in row and "stderr" in row
    assert "(seeds 10001-10003, 2 apart; ± half its 95% interval" in (out / "results.md").read_text()

    again = _summary(progport(*args, cache=cache))
    assert again["trained"] == 0 and again["reused"] == 2 and again["rows"] == first["rows"]
    # More episodes: the models are reused and only the new episodes are played.
    log = out / "evals" / Path(row["model"]).name / "episodes-oracle-test.jsonl"
    played = log.read_text().splitlines()
    assert len(played) == 1 + 2
    longer = [*args[:-4], "3", *args[-3:]]  # TINY ends with --episodes 2 --settings single --json
    assert longer[-5:-3] == ["--episodes", "3"]
    more = _summary(progport(*longer, cache=cache), episodes=3)
    assert more["trained"] == 0 and more["reused"] == 2
    assert log.read_text().splitlines()[:3] == played and len(log.read_text().splitlines()) == 1 + 3

    other = progport("experiment", "compositional", "--out", str(out), *TINY, cache=cache)
    assert other.returncode == 2 and "holds the zero-shot experiment" in other.stderr


def test_eval_seed_must_belong_to_the_split(progport: Runner, tmp_path: Path) -> None:
    """--eval-seed (the first evaluation seed; --seed is the training seed) is checked before any work."""
    out = tmp_path / "zs"
    args = ["experiment", "zero-shot", "--out", str(out), "--tasks", "packing-shapes", *TINY]
    done = progport(*args, "--split", "val", "--eval-seed", "10001", cache=tmp_path / "cache")
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert done.stderr.startswith("error: --eval-seed 10001 is not a val seed")
    assert not (out / "demos").exists()


def test_clip_weights_from_the_environment_are_checked_before_any_work(
    progport: Runner, tmp_path: Path
) -> None:
    """$PROGPORT_CLIP_CHECKPOINT counts as --clip-checkpoint (its models keyed by its file), so a missing
    file is named at once; an experiment that reads no CLIP does not look at it."""
    out, missing = tmp_path / "zs", str(tmp_path / "no-such.safetensors")
    args = ["experiment", "zero-shot", "--out", str(out), "--tasks", "packing-shapes", *TINY]
    done = progport(
        *args, "--grounding", "maskclip", cache=tmp_path / "cache", environ={CHECKPOINT_ENV: missing}
    )
    assert done.returncode == 2 and done.stderr == f"error: ${CHECKPOINT_ENV} {missing}: no such file\n"
    assert not out.exists()


@pytest.mark.slow
def test_clip_weights_add_the_cliport_clip_rows(progport: Runner, tmp_path: Path) -> None:
    from progport.backends.grounding.maskclip.checkpoint import save_clip_checkpoint
    from progport.testing.tiny_clip import tiny_architecture, tiny_clip

    clip, out = tmp_path / "tiny.safetensors", tmp_path / "zs"
    save_clip_checkpoint(tiny_clip("vit", seed=0), clip, tiny_architecture("vit"))
    args = ["experiment", "zero-shot", "--out", str(out), "--tasks", "packing-shapes", "--methods", "cliport"]
    summary = _summary(progport(*args, "--clip-checkpoint", str(clip), *TINY, cache=tmp_path / "cache"))
    assert summary["trained"] == 2
    assert [(r["method"], r["grounding"]) for r in summary["rows"]] == [
        ("cliport", "none"),
        ("cliport-clip", "none"),
    ]
    results = _files(out)
    assert results["unavailable"] == []  # the CLIP rows are measured, not listed
    assert {r["paper_supervision"] for r in results["rows"]} <= {"clip", None}
    clip_row = results["rows"][1]
    assert Path(clip_row["model"]).name.startswith("cliport-clip-none-single-2d-")
    table = (out / "results.md").read_text()
    assert "| cliport-minilm (single) |" in table and "| cliport-clip (single) |" in table


def test_clip_weights_plan_cliport_clip_models_beside_the_paper(tmp_path: Path) -> None:
    from progport.pipeline.experiments.config import ExperimentConfig
    from progport.pipeline.experiments.paper import paper_numbers
    from progport.pipeline.experiments.plan import paper_method, plan, unavailable
    from progport.pipeline.experiments.runner import eval_config
    from progport.pipeline.experiments.tables import TABLES

    spec, weights = TABLES.get("zero-shot"), tmp_path / "clip.safetensors"
    common = {"table": "zero-shot", "out": tmp_path, "tasks": ("packing-shapes",), "groundings": ()}
    without = ExperimentConfig.build(**common, methods=("cliport",))
    with_clip = ExperimentConfig.build(
        **common, methods=("cliport",), clip_weights=True, clip_checkpoint=weights
    )
    assert {c.training.method for c in plan(without, spec)} == {"cliport"}
    gaps = unavailable(without, spec)
    assert [(u.method, u.grounding, u.reason) for u in gaps] == [
        ("cliport", "clip", "needs CLIP weights (--clip-checkpoint)")
    ] * 2
    cells = plan(with_clip, spec)
    methods = [(c.training.method, c.training.setting) for c in cells]
    assert methods == [(m, s) for m in ("cliport", "cliport-clip") for s in ("single", "multi")]
    assert unavailable(with_clip, spec) == []
    minilm, clip = cells[0].training, cells[2].training
    assert minilm.folder(with_clip) == plan(without, spec)[0].training.folder(without)  # same model as before
    assert clip.run_config(with_clip, tmp_path).clip == {"checkpoint": str(weights)}
    assert clip.folder(with_clip).name.startswith("cliport-clip-none-single-100d-")
    evaluated = eval_config(clip, None, clip.folder(with_clip), with_clip)
    assert evaluated.action.name == "cliport-clip" and evaluated.grounding is None
    assert evaluated.action.options["clip_checkpoint"] == str(weights)
    paper = paper_numbers().lookup(
        "zero-shot", paper_method("cliport-clip"), "single", "clip", 100, "packing-shapes"
    )
    assert paper is not None


@pytest.mark.slow
def test_compositional_tiny_trains_on_the_building_blocks(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "comp"
    done = progport(
        "experiment", "compositional", "--out", str(out), "--tasks", "packing-location-box", *TINY,
        cache=tmp_path / "cache",
    )  # fmt: skip
    summary = _summary(done)
    assert summary["trained"] == 2 and {r["task"] for r in summary["rows"]} == {"packing-location-box"}
    trained_on = {tuple(r["trained_on"]) for r in _files(out)["rows"]}
    assert trained_on == {("assembling-kits", "packing-shapes")}


@pytest.mark.slow
def test_gt_ablation_tiny_evaluates_one_model_twice(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "gt"
    done = progport(
        "experiment",
        "gt-ablation",
        "--out",
        str(out),
        "--tasks",
        "packing-shapes",
        *TINY,
        cache=tmp_path / "c",
    )
    summary = _summary(done)
    assert summary["trained"] == 1
    assert [(r["grounding"], r["method"]) for r in summary["rows"]] == [
        ("oracle", "progport"),
        ("gt", "progport"),
    ]
    rows = _files(out)["rows"]
    assert {r["model"] for r in rows} == {rows[0]["model"]} and rows[1][
        "paper"
    ] is None  # 2 demos: no paper cell
    assert {r["trained_with"] for r in rows} == {"oracle"}


@pytest.mark.slow
def test_tables_sharing_models_and_evals_play_each_episode_once(progport: Runner, tmp_path: Path) -> None:
    """Table 3 after Table 1 on shared --data/--models/--evals: the same model, grounding and seeds are not
    trained or played again; only the gt episodes are new."""
    shared = [f"--{name}={tmp_path / name}" for name in ("data", "models", "evals")]
    common = ["--tasks", "packing-shapes", "--methods", "progport", *shared, *TINY]
    first = _summary(progport("experiment", "zero-shot", "--out", str(tmp_path / "t1"), *common,
                              cache=tmp_path / "c"))  # fmt: skip
    (model,) = {Path(r["model"]).name for r in _files(tmp_path / "t1")["rows"]}
    log = tmp_path / "evals" / model / "episodes-oracle-test.jsonl"
    played = log.read_text()
    assert len(played.splitlines()) == 1 + 2 and not (tmp_path / "t1" / "evals").exists()
    then = _summary(progport("experiment", "gt-ablation", "--out", str(tmp_path / "t3"), *common,
                             cache=tmp_path / "c"))  # fmt: skip
    assert then["trained"] == 0 and then["reused"] == 1
    assert [r["grounding"] for r in then["rows"]] == ["oracle", "gt"]
    assert then["rows"][0] == first["rows"][0]
    assert log.read_text() == played  # not one episode again
    assert len((tmp_path / "evals" / model / "episodes-gt-test.jsonl").read_text().splitlines()) == 1 + 2


@pytest.mark.slow
def test_prepositions_tiny(progport: Runner, tmp_path: Path) -> None:
    out = tmp_path / "prep"
    done = progport(
        "experiment", "prepositions", "--out", str(out), "--tasks", "packing-prepositions", "--methods", "progport",
        *TINY, cache=tmp_path / "c",
    )  # fmt: skip
    summary = _summary(done)
    assert summary["trained"] == 1 and len(summary["rows"]) == 1
    assert _files(out)["rows"][0]["paper"] == 45.0  # Table 6 states no demo count: shown beside every one


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["experiment", "table-9", "--out", "O"], "unknown experiment table 'table-9'"),
        (["experiment", "zero-shot", "--out", "O", "--tasks", "pushing-shapes"], "not in table zero-shot"),
        (["experiment", "gt-ablation", "--out", "O", "--methods", "cliport"], "compares only progport"),
        (["experiment", "gt-ablation", "--out", "O", "--grounding", "gt"], "must not be gt"),
        (["experiment", "gt-ablation", "--out", "O", "--grounding", "oracle,gt"], "must not be gt"),
        (["experiment", "zero-shot", "--out", "O", "--settings", "single,dual"], "settings"),
        (["experiment", "zero-shot", "--out", "O", "--demos", "100,many"], "--demos"),
        (["experiment", "zero-shot", "--out", "O", "--grounding", "oracel"], "did you mean 'oracle'"),
        (
            ["experiment", "zero-shot", "--out", "O", "--sampling", "random"],
            "option 'sampling': Input should be 'per-task', 'sqrt' or 'pooled'",
        ),
        (
            ["experiment", "zero-shot", "--out", "O", "--iters", "5", "--cooldown", "9"],
            "--cooldown 9 is longer than the run's 5 iterations (--iters)",
        ),
        (
            ["experiment", "zero-shot", "--out", "O", "--model", "place_gat=object"],
            "'place_gat' is not a model setting",
        ),
        (["experiment", "zero-shot", "--out", "O", "--model", "place_gate=sideways"], "place_gate"),
        (
            [
                "experiment",
                "zero-shot",
                "--out",
                "O",
                "--grounding",
                "maskclip",
                "--clip-checkpoint",
                "/no/clip.pt",
            ],
            "--clip-checkpoint /no/clip.pt: no such file",
        ),
        (
            [
                "experiment",
                "zero-shot",
                "--out",
                "O",
                "--grounding",
                "learned",
                "--grounding-checkpoint",
                "/no/run",
            ],
            "--grounding-checkpoint /no/run: no such file or run folder",
        ),
    ],
)
def test_bad_options_are_one_line_before_any_work(
    progport: Runner, tmp_path: Path, args: list[str], message: str
) -> None:
    done = progport(*[str(tmp_path / a) if a == "O" else a for a in args], cache=tmp_path / "cache")
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "O").exists()


def _zero_shot(tmp_path: Path, **changes: Any) -> Any:
    """A packing-shapes zero-shot ExperimentConfig with oracle grounding and ``changes``."""
    from progport.pipeline.experiments.config import ExperimentConfig

    return ExperimentConfig.build(
        table="zero-shot",
        out=tmp_path,
        tasks=("packing-shapes",),
        groundings=({"name": "oracle"},),
        **changes,
    )


def test_sampling_reaches_every_training_and_keys_its_model(tmp_path: Path) -> None:
    from progport.pipeline.experiments.plan import plan
    from progport.pipeline.experiments.tables import TABLES

    spec = TABLES.get("zero-shot")
    default, sqrt = _zero_shot(tmp_path), _zero_shot(tmp_path, sampling="sqrt")
    first, other = plan(default, spec)[0].training, plan(sqrt, spec)[0].training
    assert first.run_config(default, tmp_path).sampling == "per-task"
    assert other.run_config(sqrt, tmp_path).sampling == "sqrt"
    assert first.folder(default) != other.folder(sqrt)  # a model trained with other sampling is not reused
    # fields added to the training config since (cooldown, --model overrides) keep earlier folders
    assert first.folder(default).name == "progport-oracle-single-100d-a8b9410b0e"


def test_cooldown_and_model_settings_reach_every_training_and_key_its_model(tmp_path: Path) -> None:
    from progport.pipeline.experiments.plan import plan
    from progport.pipeline.experiments.tables import TABLES

    spec = TABLES.get("zero-shot")
    default = _zero_shot(tmp_path)
    cooled = _zero_shot(tmp_path, cooldown=50)
    paper = _zero_shot(tmp_path, overrides={"place_gate": "suction"})
    configs = (default, cooled, paper)
    trainings = [plan(config, spec) for config in configs]
    assert {cell.training.run_config(cooled, tmp_path).cooldown for cell in trainings[1]} == {50}
    gates = {
        cell.training.run_config(paper, tmp_path).settings()[1].place_gate
        for cell in trainings[2]
        if cell.training.method == "progport"  # a baseline sets its own (the test below)
    }
    assert gates == {"suction"}
    folders = [cells[0].training.folder(config) for cells, config in zip(trainings, configs, strict=True)]
    assert len(set(folders)) == 3  # a model trained with another schedule or setting is not reused
    restated = _zero_shot(tmp_path, overrides={"place_gate": "object"})  # the default, said aloud
    assert plan(restated, spec)[0].training.folder(restated) == folders[0]  # the same model


def test_model_settings_a_baseline_fixes_reach_only_progports_models(tmp_path: Path) -> None:
    from progport.pipeline.experiments.plan import plan
    from progport.pipeline.experiments.tables import TABLES

    config = _zero_shot(tmp_path, overrides={"place_gate": "suction", "crop_size": 48})
    runs = {
        cell.training.method: cell.training.run_config(config, tmp_path)
        for cell in plan(config, TABLES.get("zero-shot"))
    }
    assert runs["progport"].overrides == {"place_gate": "suction", "crop_size": 48}
    assert runs["cliport"].overrides == {"crop_size": 48}  # the baseline sets its own place gate
