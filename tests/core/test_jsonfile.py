"""Issue 27 (items 8, 12c): the bounded JSON reader refuses deep nesting with one line naming the source,
in option values and in every file read back; the JSON writer never emits NaN or Infinity."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.model_io import load_model, write_tensors
from progport.ccg.user_lexicon import read_learned
from progport.cli import main
from progport.errors import ConfigError, DataError
from progport.io.jsonfile import MAX_DEPTH, dumps, loads, nesting_depth
from progport.pipeline.evaluation.episode_log import EpisodeLog
from progport.pipeline.evaluation.table import load_rows

DEEP = "[" * 50_000 + "]" * 50_000
DEEP_OBJECT = '{"a": ' * 50_000 + "1" + "}" * 50_000


def _strict(text: str) -> object:
    """json.loads that refuses NaN and Infinity, as strict JSON readers (jq, JavaScript) do."""

    def refuse(name: str) -> object:
        raise ValueError(f"{name} is not JSON")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.parametrize("text", [DEEP, DEEP_OBJECT, "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1)])
def test_deep_nesting_is_one_data_error_naming_where(text: str) -> None:
    with pytest.raises(DataError, match=r"^some/file\.json: JSON nested more than 64 levels deep$"):
        loads(text, "some/file.json")
    with pytest.raises(ConfigError, match="--model actions"):
        loads(text, "--model actions", ConfigError)


def test_the_limit_itself_and_brackets_inside_strings_pass() -> None:
    at_limit = "[" * MAX_DEPTH + "]" * MAX_DEPTH
    assert nesting_depth(at_limit) == MAX_DEPTH
    loads(at_limit, "x")
    tricky = json.dumps({"word": "[" * 10_000, "other": "}{" * 10_000, "list": [[1]]})
    assert nesting_depth(tricky) == 3
    assert loads(tricky, "x")["list"] == [[1]]
    assert loads(b'{"a": [1, 2]}', "x") == {"a": [1, 2]}
    with pytest.raises(json.JSONDecodeError):  # invalid JSON keeps its own error (callers word it)
        loads("{", "x")


def test_dumps_writes_null_for_non_finite_numbers() -> None:
    value = {"last_loss": math.nan, "score": math.inf, "rows": [1.5, -math.inf, (2.0, math.nan)], "n": 3}
    text = dumps(value, sort_keys=True)
    assert _strict(text) == {"last_loss": None, "score": None, "rows": [1.5, None, [2.0, None]], "n": 3}
    assert dumps({"a": 1.0}, indent=1) == json.dumps({"a": 1.0}, indent=1)


def test_learned_lexicon_nested_deeply(tmp_path: Path) -> None:
    path = tmp_path / "me.json"
    path.write_text(DEEP)
    with pytest.raises(DataError, match=f"learned lexicon {path}: JSON nested"):
        read_learned(path)


def test_episode_log_and_results_nested_deeply(tmp_path: Path) -> None:
    log = tmp_path / "episodes.jsonl"
    log.write_text(DEEP + "\n")
    with pytest.raises(DataError, match=f"{log}:1: JSON nested"):
        EpisodeLog(log, "mark")
    EpisodeLog(log.with_name("fresh.jsonl"), "mark")
    header = log.with_name("fresh.jsonl").read_text()
    log.write_text(header + DEEP + "\n")
    with pytest.raises(DataError, match=f"{log}:2: JSON nested"):
        EpisodeLog(log, "mark")
    (tmp_path / "results.json").write_text(DEEP)
    with pytest.raises(DataError, match=r"results\.json: JSON nested"):
        load_rows(tmp_path)


def test_checkpoint_header_nested_deeply(tmp_path: Path) -> None:
    config = TransporterConfig(
        height=32, width=16, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
    )
    path = tmp_path / "model.safetensors"
    state = build_model(config).state_dict()
    write_tensors(path, state, "model", {"config": config.model_dump(mode="json"), "metadata": {}})
    load_model(path)  # the real file loads
    nested: object = 1
    for _ in range(200):
        nested = [nested]
    write_tensors(path, state, "model", {"config": config.model_dump(mode="json"), "metadata": nested})
    with pytest.raises(DataError, match="header entry 'metadata': JSON nested more than 64"):
        load_model(path)


def _cli_refuses(
    capsys: pytest.CaptureFixture[str], args: list[str], needle: str, lines_before: int = 0
) -> None:
    """``progport ARGS`` exits 2 with one ``error:`` line (after ``lines_before`` progress lines)."""
    with pytest.raises(SystemExit) as ended:
        main(args)
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if line.strip()]
    assert ended.value.code == 2 and "Traceback" not in err, err
    assert len(lines) == 1 + lines_before and lines[-1].startswith("error: ") and needle in lines[-1], err


def test_run_folder_files_nested_deeply_through_the_cli(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("PROGPORT_CACHE", str(tmp_path / "cache"))
    run = tmp_path / "run"
    run.mkdir()
    (run / "checkpoint.safetensors").write_bytes(b"")
    (run / "train-config.json").write_text(DEEP)
    train = ["train", "--tasks", "packing-shapes", "--demos", "1", "--out", str(run), "--resume"]
    _cli_refuses(capsys, train, "train-config.json: JSON nested more than 64")
    grounding = tmp_path / "grounding"
    grounding.mkdir()
    (grounding / "training-state.safetensors").write_bytes(b"")
    (grounding / "grounding-config.json").write_text(DEEP)
    args = ["grounding", "train", "--tasks", "packing-shapes", "--out", str(grounding), "--resume"]
    _cli_refuses(capsys, args, "grounding-config.json: JSON nested more than 64")
    experiment = tmp_path / "experiment"
    experiment.mkdir()
    (experiment / "experiment.json").write_text(DEEP)
    args = ["experiment", "zero-shot", "--out", str(experiment)]
    _cli_refuses(capsys, args, "experiment.json: not a progport")
    demos = tmp_path / "demos" / "packing-shapes-train"
    demos.mkdir(parents=True)
    (demos / "progress.json").write_text(DEEP)
    args = ["demos", "packing-shapes", "--n", "1", "--out", str(tmp_path / "demos")]
    _cli_refuses(capsys, args, "progress.json: progress file: JSON nested", lines_before=1)  # the bar


def test_the_demos_summary_line_is_strict_json() -> None:
    from progport.tasks.demos import DemoSummary

    line = DemoSummary("packing-shapes", "train", 0, 0, math.nan, math.inf).as_json()
    parsed = _strict(line)
    assert isinstance(parsed, dict)
    assert parsed["mean_reward"] is None and parsed["seconds_per_episode"] is None
