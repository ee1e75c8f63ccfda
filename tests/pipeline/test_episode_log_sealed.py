"""Episode-log fingerprints count a sealed checkpoint by what decides the policy (issue 28): its tensors
and header less provenance, so re-stamping ``trained_on``/``selected_by`` (benchmarks/
stamp_shipped_provenance.py, ``progport select --stamp``) resumes its logs, while another weight or
setting starts them over; logs fingerprinted by the checkpoint's bytes (before) are still taken."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path
from types import ModuleType

import pytest
import torch
from safetensors.torch import save as st_save

from progport.backends.action.transporter.config import TransporterConfig
from progport.backends.action.transporter.model import build_model
from progport.backends.action.transporter.model_io import FORMAT, load_model, save_model
from progport.backends.grounding.learned.checkpoint import FORMAT as GROUNDING_FORMAT
from progport.backends.grounding.learned.checkpoint import SHIPPED as SHIPPED_GROUNDING
from progport.pipeline.config import RunConfig
from progport.pipeline.evaluation.episode_log import EpisodeLog, fingerprint, fingerprints
from progport.pipeline.evaluation.portable import path_content
from progport.pipeline.rollout.episode import EpisodeResult

REPO = Path(__file__).parents[2]
# the tiny network of tests/backends/test_transporter_checkpoint_faults.py
TINY = TransporterConfig(
    height=32, width=16, n_rotations=4, crop_size=8, widths=(8, 16), blocks_per_level=1, embed_dim=4
)
METADATA = {"tasks": ["packing-shapes"], "demos": 2, "trained_on": {"split": "train", "seeds": [0, 2]}}


def _stamp_script() -> ModuleType:
    """benchmarks/stamp_shipped_provenance.py (not a package): its ``restamp`` is what re-stamped the shipped files."""
    spec = importlib.util.spec_from_file_location("stamp_shipped_provenance", REPO / "benchmarks/stamp_shipped_provenance.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(folder: Path) -> Path:
    """A training run folder holding a tiny sealed transporter checkpoint."""
    folder.mkdir(parents=True)
    save_model(folder / "model.safetensors", build_model(TINY, seed=3), METADATA)
    return folder


def _config(run: Path, grounding: Path | None = None) -> RunConfig:
    section = {"name": "oracle"} if grounding is None else {"name": "learned", "options": {"checkpoint": str(grounding)}}
    return RunConfig.build(
        grounding=section, action={"name": "transporter", "options": {"checkpoint": str(run), "device": "cpu"}}
    )


def _mark(run: Path, grounding: Path | None = None) -> str:
    return fingerprint(_config(run, grounding), run / "model.safetensors", "test")


def _result(seed: int) -> EpisodeResult:
    return EpisodeResult("packing-shapes", "test", seed, 1.0, 3, 0, 0, ())


def test_restamping_provenance_leaves_the_fingerprint(tmp_path: Path) -> None:
    run = _run(tmp_path / "run")
    checkpoint = run / "model.safetensors"
    before, old_bytes = _mark(run), checkpoint.read_bytes()
    model, metadata = load_model(checkpoint)  # what `progport select --stamp` does: selected_by only
    save_model(checkpoint, model, {**metadata, "selected_by": {"split": "val", "score": 61.0}})
    assert checkpoint.read_bytes() != old_bytes and _mark(run) == before
    done = _stamp_script().restamp(checkpoint, FORMAT, {"selected_by": {"split": "test", "note": "x"}}, False)
    assert done.startswith(f"{checkpoint}: stamped")  # adds "restamped" (the file's previous SHA-256) too
    assert _mark(run) == before
    assert fingerprint(_config(run), checkpoint, "test", by_bytes=True) != before  # the old mark moved


def test_restamping_the_learned_grounding_leaves_the_fingerprint(tmp_path: Path) -> None:
    run, grounding = _run(tmp_path / "run"), tmp_path / "grounding.safetensors"
    shutil.copyfile(SHIPPED_GROUNDING, grounding)
    before = _mark(run, grounding)
    _stamp_script().restamp(grounding, GROUNDING_FORMAT, {"selected_by": {"split": "val"}}, False)
    assert grounding.read_bytes() != SHIPPED_GROUNDING.read_bytes() and _mark(run, grounding) == before


def test_one_changed_weight_or_setting_changes_the_fingerprint(tmp_path: Path) -> None:
    run = _run(tmp_path / "run")
    checkpoint, before = run / "model.safetensors", _mark(run)
    model, metadata = load_model(checkpoint)
    with torch.no_grad():
        next(iter(model.parameters())).view(-1)[0] += 0.5
    save_model(checkpoint, model, metadata)
    assert _mark(run) != before
    model = build_model(TINY, seed=3)
    save_model(checkpoint, model, {**METADATA, "demos": 3})  # same weights, another recorded setting
    assert _mark(run) != before
    save_model(checkpoint, model, METADATA)
    assert _mark(run) == before


def test_a_plain_file_keeps_its_sha256(tmp_path: Path) -> None:
    clip, tagged = tmp_path / "clip.safetensors", tmp_path / "hub.safetensors"
    clip.write_bytes(st_save({"w": torch.ones(3)}, metadata={"progport.open_clip_config": "{}"}))  # unsealed
    tagged.write_bytes(st_save({"w": torch.ones(3)}, metadata={"format": "pt"}))  # a hub file's format tag
    lexicon = tmp_path / "me.lex"
    lexicon.write_text("lexicon text")
    for path in (clip, tagged, lexicon):
        content = path_content(str(path))
        assert set(content) == {"sha256", "folder"} and content == path_content(str(path), by_bytes=True)


def test_a_log_fingerprinted_by_the_checkpoint_bytes_is_resumed(tmp_path: Path) -> None:
    run = _run(tmp_path / "run")
    config, checkpoint = _config(run), run / "model.safetensors"
    new, legacy = fingerprints(config, checkpoint, "test")
    by_bytes, by_location = legacy
    assert len({new, by_bytes, by_location}) == 3
    assert by_bytes == fingerprint(config, checkpoint, "test", by_bytes=True)
    for n, old in enumerate(legacy):  # written before issue 28, and before paths were portable
        path = tmp_path / f"episodes-oracle-test-{n}.jsonl"
        EpisodeLog(path, old).add(_result(10001))
        resumed = EpisodeLog(path, *fingerprints(config, checkpoint, "test"))
        assert list(resumed.results) == [("packing-shapes", 10001)]
        assert json.loads(path.read_text().splitlines()[0])["fingerprint"] == new  # rewritten to the new mark
        assert list(EpisodeLog(path, new).results) == [("packing-shapes", 10001)]
    other = tmp_path / "episodes-other.jsonl"
    EpisodeLog(other, "another model").add(_result(10001))
    assert EpisodeLog(other, new, legacy).results == {}


@pytest.mark.parametrize("legacy", ["by-bytes", ("by-bytes",), ("by-location", "by-bytes")])
def test_episode_log_takes_one_legacy_mark_or_several(tmp_path: Path, legacy: str | tuple[str, ...]) -> None:
    path = tmp_path / "log.jsonl"
    EpisodeLog(path, "by-bytes").add(_result(10001))
    assert list(EpisodeLog(path, "new", legacy).results) == [("packing-shapes", 10001)]
