"""The samples of a training run's action, built from its recorded demonstration steps.

``transporter``: every step parsed and grounded with the configured backend (program execution only,
no action module). ``cliport``: the baseline's sentence-conditioned variant of the profile's model,
every step with its instruction's embedding, and per task the centroid its inference picks the
primitive with. ``cliport-clip``: the same with CLIP's sentence embeddings and each step's CLIP
relevance map, recording the CLIP weights' identity and map settings.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from progport.backends.action.transporter.config import TransporterConfig
    from progport.backends.grounding.maskclip.config import MaskCLIPConfig
    from progport.pipeline.config import BackendSection, ParserSection
    from progport.pipeline.training.sample_bank import RecordedStep, Relevance, SampleBank

Samples = tuple["TransporterConfig", "SampleBank", int, dict[str, Any]]


def samples_for(
    action: str,
    base: TransporterConfig,
    steps: Iterable[tuple[str, RecordedStep]],
    *,
    grounding: BackendSection | None,
    parser: ParserSection,
    sampling: str,
    clip: MaskCLIPConfig | None = None,
) -> Samples:
    """The model config, samples, skipped steps and extra checkpoint metadata of ``action``.

    ``steps``: (task, step). ``grounding`` and ``parser`` serve ``transporter``; ``clip`` (the CLIP
    towers, on the run's device) serves ``cliport-clip``; see the module docstring.
    """
    from progport.pipeline.training.sample_bank import build_bank

    if action == "cliport":
        from progport.backends.action.cliport import ENCODER_KEY, cliport_model_config, encoder_identity
        from progport.backends.text.minilm import MiniLMEncoder

        encoder = MiniLMEncoder.load()
        identity = {ENCODER_KEY: encoder_identity()}
        return _sentence_samples(cliport_model_config(base), steps, encoder.encode, None, identity, sampling)
    if action == "cliport-clip":
        from progport.backends.action.cliport import ENCODER_KEY
        from progport.backends.action.cliport_clip import (
            CLIP_CONFIG_KEY,
            ClipTowers,
            cliport_clip_model_config,
        )

        assert clip is not None  # the caller gives a cliport-clip run its towers
        towers = ClipTowers.load(clip)
        extra = {ENCODER_KEY: towers.identity, CLIP_CONFIG_KEY: towers.recorded_config()}
        model_config = cliport_clip_model_config(base, towers.dim)
        return _sentence_samples(model_config, steps, towers.encode, towers.relevance, extra, sampling)
    from progport.backends.grounding.base import create_grounding
    from progport.ccg import Parser, load_lexicon
    from progport.dsl.executor import ProgramExecutor
    from progport.pipeline.rollout.parsing import InstructionCache

    assert grounding is not None  # checked by check_grounding_section
    executor = ProgramExecutor(create_grounding(grounding.name, grounding.options))
    parses = InstructionCache(Parser(load_lexicon(parser.lexicon)))
    bank, skipped = build_bank((step for _, step in steps), base, executor, parses, sampling)
    return base, bank, skipped, {}


def _sentence_samples(
    model_config: TransporterConfig,
    steps: Iterable[tuple[str, RecordedStep]],
    encode: Callable[[list[str]], np.ndarray],
    relevance: Relevance | None,
    extra: dict[str, Any],
    sampling: str,
) -> Samples:
    """A sentence-conditioned baseline's samples (every step) and its per-task primitive prototypes."""
    import numpy as np

    from progport.backends.action.cliport import PROTOTYPES_KEY, primitive_prototypes
    from progport.pipeline.training.sample_bank import build_sentence_bank

    pairs = list(steps)
    tasks, recorded = [task for task, _ in pairs], [step for _, step in pairs]
    unique = sorted({s.obs.instruction for s in recorded})
    embeddings = dict(zip(unique, encode(unique), strict=True))
    bank = build_sentence_bank(recorded, model_config, embeddings, relevance, sampling)
    texts = np.stack([embeddings[s.obs.instruction] for s in recorded])
    prototypes = primitive_prototypes(texts, [s.action.primitive for s in recorded], tasks)
    return model_config, bank, 0, {**extra, PROTOTYPES_KEY: prototypes}
