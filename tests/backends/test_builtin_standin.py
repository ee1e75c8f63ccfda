"""The shipped stand-in CLIP: checked against its record, small, self-describing, and it grounds."""

from __future__ import annotations

import numpy as np

from progport.backends.grounding.maskclip.builtin import builtin_path, builtin_record
from progport.backends.grounding.maskclip.checkpoint import read_architecture
from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.backends.grounding.maskclip.grounder import MaskCLIPGrounder
from progport.core.vocabulary import COLORS

MAX_BYTES = 30 * 2**20  # issue 31: the shipped model is at most about 30 MB


def test_the_shipped_stand_in_matches_its_record_and_is_small() -> None:
    path = builtin_path()  # checks the SHA-256
    record = builtin_record()
    assert path.stat().st_size == record["bytes"] <= MAX_BYTES
    architecture = read_architecture(path)
    assert architecture is not None and architecture["vision_cfg"]["patch_size"] == 8
    assert record["selected_by"].startswith("val")


def test_the_builtin_stand_in_points_colour_words_at_their_objects() -> None:
    """On a val scene (unseen colours), MaskCLIP's map of each colour peaks on an object of that colour."""
    from progport.backends.grounding.learned.samples import concept_masks
    from progport.tasks.env import TabletopEnv

    env = TabletopEnv("put-blocks-in-bowls", split="val")
    try:
        step = env.begin(seed=1)
    finally:
        env.close()
    grounder = MaskCLIPGrounder.from_config(MaskCLIPConfig(checkpoint="builtin"))
    truths = {word: mask for word, mask in concept_masks(step.privileged).items() if word in COLORS}
    assert len(truths) >= 3
    hits = [bool(mask.flat[int(np.argmax(grounder.ground(step.observation.rgb, word)))]) for word, mask in truths.items()]
    assert sum(hits) >= len(hits) - 1, dict(zip(truths, hits, strict=True))
