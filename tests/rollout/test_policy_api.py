"""The public API ``progport.Policy``: the same action as ``progport act`` on the same simulated heightmap
(the perception contract), confidences and scores in the JSON, bad inputs refused with one clear error."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import Runner
from heightmaps import heightmap_files

import progport
from progport.errors import ConfigError, ProgportError
from progport.pipeline.api import checked_observation


@pytest.fixture(scope="module")
def policy() -> progport.Policy:
    """The default policy: learned grounding (shipped model) + shipped transporter, on the CPU."""
    return progport.Policy.load()


@pytest.mark.slow
def _close(a: object, b: object) -> bool:
    """``a == b``, floats compared to 1e-5 relative (1e-6 absolute), everything else exactly."""
    if isinstance(a, float) or isinstance(b, float):
        return isinstance(a, (int, float)) and isinstance(b, (int, float)) and a == pytest.approx(b, rel=1e-5, abs=1e-6)
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_close(a[k], b[k]) for k in a)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(_close(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def test_api_gives_the_same_action_as_act_with_confidences(
    policy: progport.Policy, progport: Runner, tmp_path: Path
) -> None:
    obs, _, files = heightmap_files("put-blocks-in-bowls", 10001, tmp_path)
    decision = policy.act(obs.rgb, obs.height, obs.instruction)
    done = progport("act", obs.instruction, *files, "--grounding", "learned", "--action", "transporter",
                    cache=tmp_path)  # fmt: skip
    assert done.returncode == 0, done.stderr
    record = json.loads(done.stdout)
    # the files round-trip exactly (PNG, .npy), so the CLI's JSON is the API's record: the same keys,
    # pixels and words; scores and poses equal up to float rounding (torch's kernels may sum in another
    # order with another thread count in the other process: about 1e-7 seen)
    assert _close(record, json.loads(json.dumps(decision.to_json())))
    for key in ("instruction", "ok", "program_text", "novel_words", "primitive", "pose0", "pose1"):
        assert key in record  # the keys external scripts read today
    assert record["pose0"]["pixel"] == list(decision.pick.pixel)
    row, col = decision.pick.pixel
    assert 0 <= row < 320 and 0 <= col < 160
    assert decision.program_text.startswith("do(") and decision.masks
    for mask in decision.masks.values():
        assert mask.shape == (320, 160) and mask.dtype == np.float32
    assert set(decision.confidence) >= {"block", "bowl"}
    for conf in decision.confidence.values():
        assert 0.0 <= conf.peak <= 1.0 and 0 <= conf.area <= 320 * 160 and conf.mass >= 0.0
        assert conf.area > 0  # every concept of this instruction is in the scene
    assert decision.pick_score is not None and decision.place_score is not None
    assert set(record["scores"]) == {"pick", "place"}
    parsed = policy.parse(obs.instruction)
    assert parsed is not None and decision.novel_words == tuple(w.word for w in parsed.novel_words)


def test_a_made_up_word_nothing_matches_is_a_progport_error_naming_it(
    policy: progport.Policy, tmp_path: Path
) -> None:
    """A concept nothing matches is an error (``NothingMatches``) naming the word and the step, never a
    traceback-only failure or a silent action (``progport act``: a JSON record, exit 3)."""
    obs, _, _ = heightmap_files("put-blocks-in-bowls", 10001, tmp_path)
    text = obs.instruction.replace(" block", " zorp block", 1)
    assert text != obs.instruction
    parsed = policy.parse(text)
    assert parsed is not None and "zorp" in [w.word for w in parsed.novel_words]
    with pytest.raises(ProgportError, match="nothing in the scene matches 'zorp'"):
        policy.act(obs.rgb, obs.height, text)


@pytest.mark.parametrize(
    ("rgb", "height", "text", "message"),
    [
        (np.zeros((320, 160), np.uint8), np.zeros((320, 160)), "put it", "rgb: shape (320, 160)"),
        (np.zeros((320, 160, 3), np.float32), np.zeros((320, 160)), "put it", "rgb: expected uint8"),
        (np.zeros((320, 160, 3), np.uint8), np.zeros((160, 320)), "put it", "height: shape (160, 320)"),
        (np.zeros((320, 160, 3), np.uint8), np.full((320, 160), np.nan), "put it", "NaN or infinite"),
        (np.zeros((320, 160, 3), np.uint8), np.full((320, 160), 1000.0), "put it", "millimetres?"),
        (np.zeros((320, 160, 3), np.uint8), [[0.0]], "put it", "height: expected a numpy array"),
        (np.zeros((320, 160, 3), np.uint8), np.zeros((320, 160), bool), "put it", "dtype bool"),
        (np.zeros((320, 160, 3), np.uint8), np.zeros((320, 160)), "  ", "non-empty str"),
        (np.zeros((320, 160, 3), np.uint8), np.zeros((320, 160)), "word " * 5000, "instruction:"),
    ],
)
def test_bad_inputs_are_one_clear_config_error(rgb: object, height: object, text: str, message: str) -> None:
    with pytest.raises(ConfigError) as err:
        checked_observation(rgb, height, text)
    assert message in str(err.value) and "\n" not in str(err.value)


def test_load_refuses_a_bad_name_or_option_clearly() -> None:
    with pytest.raises(ConfigError, match="heuristc"):
        progport.Policy.load(grounding="learned", action="heuristc")
    with pytest.raises(ConfigError, match="no checkpoint"):
        progport.Policy.load(grounding="gt", action="heuristic", grounding_checkpoint="x.pt")


def test_import_progport_loads_no_torch_until_policy_is_used() -> None:
    probe = (
        "import sys, progport; heavy = 'torch' in sys.modules or 'progport.pipeline' in sys.modules; "
        "progport.Policy; print(heavy, 'progport.pipeline.api' in sys.modules)"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120, check=True)
    assert done.stdout.split() == ["False", "True"]
