"""The public Python API: ``Policy.load(...)`` once, then ``policy.act(rgb, height, instruction)``.

A ``Policy`` keeps the parser, the grounding and the action module loaded, so each decision costs one
forward pass instead of a process start (``progport act`` is built on it). A ``Decision`` carries what
a controller needs to act or to refuse to: the pick and place poses (metres in the workspace frame and
[row, col] pixels of the 320x160 heightmap), the program, every grounded mask, per-concept confidences
and the action module's scores at the chosen pixels. docs/real-robot.md lists the stable surface.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from progport.core import workspace
from progport.core.records import Observation, Privileged
from progport.dsl.executor import NothingMatches
from progport.errors import ConfigError, ProgportError

if TYPE_CHECKING:
    from progport.ccg.results import ParseResult
    from progport.dsl.interpreter import Trace
    from progport.pipeline.config import RunConfig
    from progport.pipeline.rollout import policy as rollout

CALIBRATED_MIN_CONFIDENCE: Mapping[str, float] = MappingProxyType({"learned": 0.5})
"""Per grounding, ``Policy.act``'s and ``progport act``'s default ``min_confidence``, calibrated by
``benchmarks/abstention.py`` (docs/real-robot.md, "Abstention"); 0 (never abstain) for the others,
whose mask peaks were not calibrated."""


def default_min_confidence(grounding: str | None) -> float:
    """The calibrated default threshold of ``grounding`` (0: off where none was calibrated)."""
    return CALIBRATED_MIN_CONFIDENCE.get(grounding or "", 0.0)


@dataclass(frozen=True)
class Pose:
    """A gripper pose: world x, y (metres, workspace frame), yaw (radians) and its heightmap pixel.

    ``pixel`` is (row, col) of the 320x160 heightmap: row along y, column along x (it may fall outside
    the image for a pose outside the workspace).
    """

    x: float
    y: float
    yaw: float
    pixel: tuple[int, int]


@dataclass(frozen=True)
class Confidence:
    """How strongly one concept was grounded: the mask's ``peak`` (0-1), its ``area`` (pixels of its
    support, ``progport.dsl.objects.support``: 0 when nothing matches) and its ``mass`` (sum of the mask)."""

    peak: float
    area: int
    mass: float

    def to_json(self) -> dict[str, float | int]:
        return {"peak": self.peak, "area": self.area, "mass": self.mass}


@dataclass(frozen=True)
class Decision:
    """One chosen action and why.

    ``primitive``: the action (``pick_place`` or ``push``: for a push, ``pick`` is its start and
    ``place`` its end). ``masks``: every grounded object mask of the step, keyed by its program text
    (HxW float32). ``confidence``: per concept word of the program (a word used twice: ``red``,
    ``red@2``). ``pick_score``/``place_score``: the action module's score maps at the chosen pixels
    (None where a map has no finite value there).
    ``novel_words``: words the parse bootstrapped (not in the lexicon). A backend that reads the
    sentence itself (``cliport``) has no program: empty text, masks and confidences.
    """

    instruction: str
    primitive: str
    pick: Pose
    place: Pose
    program_text: str
    masks: Mapping[str, np.ndarray]
    confidence: Mapping[str, Confidence]
    pick_score: float | None
    place_score: float | None
    novel_words: tuple[str, ...]
    step: rollout.Decision = field(repr=False, compare=False)  # the pipeline's record (not stable API)

    def to_json(self) -> dict[str, Any]:
        """The record ``progport act`` prints (docs/real-robot.md, "The act JSON")."""
        return {
            "instruction": self.instruction,
            "ok": True,
            "program_text": self.program_text,
            "novel_words": list(self.novel_words),
            "primitive": self.primitive,
            "pose0": _pose_json(self.pick),
            "pose1": _pose_json(self.place),
            "confidence": {name: c.to_json() for name, c in self.confidence.items()},
            "scores": {"pick": self.pick_score, "place": self.place_score},
        }


class Abstained(ProgportError):
    """``act`` refused to act: grounded concept ``word`` (at program ``step``) peaked at ``peak``, below
    ``min_confidence``. ``decision`` is the action it would have taken (for pictures and logs)."""

    def __init__(self, word: str, step: str, peak: float, min_confidence: float, decision: Decision) -> None:
        super().__init__(
            f"abstained: {word!r} peaks at {peak:.3g}, below --min-confidence {min_confidence:g} (at {step})"
        )
        self.word, self.step, self.peak, self.min_confidence = word, step, peak, min_confidence
        self.decision = decision

    def to_json(self) -> dict[str, Any]:
        """The record ``progport act`` prints when it abstains (exit 3, docs/real-robot.md)."""
        decision = self.decision
        return {
            "instruction": decision.instruction,
            "ok": False,
            "reason": "abstained",
            "abstained": {
                "word": self.word, "step": self.step, "peak": self.peak, "min_confidence": self.min_confidence
            },
            "program_text": decision.program_text,
            "novel_words": list(decision.novel_words),
            "confidence": {name: c.to_json() for name, c in decision.confidence.items()},
        }


def nothing_matches_json(instruction: str, program_text: str, err: NothingMatches) -> dict[str, Any]:
    """The record ``progport act`` prints when nothing in the scene matches a word (exit 3)."""
    return {
        "instruction": instruction,
        "ok": False,
        "reason": "nothing-matches",
        "word": err.word,
        "step": err.step,
        "message": str(err),
        "program_text": program_text,
    }


def checked_min_confidence(value: Any) -> float:
    """``min_confidence`` as a float in [0, 1] (0: never abstain), else one ConfigError."""
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0.0 <= float(value) <= 1.0:
        raise ConfigError(f"min_confidence: expected a number in [0, 1] (a mask peak), got {value!r:.40}")
    return float(value)


@dataclass(frozen=True)
class Policy:
    """A loaded ProgramPort policy (parser + grounding + action module, or a sentence-reading backend)."""

    inner: rollout.Policy = field(repr=False)

    @classmethod
    def load(
        cls,
        grounding: str | None = "learned",
        action: str = "transporter",
        checkpoint: str | Path | None = None,
        grounding_checkpoint: str | Path | None = None,
        device: str = "cpu",
        lexicon: str | Path | None = None,
        **options: Any,
    ) -> Policy:
        """Build the policy once. ``checkpoint``: the action module's run folder or file (None: the
        shipped one); ``grounding_checkpoint``: the grounding's (``learned``, ``maskclip``);
        ``options``: further grounding backend options (as ``--grounding-option``). ``grounding`` None
        only for an action backend that reads the instruction itself. A bad name or option is a
        ConfigError naming it."""
        from progport.pipeline.config import RunConfig

        section = None
        if grounding is not None:
            given = {"checkpoint": grounding_checkpoint, "device": device}
            section = {"name": grounding, "options": {**_declared("grounding", grounding, given), **options}}
        elif options or grounding_checkpoint is not None:
            raise ConfigError(f"grounding options do not apply to action {action!r} without a grounding")
        config = RunConfig.build(
            parser={"lexicon": lexicon},
            grounding=section,
            action={"name": action, "options": _declared("action", action, {"checkpoint": checkpoint, "device": device})},
        )
        config.validate_names()
        return cls.from_config(config)

    @classmethod
    def from_config(cls, config: RunConfig) -> Policy:
        """The policy of a validated ``RunConfig`` (what the CLI builds from its flags)."""
        from progport.pipeline.rollout.build import build_policy

        return cls(build_policy(config))

    @property
    def grounding(self) -> str | None:
        """The grounding backend's name (None for a backend that reads the sentence itself)."""
        from progport.pipeline.rollout.policy import ProgramPolicy

        if isinstance(self.inner, ProgramPolicy):
            return str(self.inner.executor.grounding.name)
        return None

    @property
    def action(self) -> str:
        """The action backend's name (both pipeline policies hold their ``action`` backend)."""
        backend = getattr(self.inner, "action", None)
        return str(getattr(backend, "name", type(self.inner).__name__))

    @property
    def default_min_confidence(self) -> float:
        """The threshold ``act`` uses when given none (``default_min_confidence`` of its grounding)."""
        return default_min_confidence(self.grounding)

    def parse(self, instruction: str) -> ParseResult | None:
        """The parse ``act`` would use (None for a backend that reads the sentence itself)."""
        from progport.pipeline.rollout.policy import ProgramPolicy

        if isinstance(self.inner, ProgramPolicy):
            return self.inner.parses.parse(instruction)
        return None

    def act(
        self,
        rgb: np.ndarray,
        height: np.ndarray,
        instruction: str,
        privileged: Privileged | None = None,
        min_confidence: float | None = None,
    ) -> Decision:
        """The action for a top-down heightmap: ``rgb`` (320, 160, 3) uint8, ``height`` (320, 160)
        metres above the table (finite, within +-10 m), ``instruction`` text. Bad inputs are a
        ConfigError; an instruction without a reading raises ``InstructionNotUnderstood``, a step nothing
        matches ``NothingMatches``, no action fits another ``ExecutionError``, and a grounded
        concept peaking below ``min_confidence`` (0-1; 0: never; None: the grounding's calibrated
        default, ``default_min_confidence``) ``Abstained`` (all ``ProgportError``)."""
        threshold = (
            self.default_min_confidence if min_confidence is None else checked_min_confidence(min_confidence)
        )
        return self.decide(checked_observation(rgb, height, instruction), privileged, threshold)

    def decide(
        self, obs: Observation, privileged: Privileged | None = None, min_confidence: float = 0.0
    ) -> Decision:
        """``act`` on an ``Observation`` already checked (simulated, or read by ``progport act``); it
        abstains only when given a ``min_confidence`` above 0."""
        decision = decision_of(obs.instruction, self.inner.decide(obs, privileged))
        trace = decision.step.trace
        if min_confidence > 0.0 and trace is not None:
            for word, step, conf in concept_steps(trace):
                if conf.peak < min_confidence:
                    raise Abstained(word, step, conf.peak, min_confidence, decision)
        return decision


def checked_observation(rgb: Any, height: Any, instruction: Any) -> Observation:
    """The inputs as an ``Observation``, each checked: one ConfigError saying what is wrong."""
    from progport.ccg.parser import ParserConfig

    shape = (workspace.HEIGHT, workspace.WIDTH)
    if not isinstance(instruction, str) or not instruction.strip():
        raise ConfigError(f"instruction: expected a non-empty str, got {instruction!r:.60}")
    problem = ParserConfig().length_problem(instruction)
    if problem is not None:
        raise ConfigError(f"instruction: {problem}")
    rgb = _array("rgb", rgb, (*shape, 3), "u", "uint8 colours 0-255")
    if rgb.dtype != np.uint8:
        raise ConfigError(f"rgb: expected dtype uint8 (colours 0-255), got {rgb.dtype}")
    height = _array("height", height, shape, "fiu", "real heights in metres")
    heights = height.astype(np.float32)
    if not np.isfinite(heights).all():
        bad = int((~np.isfinite(heights)).sum())
        raise ConfigError(f"height: {bad} values are NaN or infinite (or beyond float32); fill them first")
    extreme = float(np.abs(heights).max())
    if extreme > workspace.MAX_HEIGHT_M:
        raise ConfigError(
            f"height: values must be metres within +-{workspace.MAX_HEIGHT_M:g} m of the table, found {extreme:g} "
            "(millimetres? divide by 1000)"
        )
    return Observation(np.ascontiguousarray(rgb), heights, instruction)


def _array(name: str, value: Any, shape: tuple[int, ...], kinds: str, what: str) -> np.ndarray:
    if not isinstance(value, np.ndarray):
        raise ConfigError(f"{name}: expected a numpy array of shape {shape}, got {type(value).__name__}")
    if value.dtype.kind not in kinds or value.dtype.fields is not None:
        raise ConfigError(f"{name}: expected {what}, got dtype {value.dtype}")
    if value.shape != shape:
        raise ConfigError(
            f"{name}: shape {value.shape}; the heightmap grid is {shape} (rows along y, columns along x, "
            f"{workspace.PIXEL_SIZE * 1000:g} mm pixels)"
        )
    return value


def _declared(kind: str, name: str, given: Mapping[str, Any]) -> dict[str, Any]:
    """The given option values (None dropped) that backend ``name`` declares; ``checkpoint`` given to
    a backend without one is an error, ``device`` is passed where it applies."""
    from progport.backends.action.base import ACTION
    from progport.backends.grounding.base import GROUNDING
    from progport.backends.options import NoOptions

    registry = GROUNDING if kind == "grounding" else ACTION
    fields = getattr(registry.get(name), "Options", NoOptions).model_fields
    chosen = {}
    for key, value in given.items():
        if value is None:
            continue
        if key in fields:
            chosen[key] = str(value) if isinstance(value, Path) else value
        elif key == "checkpoint":
            raise ConfigError(f"{kind} backend {name!r} takes no checkpoint")
    return chosen


def decision_of(instruction: str, step: rollout.Decision) -> Decision:
    """The public record of one pipeline decision."""
    result = step.result
    pick, place = _pose(result.action.pose0), _pose(result.action.pose1)
    trace = step.trace
    return Decision(
        instruction=instruction,
        primitive=result.action.primitive,
        pick=pick,
        place=place,
        program_text=step.program_text,
        masks=grounded_masks(trace) if trace is not None else {},
        confidence=concept_confidences(trace) if trace is not None else {},
        pick_score=_score_at(result.pick_scores, pick.pixel),
        place_score=_score_at(result.place_scores, place.pixel),
        novel_words=tuple(w.word for w in step.parsed.novel_words) if step.parsed else (),
        step=step,
    )


def grounded_masks(trace: Trace) -> dict[str, np.ndarray]:
    """Every object mask of the run but the whole scene, keyed by its program text (first kept)."""
    from progport.dsl.objects import ObjectSet
    from progport.dsl.printer import format_program

    masks: dict[str, np.ndarray] = {}
    for entry in trace:
        if isinstance(entry.value, ObjectSet) and entry.node.op != "scene":
            masks.setdefault(format_program(entry.node), entry.value.mask.astype(np.float32, copy=False))
    return masks


def concept_confidences(trace: Trace) -> dict[str, Confidence]:
    """Each ``filter`` call's concept word -> the confidence of the mask it produced, in program order."""
    return {word: conf for word, _, conf in concept_steps(trace)}


def concept_steps(trace: Trace) -> list[tuple[str, str, Confidence]]:
    """(concept key, the filter call's program text, its confidence) per ``filter`` call, in program order."""
    from progport.dsl.objects import ObjectSet, support
    from progport.dsl.printer import format_program
    from progport.dsl.program import Constant

    found: dict[str, tuple[str, str, Confidence]] = {}
    seen: set[Any] = set()
    for entry in trace:
        if entry.node.op != "filter" or not isinstance(entry.value, ObjectSet) or entry.path in seen:
            continue
        seen.add(entry.path)
        words = [a.name for a in entry.node.args if isinstance(a, Constant)]
        word = words[0] if words else "filter"
        key, n = word, 1
        while key in found:
            n += 1
            key = f"{word}@{n}"
        mask = entry.value.mask
        found[key] = (key, format_program(entry.node), Confidence(
            peak=float(mask.max()) if mask.size else 0.0,
            area=int(support(mask).sum()),
            mass=float(mask.sum(dtype=np.float64)),
        ))
    return list(found.values())


def _pose(pose: Any) -> Pose:
    u, v = workspace.xy_to_pix(pose.x, pose.y)
    return Pose(float(pose.x), float(pose.y), float(pose.yaw), (int(u), int(v)))


def _score_at(scores: np.ndarray, pixel: tuple[int, int]) -> float | None:
    """The score map's value at ``pixel`` (clamped into the map); for per-rotation maps, the best
    rotation's there (the one the module chose)."""
    grid = np.asarray(scores)
    if grid.ndim not in (2, 3) or grid.size == 0:
        return None
    row = min(max(pixel[0], 0), grid.shape[-2] - 1)
    col = min(max(pixel[1], 0), grid.shape[-1] - 1)
    value = float(np.max(grid[..., row, col]))  # one pixel read, not a float64 copy of every rotation
    return value if np.isfinite(value) else None


def _pose_json(pose: Pose) -> dict[str, Any]:
    return {"x": pose.x, "y": pose.y, "yaw": pose.yaw, "pixel": list(pose.pixel)}
