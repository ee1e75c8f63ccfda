"""LearnedGrounder: observation + concept word -> soft mask, with per-image feature and per-word caches."""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from progport.backends.device import resolve_device
from progport.backends.grounding.learned import checkpoint
from progport.backends.grounding.learned.config import LearnedOptions
from progport.backends.grounding.learned.model import GroundingNet
from progport.backends.grounding.learned.samples import network_input
from progport.backends.grounding.segments import rgbd_segments, snap
from progport.backends.lru import LRUCache
from progport.backends.text.concepts import ConceptEmbedder, concept_phrase
from progport.backends.text.minilm import MiniLMEncoder, model_folder
from progport.core.records import Observation
from progport.core.vocabulary import word_kinds

FLIPS: tuple[tuple[int, ...], ...] = ((), (-2,), (-1,), (-2, -1))  # dims of a (.., h, w) tensor


def observation_key(obs: Observation) -> str:
    """Cache key: sha256 of the colour and height bytes (the only inputs the network reads)."""
    digest = hashlib.sha256()
    for array in (obs.rgb, obs.height):
        digest.update(f"{array.shape}{array.dtype}".encode())
        digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


@dataclass
class LearnedGrounder:
    """A trained ``GroundingNet`` and the embedder of its concept words."""

    net: GroundingNet
    embedder: ConceptEmbedder
    device: torch.device
    image_cache_size: int = 8
    metadata: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None
    snap: bool = True  # masks averaged over the observation's RGB-D segments
    flip_average: bool = False  # logits averaged over the image and its three flips
    contrast: tuple[str, ...] = ()  # word kinds ("color", "shape") scored against their seen words

    def __post_init__(self) -> None:
        self._features: LRUCache[str, torch.Tensor] = LRUCache(self.image_cache_size)
        self._segments: LRUCache[str, np.ndarray] = LRUCache(self.image_cache_size)
        kinds = word_kinds()
        seen = {concept_phrase(w).lower() for w in self.metadata.get("vocabulary", ())}
        self._kind = kinds
        self._seen_of_kind = {k: sorted(w for w in seen if kinds.get(w) == k) for k in self.contrast}

    def rivals(self, name: str) -> list[str]:
        """The seen words ``name`` is scored against: those of its kind if ``contrast`` names the kind,
        itself excluded; none for other words."""
        kind = self._kind.get(name)
        return [w for w in self._seen_of_kind[kind] if w != name] if kind in self.contrast else []

    @classmethod
    def from_options(cls, options: LearnedOptions) -> LearnedGrounder:
        """Load the checkpoint the options name (the shipped one by default) on their device."""
        device = resolve_device(options.device)
        folder = model_folder()  # the encoder is installed: a new word mid-episode cannot fail on it
        loaded = checkpoint.load(options.checkpoint, device)
        embedder = ConceptEmbedder(
            loaded.net.config.templates,
            lambda: MiniLMEncoder.load(str(device), folder).encode,
            loaded.embeddings,
        )
        return cls(
            loaded.net, embedder, device, options.image_cache_size, loaded.metadata, loaded.path, options.snap,
            options.flip_average, options.contrast,
        )  # fmt: skip

    def features(self, obs: Observation, key: str | None = None) -> torch.Tensor:
        """(F, D, h, w) image features of ``obs``, F = 1 (or 4: the image flipped as ``FLIPS`` says, with
        ``flip_average``), cached by its pixels (``key``: their hash, if known)."""
        key = key or observation_key(obs)
        cached = self._features.get(key)
        if cached is None:
            rgb, height = network_input(obs, self.net.config.input_scale)
            with torch.inference_mode():
                image = self.net.inputs(
                    torch.from_numpy(rgb)[None].to(self.device),
                    torch.from_numpy(height.astype(np.float32))[None].to(self.device),
                )
                if self.flip_average:
                    image = torch.cat([image.flip(dims) if dims else image for dims in FLIPS])
                cached = self.net.image_features(image)
            self._features.put(key, cached)
        return cached

    def ground_many(self, obs: Observation, concepts: Sequence[str]) -> np.ndarray:
        """(K, H, W) float32 masks in [0, 1] of ``concepts`` on one observation.

        A mask is sigmoid(logit), i.e. the concept against the background (logit 0); for a word of a
        ``contrast`` kind it is the softmax over the background, the word and its ``rivals`` (as MaskCLIP
        scores a concept against others), so a T lit by both ``t`` and ``v`` goes to the likelier word.
        """
        key = observation_key(obs)  # hashed once for both caches
        names = [concept_phrase(c).lower() for c in concepts]
        rivals = [self.rivals(name) for name in names]
        words = list(dict.fromkeys([*names, *(w for each in rivals for w in each)]))
        text = torch.from_numpy(self.embedder(words)).to(self.device)[None]
        with torch.inference_mode():
            features = self.features(obs, key)
            logits = self.net.score(features, text.expand(len(features), -1, -1))
            if self.flip_average:  # each flip's logits back to the image's frame, averaged
                logits = torch.stack([v.flip(d) if d else v for v, d in zip(logits, FLIPS, strict=True)])
                logits = logits.mean(dim=0, keepdim=True)
            full = F.interpolate(logits, size=obs.height.shape, mode="bilinear", align_corners=False)[0]
            row = {word: i for i, word in enumerate(words)}
            probabilities = []
            for name, others in zip(names, rivals, strict=True):
                own = full[row[name]]
                if not others:
                    probabilities.append(torch.sigmoid(own))
                    continue
                against = torch.stack([torch.zeros_like(own), own, *(full[row[w]] for w in others)])
                probabilities.append((own - against.logsumexp(dim=0)).exp())
            masks: np.ndarray = torch.stack(probabilities).float().cpu().numpy()
        return snap(masks, self.segments(obs, key)) if self.snap else masks

    def segments(self, obs: Observation, key: str | None = None) -> np.ndarray:
        """(H, W) RGB-D segment labels of ``obs`` (cached by its pixels; ``key``: their hash, if known)."""
        key = key or observation_key(obs)
        labels = self._segments.get(key)
        if labels is None:
            labels = rgbd_segments(obs)
            self._segments.put(key, labels)
        return labels

    def ground(self, obs: Observation, concept: str) -> np.ndarray:
        """(H, W) float32 mask in [0, 1] of ``concept``."""
        return self.ground_many(obs, [concept])[0]
