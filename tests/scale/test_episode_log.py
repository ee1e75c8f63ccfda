"""The evaluation episode log: what a killed ``eval`` resumes from."""

from __future__ import annotations

from pathlib import Path

import pytest

from progport.errors import DataError
from progport.pipeline.evaluation.episode_log import EpisodeLog
from progport.pipeline.rollout.episode import EpisodeResult


def _result(seed: int, reward: float = 0.5) -> EpisodeResult:
    return EpisodeResult("packing-shapes", "test", seed, reward, 3, 0, 1, (f"step 2: seed {seed}",))


def test_recorded_episodes_come_back_exactly(tmp_path: Path) -> None:
    path = tmp_path / "episodes-gt-test.jsonl"
    log = EpisodeLog(path, "f1")
    log.add(_result(10001, 1 / 3))
    log.add(_result(10003))
    again = EpisodeLog(path, "f1")
    assert again.get("packing-shapes", 10001) == _result(10001, 1 / 3)  # the float survives bit for bit
    assert again.get("packing-shapes", 10005) is None and again.get("align-rope", 10001) is None


def test_a_torn_last_line_is_dropped_for_good(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    log = EpisodeLog(path, "f1")
    log.add(_result(10001))
    with open(path, "ab") as handle:
        handle.write(b'{"task": "packing-shapes", "se')  # a crash in the middle of an append
    resumed = EpisodeLog(path, "f1")
    assert list(resumed.results) == [("packing-shapes", 10001)]
    resumed.add(_result(10003))
    assert sorted(EpisodeLog(path, "f1").results) == [("packing-shapes", 10001), ("packing-shapes", 10003)]


def test_another_model_starts_over_and_damage_is_one_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    EpisodeLog(path, "f1").add(_result(10001))
    assert EpisodeLog(path, "f2").results == {}  # another checkpoint or configuration
    assert EpisodeLog(path, "f1").results == {}  # the file was started over for f2
    log = EpisodeLog(path, "f1")
    log.add(_result(10001))
    log.add(_result(10003))
    lines = path.read_text().splitlines()
    path.write_text("\n".join([lines[0], '{"task": 1}', lines[2]]) + "\n")
    with pytest.raises(DataError, match=r"log.jsonl:2: malformed episode record"):
        EpisodeLog(path, "f1")
