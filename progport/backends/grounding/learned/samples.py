"""Training targets of the learned grounding: per observation, a mask per concept word, from the simulator.

Only training reads the ``Privileged`` record (segmentation + object metadata, exactly what the
``oracle`` backend grounds from); the trained network then sees pixels alone. Inputs and targets are
stored at the network's working resolution (``scale``-times smaller), targets as uint8 coverage.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from progport.core.records import Observation, Privileged


def pool(array: np.ndarray, scale: int) -> np.ndarray:
    """Mean over ``scale`` x ``scale`` blocks of the last two axes (their sizes must divide)."""
    if scale == 1:
        return array.astype(np.float32)
    *lead, h, w = array.shape
    blocks = array.reshape(*lead, h // scale, scale, w // scale, scale).astype(np.float32)
    return blocks.mean(axis=(-3, -1))


def concept_masks(privileged: Privileged) -> dict[str, np.ndarray]:
    """Boolean full-resolution mask of every concept word that describes some visible object."""
    words: dict[str, list[int]] = {}
    for oid, info in privileged.objects.items():
        for word in info.concepts:
            words.setdefault(word, []).append(oid)
    masks = {}
    for word in sorted(words):
        mask = np.isin(privileged.segm, np.asarray(words[word], dtype=privileged.segm.dtype))
        if mask.any():
            masks[word] = mask
    return masks


@dataclass(frozen=True)
class GroundingSample:
    """One observation: network-input uint8 rgb (h, w, 3) and float16 heights, concept -> uint8 output-size mask."""

    rgb: np.ndarray
    height: np.ndarray
    targets: dict[str, np.ndarray]


def network_input(obs: Observation, scale: int) -> tuple[np.ndarray, np.ndarray]:
    """The observation at the network's input resolution: uint8 colours and float16 heights (pixels only)."""
    rgb = np.moveaxis(pool(np.moveaxis(obs.rgb, -1, 0), scale), 0, -1)
    height = pool(np.nan_to_num(obs.height, nan=0.0), scale)
    return np.round(rgb).astype(np.uint8), height.astype(np.float16)


def make_sample(obs: Observation, privileged: Privileged, scale: int, output_scale: int) -> GroundingSample:
    """Inputs pooled by ``scale`` and concept targets by ``output_scale`` (the network's) of one observation."""
    rgb, height = network_input(obs, scale)
    targets = {
        word: np.round(pool(mask, output_scale) * 255).astype(np.uint8)
        for word, mask in concept_masks(privileged).items()
    }
    return GroundingSample(rgb, height, targets)


@dataclass(frozen=True)
class SampleSet:
    """Every training observation, stacked, plus the sorted vocabulary of concepts they contain."""

    rgb: np.ndarray  # (N, h, w, 3) uint8
    height: np.ndarray  # (N, h, w) float16
    targets: tuple[dict[str, np.ndarray], ...]
    vocabulary: tuple[str, ...]

    def __len__(self) -> int:
        return len(self.targets)

    @property
    def target_shape(self) -> tuple[int, ...]:
        """(h, w) of every target mask (the network's output)."""
        first = self.vocabulary[0]
        return tuple(self.targets[self.containing[first][0]][first].shape)

    @cached_property
    def index(self) -> dict[str, int]:
        """Each concept word's position in ``vocabulary`` (rows of the embedding table)."""
        return {word: i for i, word in enumerate(self.vocabulary)}

    @cached_property
    def containing(self) -> dict[str, list[int]]:
        """The observations holding each concept word."""
        found: dict[str, list[int]] = {}
        for i, targets in enumerate(self.targets):
            for word in targets:
                found.setdefault(word, []).append(i)
        return found

    @cached_property
    def rarity(self) -> dict[str, float]:
        """1 / sqrt(observations containing the word): how much more often a rare word is drawn."""
        counts: dict[str, int] = {}
        for targets in self.targets:
            for word in targets:
                counts[word] = counts.get(word, 0) + 1
        return {word: 1.0 / float(np.sqrt(count)) for word, count in counts.items()}

    @classmethod
    def build(cls, samples: Iterable[GroundingSample]) -> SampleSet:
        """Stack samples (all of one shape); an empty set is a ValueError."""
        items = list(samples)
        if not items:
            raise ValueError("no grounding samples: no observation to learn from")
        vocabulary = tuple(sorted({word for item in items for word in item.targets}))
        return cls(
            np.stack([item.rgb for item in items]),
            np.stack([item.height for item in items]),
            tuple(item.targets for item in items),
            vocabulary,
        )
