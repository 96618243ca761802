"""Semantic backbone ABC: text-conditioned memory tokens and pixel embeddings per view.

The split follows SAM's predictor: ``encode_images`` runs the expensive, text-independent image
encoder once per capture (and is cached by image content); ``condition`` applies one text query
to those cached features and is cheap, so a second query on the same capture costs only that.

Shapes (N views, L = h * w memory tokens, D model width, T text tokens):
- ImageFeatures: backbone-specific tensors, plus image_hw and grid_hw.
- TextFeatures: tokens (B, T, D_text), padding_mask (B, T) True at padding, pooled (B, D_text).
- BackboneOutput: memory (N, L, D), grid_hw (h, w), pixel_embed (N, D_pix, H', W'),
  text_tokens (T, D), text_padding_mask (T,), optional mask_logits (N, H', W') and
  presence_logit () from the backbone alone (the "SAM3 alone" ablation row).
"""

from __future__ import annotations

import hashlib
from abc import ABC, abstractmethod
from collections import OrderedDict
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from perception.presence import PresenceCalibration
from perception.size_prior import SizePrior

if TYPE_CHECKING:
    import torch


class BackboneError(ValueError):
    """Bad input to a backbone (names the argument, its shape/value and what is allowed)."""


@dataclass(frozen=True)
class ImageFeatures:
    """Text-independent features of N views. tensors: backbone-specific (N, ...) tensors."""

    backbone: str
    image_hw: tuple[int, int]
    grid_hw: tuple[int, int]
    tensors: dict[str, torch.Tensor]
    n_views: int


@dataclass(frozen=True)
class TextFeatures:
    """Encoded text queries.

    texts: B strings. tokens: (B, T, D_text) float. padding_mask: (B, T) bool, True = padding.
    pooled: (B, D_text) float sentence embedding.
    """

    texts: tuple[str, ...]
    tokens: torch.Tensor
    padding_mask: torch.Tensor
    pooled: torch.Tensor

    def select(self, i: int) -> TextFeatures:
        """The i-th query alone (batch of one)."""
        sl = slice(i, i + 1)
        return TextFeatures(
            (self.texts[i],), self.tokens[sl], self.padding_mask[sl], self.pooled[sl]
        )


@dataclass(frozen=True)
class BackboneOutput:
    """Text-conditioned features of N views for one query (shapes in the module docstring)."""

    memory: torch.Tensor
    grid_hw: tuple[int, int]
    pixel_embed: torch.Tensor
    text_tokens: torch.Tensor
    text_padding_mask: torch.Tensor
    image_hw: tuple[int, int]
    mask_logits: torch.Tensor | None = None
    presence_logit: torch.Tensor | None = None
    extras: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, L, _ = self.memory.shape
        if L != self.grid_hw[0] * self.grid_hw[1]:
            raise BackboneError(f"memory has L={L} tokens but grid_hw={self.grid_hw}")
        if self.pixel_embed.ndim != 4 or self.pixel_embed.shape[0] != n:
            raise BackboneError(
                f"pixel_embed must be (N={n}, D, H, W); got {self.pixel_embed.shape}"
            )
        if self.text_tokens.ndim != 2 or self.text_padding_mask.shape != self.text_tokens.shape[:1]:
            raise BackboneError(
                f"text_tokens (T, D) / padding_mask (T,) mismatch: {self.text_tokens.shape}, "
                f"{self.text_padding_mask.shape}"
            )


def check_rgb(rgb: np.ndarray, multiple: int = 1) -> np.ndarray:
    """Validate an (N, H, W, 3) uint8 stack (H and W multiples of ``multiple``)."""
    a = np.asarray(rgb)
    if a.ndim != 4 or a.shape[-1] != 3 or a.dtype != np.uint8:
        raise BackboneError(f"rgb must be (N, H, W, 3) uint8, got {a.shape} {a.dtype}")
    if a.shape[0] == 0:
        raise BackboneError("rgb holds no views")
    if a.shape[1] % multiple or a.shape[2] % multiple:
        raise BackboneError(f"image size {a.shape[1:3]} must be a multiple of {multiple}")
    return a


def check_texts(texts: Sequence[str] | str, max_chars: int = 200) -> tuple[str, ...]:
    if isinstance(texts, str):
        texts = (texts,)
    out = tuple(texts)
    if not out:
        raise BackboneError("texts is empty")
    for t in out:
        if not isinstance(t, str) or not t.strip():
            raise BackboneError(f"every text must be a non-empty string, got {t!r}")
        if len(t) > max_chars:
            raise BackboneError(f"text of {len(t)} characters exceeds {max_chars}: {t[:40]!r}...")
    return out


class SemanticBackbone(ABC):
    """Image encoder (once per capture) + text conditioning (per query)."""

    # the longer image side [px] the backbone was trained at (None: any); callers fit
    # captures to it (Localizer.fit_capture), since a CNN's features depend on object size in px
    trained_side_px: int | None = None
    name: str = "base"
    d_model: int = 256
    cache_size: int = 4
    # A closed-vocabulary backbone lists the words it was trained on, by kind ({"colour":
    # {"red": ["red", ...]}, "object": {...}}), so the Localizer can map unseen words onto
    # them (perception.language); None = open vocabulary (SAM3), phrases go in as they are.
    vocabulary: dict[str, dict[str, list[str]]] | None = None
    # How "present" is read from this backbone alone, calibrated on training scenes and
    # shipped in its checkpoint (None: uncalibrated, the presence head's max over views).
    presence: PresenceCalibration | None = None
    # Per class, the sizes of the instances the Localizer finds, fitted on training scenes
    # and shipped in the checkpoint: the class competition's geometric evidence (None: none).
    size_prior: SizePrior | None = None
    # ImageFeatures tensors that depend on the image size alone (position encodings): a
    # feature cache (perception/training/backbone_cache.py) stores them once, not per scene
    shared_feature_keys: tuple[str, ...] = ()

    def __init__(self) -> None:
        self._cache: OrderedDict[str, ImageFeatures] = OrderedDict()

    @abstractmethod
    def _encode_images(self, rgb: np.ndarray) -> ImageFeatures:
        """rgb: validated (N, H, W, 3) uint8. Runs the image encoder (no caching here)."""

    @abstractmethod
    def condition(self, image: ImageFeatures, text: TextFeatures) -> BackboneOutput:
        """Apply one query (text batch of one) to cached image features."""

    def mask_logits(self, image: ImageFeatures, text: TextFeatures):
        """``condition(image, text).mask_logits`` (N, h, w) alone; a backbone overrides it
        where the mask costs less than the whole output (a class map per trained word)."""
        return self.condition(image, text).mask_logits

    def encode_text(self, texts: Sequence[str] | str) -> TextFeatures:
        """Encode B text queries with ``self.text_encoder`` (an object with ``encode``)."""
        encoder = getattr(self, "text_encoder", None)
        if encoder is None:
            raise BackboneError(f"backbone {self.name!r} has no text_encoder")
        return encoder.encode(check_texts(texts))

    def encode_images(self, rgb: np.ndarray) -> ImageFeatures:
        """rgb: (N, H, W, 3) uint8. Cached by content: the same views are encoded once."""
        a = np.ascontiguousarray(rgb)
        key = hashlib.blake2b(a.tobytes(), digest_size=16).hexdigest() + str(a.shape)
        if key in self._cache:
            self._cache.move_to_end(key)
            return self._cache[key]
        feats = self._encode_images(a)
        self._cache[key] = feats
        while len(self._cache) > self.cache_size:
            self._cache.popitem(last=False)
        return feats

    def __call__(self, rgb: np.ndarray, text: str) -> BackboneOutput:
        """Convenience: encode (cached) and condition on a single query."""
        return self.condition(self.encode_images(rgb), self.encode_text(text).select(0))
