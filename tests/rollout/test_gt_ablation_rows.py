"""Table 3 for several trainings in one command: ``progport experiment gt-ablation --grounding a,b`` evaluates
each model with its own grounding and with gt, and the gt rows stay apart, labelled with the grounding their
model was trained with. Planned and reported without training (fast)."""

from __future__ import annotations

from pathlib import Path

from progport.pipeline.experiments.config import ExperimentConfig
from progport.pipeline.experiments.plan import plan
from progport.pipeline.experiments.report import ResultRow, markdown
from progport.pipeline.experiments.tables import TABLES


def _config(tmp_path: Path) -> ExperimentConfig:
    return ExperimentConfig.build(
        table="gt-ablation",
        out=tmp_path,
        tasks=("packing-shapes",),
        settings=("multi",),
        groundings=({"name": "oracle"}, {"name": "learned"}),
        gt={"name": "gt"},
    )


def test_each_training_is_evaluated_with_its_grounding_and_with_gt(tmp_path: Path) -> None:
    cells = plan(_config(tmp_path), TABLES.get("gt-ablation"))
    assert [(c.training.grounding.name, c.grounding_name) for c in cells if c.training.grounding] == [
        ("oracle", "oracle"),
        ("oracle", "gt"),
        ("learned", "learned"),
        ("learned", "gt"),
    ]


def test_the_gt_rows_of_two_trainings_are_two_rows(tmp_path: Path) -> None:
    config = _config(tmp_path)
    spec = TABLES.get("gt-ablation")

    def row(grounding: str, trained_with: str, score: float) -> ResultRow:
        return ResultRow(
            method="progport", setting="multi", demos=100, grounding=grounding, task="packing-shapes",
            score=score, episodes=100, trained_with=trained_with, trained_on=("packing-shapes",),
            profile="cpu-small", iterations=7700, train_seconds=1.0, eval_seconds=1.0, model=trained_with,
            paper=None, paper_supervision=None,
        )  # fmt: skip

    rows = [row("oracle", "oracle", 90.0), row("gt", "oracle", 95.0), row("learned", "learned", 40.0),
            row("gt", "learned", 85.0)]  # fmt: skip
    table = markdown(config, spec, rows, [], "")
    assert "| progport (multi, oracle) | 90.0 | 90.0 |" in table
    assert "| progport (multi, gt, trained with oracle) | 95.0 | 95.0 |" in table
    assert "| progport (multi, learned) | 40.0 | 40.0 |" in table
    assert "| progport (multi, gt, trained with learned) | 85.0 | 85.0 |" in table
