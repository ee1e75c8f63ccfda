"""Episode logs (issue 27, item 15): records read back are range-checked, and the fingerprint names
no location, so a copied output folder resumes (and a log fingerprinted the old way still does)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from progport.errors import DataError
from progport.pipeline.config import RunConfig
from progport.pipeline.evaluation.episode_log import EpisodeLog, fingerprint, fingerprints
from progport.pipeline.rollout.episode import EpisodeResult


def _result(seed: int, reward: float = 0.5) -> EpisodeResult:
    return EpisodeResult("packing-shapes", "test", seed, reward, 3, 0, 1, ())


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("reward", 1e308, r"reward 1e\+308 is outside \[0, 1\]"),  # gave "score": Infinity
        ("reward", -0.5, r"reward -0.5 is outside \[0, 1\]"),
        ("reward", 1.5, r"reward 1.5 is outside \[0, 1\]"),
        ("reward", "0.5", r"reward '0.5' is not a number"),
        ("reward", True, r"reward True is not a number"),
        ("steps", -3, r"steps -3 is not a count"),
        ("seed", 1.5, r"seed 1.5 is not a count"),
        ("parse_failures", False, r"parse_failures False is not a count"),
        ("task", None, r"task None is not a string"),
        ("errors", "boom", r"errors is not a list of strings"),
    ],
)
def test_a_record_out_of_range_is_one_error_naming_file_and_line(
    tmp_path: Path, field: str, value: object, message: str
) -> None:
    path = tmp_path / "episodes-gt-test.jsonl"
    log = EpisodeLog(path, "f1")
    log.add(_result(10001))
    log.add(_result(10003))
    lines = path.read_text().splitlines()
    record = json.loads(lines[2])
    record[field] = value
    path.write_text("\n".join([*lines[:2], json.dumps(record)]) + "\n")
    with pytest.raises(DataError, match=rf"episodes-gt-test\.jsonl:3: malformed episode record \({message}"):
        EpisodeLog(path, "f1")


def test_rewards_at_the_ends_of_the_range_and_rounding_are_kept(tmp_path: Path) -> None:
    path = tmp_path / "log.jsonl"
    log = EpisodeLog(path, "f1")
    for seed, reward in ((1, 0.0), (3, 1.0), (5, sum([0.1] * 10))):  # 0.9999999999999999
        log.add(_result(seed, reward))
    assert [r.reward for r in EpisodeLog(path, "f1").results.values()] == [0.0, 1.0, sum([0.1] * 10)]


def _config(run: Path, lexicon: Path) -> RunConfig:
    """What ``experiment`` evaluates a model with: its run folder as the transporter's checkpoint."""
    return RunConfig.build(
        parser={"lexicon": str(lexicon)},
        grounding={"name": "learned", "options": {"checkpoint": str(run / "grounding.safetensors")}},
        action={"name": "transporter", "options": {"checkpoint": str(run), "device": "cpu"}},
        episodes={"count": 3},
    )


def _out(folder: Path) -> tuple[Path, Path]:
    run = folder / "runs" / "transporter-1"
    run.mkdir(parents=True)
    (run / "model.safetensors").write_bytes(b"weights")
    (run / "grounding.safetensors").write_bytes(b"grounding weights")
    (folder / "me.lex").write_text("lexicon text")
    return run, folder / "me.lex"


def test_a_copied_out_folder_has_the_same_fingerprint(tmp_path: Path) -> None:
    # the absolute checkpoint path was in the fingerprint: a copy replayed every evaluation
    run, lexicon = _out(tmp_path / "out")
    shutil.copytree(tmp_path / "out", tmp_path / "copy")
    copied = tmp_path / "copy" / "runs" / "transporter-1"
    mark = fingerprint(_config(run, lexicon), run / "model.safetensors")
    assert fingerprint(_config(copied, tmp_path / "copy" / "me.lex"), copied / "model.safetensors") == mark
    old = fingerprint(_config(run, lexicon), run / "model.safetensors", portable=False)  # by location
    assert fingerprint(_config(copied, tmp_path / "copy" / "me.lex"), copied / "model.safetensors", portable=False) != old
    # what the paths hold still counts: other weights, lexicon or grounding give another mark
    for changed in (copied / "model.safetensors", tmp_path / "copy" / "me.lex", copied / "grounding.safetensors"):
        before = changed.read_bytes()
        changed.write_bytes(before + b"!")
        other = fingerprint(_config(copied, tmp_path / "copy" / "me.lex"), copied / "model.safetensors")
        assert other != mark, changed
        changed.write_bytes(before)


def test_a_copied_log_resumes_and_an_old_log_is_taken_and_rewritten(tmp_path: Path) -> None:
    run, lexicon = _out(tmp_path / "out")
    config = _config(run, lexicon)
    log_path = tmp_path / "out" / "evals" / "transporter-1" / "episodes-learned-test.jsonl"
    log_path.parent.mkdir(parents=True)
    new, (_, old) = fingerprints(config, run / "model.safetensors")  # (by bytes, by location)
    assert new != old
    EpisodeLog(log_path, old).add(_result(10001))  # a log written before the fingerprint was portable
    resumed = EpisodeLog(log_path, new, old)
    assert list(resumed.results) == [("packing-shapes", 10001)]
    assert json.loads(log_path.read_text().splitlines()[0])["fingerprint"] == new
    shutil.copytree(tmp_path / "out", tmp_path / "copy")
    copied = tmp_path / "copy" / "runs" / "transporter-1"
    again = EpisodeLog(
        tmp_path / "copy" / "evals" / "transporter-1" / "episodes-learned-test.jsonl",
        *fingerprints(_config(copied, tmp_path / "copy" / "me.lex"), copied / "model.safetensors"),
    )
    assert list(again.results) == [("packing-shapes", 10001)]
    assert EpisodeLog(log_path, "another model").results == {}
