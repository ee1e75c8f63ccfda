"""Prompt-ensembled concept embeddings: each template filled, encoded, normalised, averaged, normalised.

``ConceptEmbedder`` keeps the embeddings it has computed (and those a checkpoint brought along), so
a concept seen in training is never re-encoded and the encoder is loaded only for a new word.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence

import numpy as np

from progport.errors import ConfigError

Encode = Callable[[Sequence[str]], np.ndarray]


def concept_phrase(concept: str) -> str:
    """The words a template receives for a concept name (``"alarm_clock"`` -> ``"alarm clock"``)."""
    return " ".join(concept.replace("_", " ").split())


def prompt_embeddings(encode: Encode, concepts: Sequence[str], templates: Sequence[str]) -> np.ndarray:
    """(N, E) unit embeddings: per concept the normalised mean of its normalised template embeddings."""
    texts = [template.format(concept_phrase(c)) for c in concepts for template in templates]
    each = encode(texts).astype(np.float32)
    each /= np.linalg.norm(each, axis=-1, keepdims=True).clip(min=1e-12)
    mean = each.reshape(len(concepts), len(templates), -1).mean(axis=1)
    return (mean / np.linalg.norm(mean, axis=-1, keepdims=True).clip(min=1e-12)).astype(np.float32)


class ConceptEmbedder:
    """Concept word -> unit embedding, computed once per word; ``load_encoder`` runs on the first new word."""

    def __init__(
        self,
        templates: Sequence[str],
        load_encoder: Callable[[], Encode],
        known: Mapping[str, np.ndarray] | None = None,
    ) -> None:
        self.templates = tuple(templates)
        self._load_encoder = load_encoder
        self._encode: Encode | None = None
        self._known: dict[str, np.ndarray] = {
            k: np.asarray(v, dtype=np.float32) for k, v in (known or {}).items()
        }

    def __call__(self, concepts: Sequence[str]) -> np.ndarray:
        """(N, E) embeddings of ``concepts`` (an empty concept is a ConfigError)."""
        names = [concept_phrase(c).lower() for c in concepts]
        if not all(names):
            raise ConfigError("cannot embed an empty concept word")
        new = sorted({name for name in names if name not in self._known})
        if new:
            if self._encode is None:
                self._encode = self._load_encoder()
            for name, vector in zip(new, prompt_embeddings(self._encode, new, self.templates), strict=True):
                self._known[name] = vector
        return np.stack([self._known[name] for name in names])

    def known(self) -> dict[str, np.ndarray]:
        """Every embedding computed so far, by normalised concept phrase."""
        return dict(self._known)
