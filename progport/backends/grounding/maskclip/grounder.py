"""MaskCLIPGrounder: concept word + colour heightmap -> soft mask, with image and text caches.

Dense features (unit length per location) are cached per observation, keyed by a hash of the rgb
bytes; prompt-ensembled text embeddings are cached per concept. The cosine maps of the concept and
of the background concepts are upsampled bilinearly to the heightmap and normalised to [0, 1] by the
configured ``ScoreNormaliser`` (``softmax`` by default; see ``normalise``).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Mapping, Sequence
from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F
from open_clip.constants import OPENAI_DATASET_MEAN, OPENAI_DATASET_STD
from torch import nn

from progport.backends.grounding.maskclip.config import MaskCLIPConfig
from progport.backends.grounding.maskclip.dense import dense_encoder
from progport.backends.grounding.maskclip.loading import load_clip
from progport.backends.grounding.maskclip.normalise import NORMALISERS
from progport.backends.grounding.maskclip.preprocess import check_rgb, to_clip_input, to_heightmap
from progport.backends.grounding.maskclip.prompts import TEMPLATE_SETS, concept_phrase, prompt_ensemble
from progport.backends.lru import LRUCache
from progport.errors import ConfigError, DataError

MAX_LOGIT_SCALE = 100.0  # CLIP clamps its learned logit scale here


class CLIPModel(Protocol):
    """What the grounder uses of an open_clip CLIP model."""

    visual: nn.Module
    logit_scale: torch.Tensor

    def encode_text(self, text: torch.Tensor, normalize: bool = False) -> torch.Tensor: ...


def image_key(rgb: np.ndarray) -> str:
    """Cache key of an observation: sha256 of its shape, dtype and rgb bytes."""
    digest = hashlib.sha256(f"{rgb.shape}{rgb.dtype}".encode())
    digest.update(np.ascontiguousarray(rgb).tobytes())
    return digest.hexdigest()


class MaskCLIPGrounder:
    """Grounds concepts on (H, W, 3) uint8 heightmaps with an open_clip CLIP model (ViT or ResNet)."""

    def __init__(
        self,
        model: CLIPModel,
        tokenizer: Callable[[list[str]], torch.Tensor],
        config: MaskCLIPConfig,
        device: torch.device | str = "cpu",
    ) -> None:
        self.model = model
        self.tokenizer = tokenizer
        self.config = config
        self.device = torch.device(device)
        if isinstance(model, nn.Module):
            model.to(self.device).eval()
        self.encoder = dense_encoder(model.visual).to(self.device).eval()
        rows, cols = config.image_size
        stride = int(self.encoder.stride)
        if rows % stride or cols % stride:
            raise ConfigError(
                f"image_size {config.image_size} must be a multiple of {stride} for this CLIP model"
            )
        self.templates = TEMPLATE_SETS.get(config.templates)
        self.normaliser = NORMALISERS.get(config.normalisation)
        learned = float(model.logit_scale.detach().exp().clamp(max=MAX_LOGIT_SCALE))
        self.logit_scale = 1.0 / config.temperature if config.temperature is not None else learned
        self.mean = tuple(getattr(model.visual, "image_mean", None) or OPENAI_DATASET_MEAN)
        self.std = tuple(getattr(model.visual, "image_std", None) or OPENAI_DATASET_STD)
        self._images: LRUCache[str, torch.Tensor] = LRUCache(config.image_cache_size)
        self._texts: LRUCache[str, torch.Tensor] = LRUCache(config.text_cache_size)

    @classmethod
    def from_config(
        cls, config: MaskCLIPConfig, environ: Mapping[str, str] | None = None
    ) -> MaskCLIPGrounder:
        """Load the CLIP weights the config names (see ``loading``) and build a grounder on them."""
        loaded = load_clip(config, environ)
        return cls(loaded.model, loaded.tokenizer, config, loaded.device)

    def image_features(self, rgbs: Sequence[np.ndarray]) -> torch.Tensor:
        """(B, D, h, w) dense CLIP features, unit length per location; cached per observation."""
        keys = [image_key(check_rgb(rgb)) for rgb in rgbs]
        found = {key: self._images.get(key) for key in keys}
        missing = [i for i, key in enumerate(keys) if found[key] is None]
        unique = list(dict.fromkeys(keys[i] for i in missing))
        if unique:
            first = {key: rgbs[keys.index(key)] for key in unique}
            shapes = {rgb.shape for rgb in first.values()}
            if len(shapes) > 1:
                raise DataError(f"MaskCLIP batches need heightmaps of one shape, got {sorted(shapes)}")
            images = to_clip_input(list(first.values()), self.config.image_size, self.mean, self.std)
            with torch.inference_mode():
                dense = F.normalize(self.encoder(images.to(self.device)).float(), dim=1)
            for key, features in zip(unique, dense, strict=True):
                found[key] = features
                self._images.put(key, features)
        return torch.stack([found[key] for key in keys])  # type: ignore[misc]

    def text_embeddings(self, concepts: Sequence[str]) -> torch.Tensor:
        """(N, D) unit prompt-ensemble embeddings of the concepts; cached per concept."""
        names = [self.concept_name(c) for c in concepts]
        found = {name: self._texts.get(name) for name in names}
        unique = list(dict.fromkeys(name for name in names if found[name] is None))
        if unique:
            with torch.inference_mode():
                encoded = prompt_ensemble(
                    self.model.encode_text, self.tokenizer, unique, self.templates, self.device
                )
            for name, embedding in zip(unique, encoded, strict=True):
                found[name] = embedding
                self._texts.put(name, embedding)
        return torch.stack([found[name] for name in names])  # type: ignore[misc]

    @staticmethod
    def concept_name(concept: str) -> str:
        """The normalised concept words (cache key); an empty concept is a ConfigError."""
        name = concept_phrase(concept).lower()
        if not name:
            raise ConfigError("MaskCLIP cannot ground an empty concept")
        return name

    def contrast_set(self, concept: str) -> list[str]:
        """The concept followed by the background concepts it is scored against (itself excluded)."""
        name = self.concept_name(concept)
        if not self.normaliser.uses_background:
            return [name]
        return [name, *(b for b in map(self.concept_name, self.config.backgrounds) if b != name)]

    def cosine(self, rgbs: Sequence[np.ndarray], concepts: Sequence[str]) -> torch.Tensor:
        """(B, N, h, w) cosine similarity of each location's feature with each concept's text embedding."""
        features = self.image_features(rgbs)
        text = self.text_embeddings(concepts).to(features)
        return torch.einsum("bdhw,nd->bnhw", features, text)

    def ground_batch(self, rgbs: Sequence[np.ndarray], concept: str) -> np.ndarray:
        """(B, H, W) float32 soft masks in [0, 1] of ``concept`` on same-shape (H, W, 3) heightmaps."""
        return self.normalised(self.cosine(rgbs, self.contrast_set(concept)), rgbs[0].shape[:2])

    def query_maps(self, rgbs: Sequence[np.ndarray], queries: torch.Tensor) -> np.ndarray:
        """(B, H, W) float32 maps in [0, 1]: each heightmap's dense features against its own unit embedding.

        ``queries`` (B, D) are CLIP text-space vectors (e.g. whole sentences from ``encode_text``); each is
        scored against the background concepts and normalised exactly as ``ground_batch`` scores a concept.
        """
        features = self.image_features(rgbs)
        scores = torch.einsum("bdhw,bd->bhw", features, queries.to(features))[:, None]
        if self.normaliser.uses_background:
            names = list(dict.fromkeys(map(self.concept_name, self.config.backgrounds)))
            others = torch.einsum("bdhw,nd->bnhw", features, self.text_embeddings(names).to(features))
            scores = torch.cat([scores, others], dim=1)
        return self.normalised(scores, rgbs[0].shape[:2])

    def normalised(self, scores: torch.Tensor, heightmap_shape: tuple[int, int]) -> np.ndarray:
        """(B, 1 + K, h, w) cosine grids (channel 0 scored) -> (B, H, W) float32 heightmap masks in [0, 1]."""
        masks = self.normaliser(to_heightmap(scores, heightmap_shape), self.logit_scale).clamp(0.0, 1.0)
        return masks.cpu().numpy().astype(np.float32)

    def ground(self, rgb: np.ndarray, concept: str) -> np.ndarray:
        """(H, W) float32 soft mask in [0, 1] of ``concept`` on one heightmap."""
        return self.ground_batch([rgb], concept)[0]

    def clear_caches(self) -> None:
        """Forget cached image features and text embeddings (e.g. after changing weights)."""
        self._images.clear()
        self._texts.clear()
