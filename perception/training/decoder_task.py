"""Stage 3: the GASA decoder on multi-view samples over the frozen-backbone feature cache.

A batch is B samples; each is a cached scene, ``n_views`` random views of it, and one
GT-aware query (queries.py: colour/class phrases with training synonyms, true qualifiers with
p = 0.3 on multi-instance phrases, relational and absent queries). The frozen backbone's text
conditioning runs here (no grad), the decoder is what trains (matching.py losses). With
probability ``frame_aug`` positions and centres are expressed in the first view's camera frame,
the frame pose-free geometry gives, so one decoder serves calibrated and pose-free geometry.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import torch

from perception.modeling.build import build_decoder
from perception.training.cache import load_backbone_net
from perception.training.config import backbone_dir, cache_dir, recipe_vocabulary
from perception.training.decoder_inputs import build_inputs, uses_pixel_pos
from perception.training.features import FeatureSource, open_features
from perception.training.loop import train
from perception.training.matching import matched_loss
from perception.training.queries import sample_query
from perception.training.quick_eval import quick_eval
from perception.training.textcache import TextCache

DECODER_FILE = "gasa_decoder.pt"


class DecoderTask:
    """loop.Task over a FeatureSource (its cache and its frozen backbone's conditioning)."""

    def __init__(
        self,
        decoder,
        feats: FeatureSource,
        vocab,
        batch_size: int,
        n_views: int,
        frame_aug: float,
        seed: int,
        quality: str = "matched",
    ):
        self.model = decoder
        self.feats, self.cache, self.vocab = feats, feats.cache, vocab
        self.batch_size, self.n_views, self.frame_aug, self.seed = (
            batch_size,
            n_views,
            frame_aug,
            seed,
        )
        self.quality = quality
        self.cross_view = decoder.cfg.mode == "cross_view"
        self.pixel_pos = uses_pixel_pos(decoder, feats.d_pix)

    def batch(self, step: int, rank: int, world_size: int):
        rng = np.random.default_rng([self.seed, step, rank, 2])
        items, flags = [], []
        while len(items) < self.batch_size:
            s = int(rng.integers(self.cache.n_scenes))
            views = sorted(rng.choice(self.cache.n_views, self.n_views, replace=False).tolist())
            q = sample_query(self.cache.objects(s, views), self.vocab, "train", rng)
            if q is None:
                continue
            items.append((s, views, q))
            flags.append(bool(rng.random() < self.frame_aug))
        return build_inputs(self.feats, items, flags, self.pixel_pos)

    def loss(self, model, batch):
        out = model(**batch.kw)
        return matched_loss(
            out,
            batch.masks,
            batch.centers,
            batch.primary,
            batch.kw["qualifier_index"],
            self.cross_view,
            quality=self.quality,
        )


def save_decoder(decoder, path: Path, config_name: str, backbone: str, extra: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(
        {
            "config_name": config_name,
            "config": dataclasses.asdict(decoder.cfg),
            "state_dict": decoder.state_dict(),
            "backbone": backbone,
            **extra,
        },
        path,
    )
    return path


def training_features(cfg, split: str) -> FeatureSource:
    """The FeatureSource of the run's cache split ("train" / "val"): the sim backbone's (its
    net and the run's text cache) or the recipe's registered backbone's."""
    root = cache_dir(cfg) / split
    if cfg.backbone.name != "sim":
        return open_features(root, backbone=recipe_backbone(cfg))
    text = TextCache.load_or_build((cfg.base or cfg.out) / "text_cache.pt", recipe_vocabulary(cfg))
    return open_features(root, net=load_backbone_net(backbone_dir(cfg) / "sim_backbone.pt"),
                         text_cache=text)  # fmt: skip


def recipe_backbone(cfg):
    """The recipe's frozen backbone (a registered non-sim one), built from its weights; cached
    per process, so train and val share one model."""
    key = (cfg.backbone.name, cfg.backbone.weights)
    if key not in _BACKBONES:
        from perception.backbones import build_backbone
        from perception.weights import backbone_kwargs

        _BACKBONES[key] = build_backbone(key[0], **backbone_kwargs(key[0], key[1]))
    return _BACKBONES[key]


_BACKBONES: dict = {}


def train_decoder(cfg, resume: bool, progress: bool) -> Path:
    st = cfg.decoder
    out = cfg.out / "decoder"
    vocab = recipe_vocabulary(cfg)
    feats, val = training_features(cfg, "train"), training_features(cfg, "val")
    torch.manual_seed(st.train.seed)
    decoder = build_decoder(st.config, **st.overrides)
    task = DecoderTask(
        decoder, feats, vocab, st.batch_size, st.n_views, st.frame_aug, st.train.seed,
        st.quality,
    )  # fmt: skip

    def validate(model):
        return quick_eval(model, val, vocab, n=96)

    train(
        task,
        st.train,
        out,
        resume=resume,
        show_progress=progress,
        validate=validate,
        val_every=st.val_every,
    )
    import os

    if int(os.environ.get("RANK", "0")) == 0:
        n_params = sum(p.numel() for p in decoder.parameters())
        weights = (str(backbone_dir(cfg) / "sim_backbone.pt") if cfg.backbone.name == "sim"
                   else cfg.backbone.weights)  # fmt: skip
        save_decoder(
            decoder,
            out / DECODER_FILE,
            st.config,
            str(weights),
            {
                "overrides": dict(st.overrides),
                "params": n_params,
                "backbone_name": cfg.backbone.name,
            },  # fmt: skip
        )
        m = quick_eval(decoder.eval(), val, vocab, n=200)
        (out / "metrics.json").write_text(json.dumps({"params": n_params, **m}, indent=1))
    return out / DECODER_FILE
