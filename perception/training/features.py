"""Where decoder training gets its frozen-backbone features: one small seam, two sources.

A ``FeatureSource`` owns a feature cache (``cache.FeatureCache``: labels, token and pixel
positions, objects, at the backbone's own resolutions) and conditions cached views on one
phrase through the frozen backbone (no grad), giving what the Localizer feeds the decoder at
inference: memory, pixel embeddings, the text tokens, and the backbone's own mask and
presence logits (for the presence rules).

- ``SimFeatures``: the sim backbone's cache of pre-FiLM features (``cache.build_cache``), FiLM
  applied on the fly (cheap).
- ``BackboneFeatures``: any registered ``SemanticBackbone`` (SAM3 ...): its text-independent
  ``ImageFeatures`` stored per scene (``backbone_cache.build_backbone_cache``), its own
  ``condition`` applied on the fly, so the decoder trains on exactly what ``Localizer`` gives it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections import OrderedDict
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from perception.backbones.base import ImageFeatures, SemanticBackbone
from perception.training.cache import FeatureCache


class ConditionedViews(NamedTuple):
    """One phrase over N views. memory (N, L, D); pixel_embed (N, Dp, h, w); mask_logits
    (N, h, w) and presence_logit (N,) or () of the backbone alone; text_tokens (T, D) and
    text_padding_mask (T,) bool (True = padding), as the decoder takes them."""

    memory: torch.Tensor
    pixel_embed: torch.Tensor
    mask_logits: torch.Tensor | None
    presence_logit: torch.Tensor | None
    text_tokens: torch.Tensor
    text_padding_mask: torch.Tensor


class FeatureSource(ABC):
    """A feature cache plus the frozen backbone's conditioning of its views."""

    name: str = "base"  # the backbone's registry name, recorded in the decoder checkpoint

    def __init__(self, cache: FeatureCache) -> None:
        self.cache = cache

    @property
    @abstractmethod
    def d_pix(self) -> int:
        """Channels of the backbone's pixel embeddings."""

    @abstractmethod
    def condition(self, scene: int, views, phrase: str) -> ConditionedViews:
        """Views (indices into the scene's views) of cached scene ``scene`` on ``phrase``."""


class SimFeatures(FeatureSource):
    """The sim backbone (``SimBackboneNet``) over its pre-FiLM cache; text from a TextCache."""

    name = "sim"

    def __init__(self, net, cache: FeatureCache, text_cache) -> None:
        super().__init__(cache)
        self.net, self.text_cache = net, text_cache

    @property
    def d_pix(self) -> int:
        return int(self.net.cfg.d_pix)

    @torch.no_grad()
    def condition(self, scene: int, views, phrase: str) -> ConditionedViews:
        v = list(views)
        f8 = torch.from_numpy(np.ascontiguousarray(self.cache.a["f8"][scene][v])).float()
        d2 = torch.from_numpy(np.ascontiguousarray(self.cache.a["d2"][scene][v])).float()
        pooled = self.text_cache.pooled([phrase]).reshape(1, -1)
        o = self.net.condition({"f8": f8, "d2": d2}, pooled)
        tok, pad = self.text_cache.tokens([phrase])
        return ConditionedViews(o.memory, o.pixel_embed, o.mask_logits, o.presence_logit,
                                self.net.text_proj(tok)[0], pad[0])  # fmt: skip


class BackboneFeatures(FeatureSource):
    """Any SemanticBackbone over ``build_backbone_cache``'s per-scene ImageFeatures files."""

    def __init__(self, backbone: SemanticBackbone, cache: FeatureCache, keep_scenes: int = 8):
        super().__init__(cache)
        self.backbone = backbone
        self.name = backbone.name
        self._images: OrderedDict[int, ImageFeatures] = OrderedDict()
        self._keep = keep_scenes
        self._d_pix = int(cache.meta["d_pix"])
        self._shared = torch.load(shared_file(cache.root), map_location="cpu", weights_only=True)

    @property
    def d_pix(self) -> int:
        return self._d_pix

    def _scene(self, scene: int) -> ImageFeatures:
        if scene in self._images:
            self._images.move_to_end(scene)
            return self._images[scene]
        blob = torch.load(image_file(self.cache.root, scene), map_location="cpu", weights_only=True)
        n = int(blob["n_views"])
        tensors = {k: t.float() for k, t in blob["tensors"].items()}
        tensors.update({k: t.float().expand(n, *t.shape[1:]) for k, t in self._shared.items()})
        feats = ImageFeatures(self.backbone.name, tuple(blob["image_hw"]), tuple(blob["grid_hw"]),
                              tensors, n)  # fmt: skip
        self._images[scene] = feats
        while len(self._images) > self._keep:
            self._images.popitem(last=False)
        return feats

    @torch.no_grad()
    def condition(self, scene: int, views, phrase: str) -> ConditionedViews:
        full = self._scene(scene)
        idx = torch.as_tensor(list(views))
        sub = ImageFeatures(full.backbone, full.image_hw, full.grid_hw,
                            {k: t[idx] for k, t in full.tensors.items()}, len(idx))  # fmt: skip
        out = self.backbone.condition(sub, self.backbone.encode_text(phrase).select(0))
        return ConditionedViews(out.memory.float(), out.pixel_embed.float(), out.mask_logits,
                                out.presence_logit, out.text_tokens.float(),
                                out.text_padding_mask)  # fmt: skip


def image_file(root: str | Path, scene: int) -> Path:
    """The ImageFeatures file of one cached scene."""
    return Path(root) / "images" / f"scene_{scene:06d}.pt"


def shared_file(root: str | Path) -> Path:
    """The size-only ImageFeatures tensors of a backbone cache, stored once (1, ...)."""
    return Path(root) / "images" / "shared.pt"


def open_features(cache_root: str | Path, backbone=None, net=None, text_cache=None):
    """The FeatureSource of a cache folder: a sim cache with ``net`` and ``text_cache``, a
    backbone cache (``meta["source"] == "backbone"``) with ``backbone``."""
    cache = FeatureCache(cache_root)
    if cache.meta.get("source") == "backbone":
        if backbone is None:
            raise ValueError(f"{cache_root} caches {cache.meta['backbone']!r} features: pass it")
        if backbone.name != cache.meta["backbone"]:
            raise ValueError(
                f"{cache_root} caches {cache.meta['backbone']!r} features, not {backbone.name!r}"
            )
        return BackboneFeatures(backbone, cache)
    if net is None or text_cache is None:
        raise ValueError(f"{cache_root} is a sim-backbone cache: pass net and text_cache")
    return SimFeatures(net, cache, text_cache)
