"""``progport experiment`` rows on the shipped stand-in CLIP (issue 31): ``--grounding maskclip`` without
weights (or ``--clip-checkpoint builtin``) runs the maskclip and cliport-clip rows on the stand-in, names
it in their configurations and labels them "stand-in"; the paper's CLIP rows stay unavailable. Planned
and reported without training (fast); the tiny end-to-end runs are the slow tests beside it."""

from __future__ import annotations

from pathlib import Path

import pytest

from progport.backends.grounding.maskclip.builtin import FILE_NAME, WEIGHTS_DIR
from progport.backends.grounding.maskclip.config import CHECKPOINT_ENV, uses_standin
from progport.errors import ConfigError
from progport.pipeline.experiments.config import ExperimentConfig
from progport.pipeline.experiments.plan import environment_clip, plan, unavailable
from progport.pipeline.experiments.report import STANDIN_NOTE, Cost, ResultRow, markdown
from progport.pipeline.experiments.runner import eval_config
from progport.pipeline.experiments.tables import TABLES

NEEDS = "needs CLIP weights (--clip-checkpoint)"


@pytest.mark.parametrize(
    ("flag", "groundings", "env", "expected"),
    [
        (None, ("maskclip",), {}, True),  # MaskCLIP would fall back to the stand-in: named
        (None, ("oracle", "maskclip"), {CHECKPOINT_ENV: " "}, True),
        (Path("builtin"), ("oracle",), {}, True),
        (Path("BuiltIn"), ("maskclip",), {}, True),
        (None, ("maskclip",), {CHECKPOINT_ENV: "builtin"}, True),
        (None, ("oracle",), {CHECKPOINT_ENV: "builtin"}, True),  # asked for by name: the cliport-clip rows
        (None, ("oracle",), {}, False),  # no CLIP at all: the old rows, unchanged
        (None, ("maskclip",), {CHECKPOINT_ENV: "/weights/ViT-B-16.pt"}, False),  # real weights
        (Path("/weights/ViT-B-16.pt"), ("maskclip",), {}, False),
        (WEIGHTS_DIR / FILE_NAME, ("maskclip",), {}, True),  # the stand-in's own file, by its path
        (None, ("maskclip",), {CHECKPOINT_ENV: str(WEIGHTS_DIR / FILE_NAME)}, True),
    ],
)
def test_which_experiments_run_on_the_standin(
    flag: Path | None, groundings: tuple[str, ...], env: dict[str, str], expected: bool
) -> None:
    assert uses_standin(flag, groundings, env) is expected


def test_clip_weights_from_the_environment(tmp_path: Path) -> None:
    weights = tmp_path / "clip.safetensors"
    weights.write_bytes(b"weights")
    assert environment_clip({}) is None and environment_clip({CHECKPOINT_ENV: "  "}) is None
    assert environment_clip({CHECKPOINT_ENV: f" {weights} "}) == weights
    with pytest.raises(ConfigError, match=f"^\\${CHECKPOINT_ENV} {tmp_path}/none: no such file$"):
        environment_clip({CHECKPOINT_ENV: str(tmp_path / "none")})


def _config(tmp_path: Path, clip: Path | None, standin: bool) -> ExperimentConfig:
    options = {"device": "cpu"} | ({"checkpoint": str(clip)} if clip is not None else {})
    return ExperimentConfig.build(
        table="zero-shot",
        out=tmp_path,
        tasks=("packing-shapes",),
        settings=("single",),
        groundings=({"name": "maskclip", "options": options},),
        clip_weights=clip is not None and not standin,
        clip_standin=standin,
        clip_checkpoint=clip,
    )


def test_standin_rows_are_planned_labelled_and_keyed_apart(tmp_path: Path) -> None:
    spec = TABLES.get("zero-shot")
    standin = _config(tmp_path, Path("builtin"), True)
    cells = plan(standin, spec)
    labels = [(c.training.method, c.method_label(standin), c.on_standin(standin)) for c in cells]
    assert labels == [
        ("progport", "progport (maskclip, stand-in)", True),
        ("cliport", "cliport", False),  # MiniLM: no CLIP in it
        ("cliport-clip", "cliport-clip (stand-in)", True),
    ]
    # the paper's CLIP rows are not filled by the stand-in's
    assert [(u.method, u.grounding, u.reason) for u in unavailable(standin, spec)] == [
        ("progport", "maskclip", NEEDS),
        ("cliport", "clip", NEEDS),
    ]
    progport, _, clip = (c.training for c in cells)
    trained_with = progport.run_config(standin, tmp_path).grounding
    assert trained_with is not None and str(trained_with.options["checkpoint"]) == "builtin"
    assert clip.run_config(standin, tmp_path).clip == {"checkpoint": "builtin"}
    evaluated = eval_config(clip, None, clip.folder(standin), standin)
    assert evaluated.action.options["clip_checkpoint"] == "builtin"
    # real weights train other models (other folders), and their rows are not stand-in rows
    real = _config(tmp_path, tmp_path / "ViT-B-16.pt", False)
    assert [c.on_standin(real) for c in plan(real, spec)] == [False] * 3
    assert unavailable(real, spec) == []
    clip_models = {c.training.folder(standin) for c in cells if c.on_standin(standin)}
    assert len(clip_models) == 2 and clip_models.isdisjoint(
        {c.training.folder(real) for c in plan(real, spec)}
    )


def test_results_name_the_standin_rows(tmp_path: Path) -> None:
    spec = TABLES.get("zero-shot")
    config = _config(tmp_path, Path("builtin"), True)
    cell = plan(config, spec)[0]
    row = ResultRow(
        method=cell.method_label(config), setting="single", demos=100, grounding="maskclip",
        task="packing-shapes", score=50.0, episodes=2, trained_with="maskclip", trained_on=("packing-shapes",),
        profile="cpu-small", iterations=2, train_seconds=1.0, eval_seconds=1.0, model="m", paper=None,
        paper_supervision=None, stand_in=cell.on_standin(config),
    )  # fmt: skip
    table = markdown(config, spec, [row], unavailable(config, spec), "")
    assert "| progport (maskclip, stand-in) (single, maskclip) | 50.0" in table
    assert f"| progport (single, maskclip): {NEEDS} |" in table
    assert f"Note: {STANDIN_NOTE}." in table and "not OpenAI's CLIP" in STANDIN_NOTE
    plain = markdown(config, spec, [ResultRow(**{**row.__dict__, "stand_in": False})], [], "")
    assert STANDIN_NOTE not in plain


def test_results_total_the_cost_counting_each_model_once(tmp_path: Path) -> None:
    config = _config(tmp_path, Path("builtin"), True)
    base = dict(
        setting="multi", demos=100, grounding="maskclip", score=50.0, episodes=100, trained_with="maskclip",
        trained_on=("packing-shapes", "put-blocks-in-bowls"), profile="cpu-small", iterations=7700, paper=None,
        paper_supervision=None,
    )  # fmt: skip
    rows = [
        ResultRow(method="progport", task="packing-shapes", train_seconds=7200.0, eval_seconds=360.0, model="a",
                  train_thread_seconds=14400.0, **base),
        ResultRow(method="progport", task="put-blocks-in-bowls", train_seconds=7200.0, eval_seconds=180.0,
                  model="a", train_thread_seconds=14400.0, **base),
        ResultRow(method="cliport", task="packing-shapes", train_seconds=3600.0, eval_seconds=180.0, model="b",
                  **base),
    ]  # fmt: skip
    assert Cost.of(rows, workers=2) == Cost(models=2, train_hours=3.0, eval_hours=0.2, cpu_hours=5.4)
    table = markdown(config, TABLES.get("zero-shot"), rows, [], "progport experiment zero-shot")
    assert (
        "Total: 2 model(s) trained in 3.00 h, 3 cell(s) evaluated in 0.20 h (1 worker(s)): about 5.20"
        in table
    )
