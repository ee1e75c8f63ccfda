"""The ``transporter`` action backend: a trained Transporter checkpoint behind the ActionBackend interface.

The observation becomes CLIPort's normalised 6-channel input at model resolution, the grounding masks
become the pick/place maps, and the action/relation constants index the model's vocabularies; the
pick is the argmax of fused Q_pick, the place the argmax of fused Q_place over rotations x pixels.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Final

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import BaseModel, ConfigDict, Field

from progport.backends.action.base import ACTION, ActionBackend, ActionRequest, ActionResult
from progport.backends.action.footprint import corner_margin
from progport.backends.action.transporter.fit import FIT_SLACK_PX
from progport.backends.action.transporter.inference import Inference, infer, to_action
from progport.backends.action.transporter.model import TransporterNet
from progport.backends.action.transporter.model_io import load_model
from progport.backends.action.transporter.preprocess import grounding_maps, heightmap_input
from progport.backends.device import resolve_device
from progport.core import workspace
from progport.core.records import PrimitiveName
from progport.errors import ConfigError

DEFAULT_CHECKPOINT = "checkpoints/default.safetensors"  # shipped inside this package, when present
# per grounding on the builtin CLIP stand-in: the model trained on that grounding's own maps, which val
# chose over the default (docs/measurements/2026-12-24-standin.md, section 9)
STANDIN_CHECKPOINTS: Final = MappingProxyType({"maskclip": "checkpoints/maskclip-standin.safetensors"})


def default_checkpoint() -> Path | None:
    """The checkpoint shipped with the package, or None when this install has none."""
    return _shipped(DEFAULT_CHECKPOINT)


def _shipped(name: str) -> Path | None:
    path = Path(str(resources.files(__package__ or __name__).joinpath(name)))
    return path if path.is_file() else None


class TransporterOptions(BaseModel):
    """Options of the transporter action backend."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    checkpoint: Path | None = Field(
        default=None, description="Run folder or checkpoint file; None = the shipped model."
    )
    device: str = Field(
        default="cpu", pattern=r"^(auto|cpu|cuda(:\d+)?)$", description="auto, cpu, cuda or cuda:N."
    )
    subpixel: bool = Field(
        default=True,
        description="Refine the place pose and its yaw around the maximum (False: the argmax pixel and bin).",
    )
    fit_actions: tuple[str, ...] = Field(
        default=("pack",),
        description="Action constants whose place must hold the picked instance's whole footprint inside "
        "the place map, where any place does (() = the model's own argmax).",
    )
    fit_slack: float = Field(
        default=FIT_SLACK_PX,
        ge=0.0,
        le=64.0,
        allow_inf_nan=False,
        description="Model pixels of the footprint that may lie outside the place map in the fit (edge rounding).",
    )


@ACTION.register("transporter")
class TransporterAction(ActionBackend):
    """Pick and place (or push start and end) from a trained model; ``checkpoint`` is a file or run folder."""

    name = "transporter"
    label = "progport transporter"
    Options = TransporterOptions
    conditioning = "constants"  # the model conditioning this backend loads (config.conditioning)

    def __init__(self, options: TransporterOptions | None = None) -> None:
        options = options or TransporterOptions()
        checkpoint, device = options.checkpoint, options.device
        path = Path(checkpoint) if checkpoint is not None else default_checkpoint()
        if path is None:
            raise ConfigError(
                "the transporter action backend needs a checkpoint (--checkpoint RUN or FILE); "
                f"this install ships none at {DEFAULT_CHECKPOINT}"
            )
        self.device = resolve_device(device)
        self.model: TransporterNet
        self.model, self.metadata = load_model(path, self.device)
        self.config = self.model.config
        self.checkpoint: Path = path
        self.subpixel = options.subpixel
        self.fit_actions = options.fit_actions
        self.fit_slack = options.fit_slack
        if self.config.conditioning != self.conditioning:
            owner = action_for(self.config.conditioning)
            raise ConfigError(
                f"{path} holds a {self.config.conditioning}-conditioned model: use --action {owner}, "
                f"not --action {self.name}"
            )

    @classmethod
    def standin_checkpoint(cls, grounding: str) -> Path | None:
        """The shipped model val chose for ``grounding`` on the stand-in (``STANDIN_CHECKPOINTS``)."""
        name = STANDIN_CHECKPOINTS.get(grounding) if cls.conditioning == "constants" else None
        return _shipped(name) if name is not None else None

    @classmethod
    def from_checkpoint(cls, checkpoint: str | Path, device: str = "cpu") -> TransporterAction:
        """The backend of a run folder or checkpoint file."""
        return cls(cls.Options(checkpoint=Path(checkpoint), device=device))

    def act(self, request: ActionRequest) -> ActionResult:
        """Choose the action for one request; score maps are probabilities at heightmap resolution."""
        return self.act_batch([request])[0]

    def act_batch(self, requests: list[ActionRequest]) -> list[ActionResult]:
        """Batched ``act``: one forward pass of each stream for all requests."""
        cfg = self.config
        dev = self.device
        image = heightmap_input(
            np.stack([r.obs.rgb for r in requests]), np.stack([r.obs.height for r in requests]), cfg
        ).to(dev)
        pick_map, place_map = grounding_maps(
            np.stack([r.pick_mask for r in requests]),
            np.stack([r.place_mask for r in requests]),
            [r.action for r in requests],
            cfg,
        )
        pick_map, place_map = pick_map.to(dev), place_map.to(dev)
        action_id = torch.tensor([cfg.action_id(r.action) for r in requests], device=dev)
        relation_id = torch.tensor([cfg.relation_id(r.relation) for r in requests], device=dev)
        text = self.sentence_embeddings(requests)
        margins = [corner_margin(r.pick_mask) if r.action in self.fit_actions else math.nan for r in requests]
        fit_margin = torch.tensor(margins, dtype=torch.float32, device=dev)
        result = infer(
            self.model, image, pick_map, place_map, action_id, relation_id, text, fit_margin, self.fit_slack
        )
        return [self._result(result, i, r) for i, r in enumerate(requests)]

    @property
    def goal_relations(self) -> frozenset[str]:
        """The relation constants the model embeds (the rest would all share the "unknown" embedding)."""
        return frozenset(self.config.relations)

    def sentence_embeddings(self, requests: list[ActionRequest]) -> torch.Tensor | None:
        """The (B, D) sentence embeddings a sentence-conditioned model reads; None for this one."""
        return None

    def primitive(self, request: ActionRequest) -> PrimitiveName:
        """How the chosen poses are executed: push for the push action constants, else pick-and-place."""
        return "push" if request.action in self.config.push_actions else "pick_place"

    def _result(self, result: Inference, index: int, request: ActionRequest) -> ActionResult:
        action = to_action(result, index, self.config, self.primitive(request), self.subpixel)
        full = (workspace.HEIGHT, workspace.WIDTH)
        pick = torch.softmax(result.pick_logits[index].flatten(), 0).reshape(
            1, 1, *result.pick_logits.shape[1:]
        )
        place = torch.softmax(result.place_logits[index].flatten(), 0).reshape(
            1, *result.place_logits.shape[1:]
        )
        pick_full = F.interpolate(pick, size=full, mode="nearest")[0, 0]
        place_full = F.interpolate(place, size=full, mode="nearest")[0]
        return ActionResult(
            action=action,
            pick_scores=pick_full.cpu().numpy().astype(np.float32),
            place_scores=place_full.cpu().numpy().astype(np.float32),
        )


def action_for(conditioning: str) -> str:
    """The registered action backend that loads models of ``conditioning`` (a checkpoint's config)."""
    for name in ACTION.names():
        if getattr(ACTION.get(name), "conditioning", None) == conditioning:
            return name
    raise ConfigError(f"no action backend loads {conditioning}-conditioned models")


def checkpoint_action(path: str | Path) -> str:
    """The action backend that runs the checkpoint (or run folder) ``path``."""
    model, _ = load_model(path)
    return action_for(model.config.conditioning)
