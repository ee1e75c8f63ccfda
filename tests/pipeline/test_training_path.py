"""The training path as one straight line (issue 29 item 3): the config checked where it is built,
the run folder checked in one place, process launch apart from the worker, metrics and curves in
modules of their own."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from progport.backends.action.transporter.config import profile
from progport.backends.action.transporter.metrics import (
    METRIC_FIELDS,
    append_metrics,
    read_metrics,
    write_metrics,
)
from progport.backends.curves import grounding_loss_png, transporter_loss_png
from progport.errors import ConfigError
from progport.pipeline.training.launch import locked_run
from progport.pipeline.training.run import TrainRunConfig

ROOT = Path(__file__).resolve().parents[2]
PNG = b"\x89PNG\r\n\x1a\n"


def _row(iteration: int, loss: float) -> dict[str, float]:
    return {"iteration": float(iteration), "loss": loss, "pick_loss": loss / 2, "place_loss": loss / 2,
            "lr": 2e-4, "elapsed_s": 0.5 * iteration}  # fmt: skip


def _calls(name: str) -> list[str]:
    """``module:function`` of every call of ``name`` in the library."""
    found = []
    for path in sorted((ROOT / "progport").rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for function in ast.walk(tree):
            if not isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef):
                continue
            for node in ast.walk(function):
                callee = node.func if isinstance(node, ast.Call) else None
                if isinstance(callee, ast.Name) and callee.id == name:
                    found.append(f"{path.relative_to(ROOT)}:{function.name}")
    return found


def _imports(path: Path) -> set[str]:
    modules: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module:
            modules.add(node.module)
        elif isinstance(node, ast.Import):
            modules.update(alias.name for alias in node.names)
    return modules


def test_metrics_file_is_written_appended_and_read_back_whole(tmp_path: Path) -> None:
    path = tmp_path / "metrics.csv"
    write_metrics(path, [_row(2, 1.5)])
    append_metrics(path, _row(4, 1.25))
    assert path.read_text().splitlines() == [
        ",".join(METRIC_FIELDS), "2,1.5,0.75,0.75,0.0002,1.0", "4,1.25,0.625,0.625,0.0002,2.0",
    ]  # fmt: skip
    with path.open("a") as handle:
        handle.write("6,1.0,0.5")  # a crash mid-append: the torn line is left out
    assert [row["iteration"] for row in read_metrics(path)] == [2.0, 4.0]


def test_loss_curves_are_drawn_by_the_shared_module_alone() -> None:
    history = [_row(i, 3.0 / i) for i in range(1, 6)]
    assert transporter_loss_png(history)[:8] == PNG and transporter_loss_png(history) == transporter_loss_png(
        history
    )
    assert grounding_loss_png([1.0, 0.5, 0.25])[:8] == PNG
    for trainer in ("backends/action/transporter/trainer.py", "backends/grounding/learned/trainer.py",
                    "backends/grounding/maskclip/pretraining/trainer.py"):  # fmt: skip
        tree = ast.parse((ROOT / "progport" / trainer).read_text(encoding="utf-8"))
        defined = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
        assert not defined & {"loss_curve_png", "read_metrics", "_format_row"}, trainer
        assert "matplotlib.figure" not in _imports(ROOT / "progport" / trainer), trainer
    assert "csv" not in _imports(ROOT / "progport/backends/action/transporter/trainer.py")


def test_the_run_config_refuses_bad_settings_where_it_is_built_with_the_messages_as_before() -> None:
    common = {"tasks": ("packing-shapes",), "out": Path("r"), "grounding": {"name": "gt"}}
    with pytest.raises(ConfigError) as unknown:
        profile("nope")
    with pytest.raises(ConfigError) as refused:
        TrainRunConfig.build(**common, profile="nope")
    assert str(refused.value) == str(unknown.value)
    with pytest.raises(ConfigError) as refused:
        TrainRunConfig.build(**common, iterations=5, cooldown=9)
    assert str(refused.value) == "--cooldown 9 is longer than the run's 5 iterations (--iters)"
    with pytest.raises(ConfigError) as refused:
        TrainRunConfig.build(**common, overrides={"place_gate": "centre"})
    assert str(refused.value).startswith(
        "TransporterConfig: place_gate: Input should be 'suction' or 'object'"
    )
    with pytest.raises(ConfigError, match=r"^training this model at batch 12 needs about"):
        TrainRunConfig.build(**common, profile="paper", batch_size=12)  # the paper profile is near the budget
    with pytest.raises(ConfigError, match="TrainRunConfig configuration: option 'demos'"):
        TrainRunConfig.build(**common, demos=0)  # a field's own bound reads as it did


def test_the_run_folder_is_checked_in_one_place_before_the_lock_and_under_it(tmp_path: Path) -> None:
    assert _calls("check_run_folder") == ["progport/pipeline/training/launch.py:locked_run"] * 2
    run = tmp_path / "run"
    config = TrainRunConfig.build(tasks=("packing-shapes",), out=run, grounding={"name": "gt"}, resume=True)
    with pytest.raises(ConfigError, match="nothing to resume"), locked_run(config, "train"):
        pass
    assert not run.exists()  # refused before the lock makes the folder
    with locked_run(config.model_copy(update={"resume": False}), "train"):
        assert (run / ".progport.lock").is_file()  # held for the block


def test_the_worker_and_the_rank_helpers_call_nothing_back() -> None:
    training = ROOT / "progport/pipeline/training"
    assert not _imports(training / "ddp.py") & {
        "progport.pipeline.training.run",
        "progport.pipeline.training.launch",
    }
    assert "progport.pipeline.training.launch" not in _imports(training / "run.py")
    assert not _imports(training / "samples.py") & {
        "progport.pipeline.training.run",
        "progport.pipeline.training.launch",
    }
    assert _calls("train_run") and all(
        site.split(":")[0].endswith(("launch.py", "experiments/runner.py")) for site in _calls("train_run")
    )
