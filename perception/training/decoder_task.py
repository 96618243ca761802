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
from typing import NamedTuple

import numpy as np
import torch

from perception.training.cache import FeatureCache, load_backbone_net
from perception.training.matching import matched_loss, to_frame
from perception.training.pixel_features import pixel_channels, pixel_position_features
from perception.training.queries import sample_query

DECODER_FILE = "gasa_decoder.pt"


@torch.no_grad()
def condition_views(net, cache: FeatureCache, s: int, views, pooled: torch.Tensor):
    """Frozen FiLM conditioning of cached views: memory (N, L, D), pixel_embed (N, Dp, h, w),
    backbone mask logits (N, h, w), presence logits (N,)."""
    f8 = torch.from_numpy(np.ascontiguousarray(cache.a["f8"][s][list(views)])).float()
    d2 = torch.from_numpy(np.ascontiguousarray(cache.a["d2"][s][list(views)])).float()
    o = net.condition({"f8": f8, "d2": d2}, pooled.reshape(1, -1))
    return o.memory, o.pixel_embed, o.mask_logits, o.presence_logit


@torch.no_grad()
def text_tokens(net, text_cache, phrases: list[str]):
    """(B, T, D) projected text tokens and (B, T) padding mask."""
    tok, pad = text_cache.tokens(phrases)
    return net.text_proj(tok), pad


def pixel_inputs(pix: torch.Tensor, points_m, valid, pixel_pos: int, mask_logits=None):
    """The decoder's pixel embeddings (N, pix_dim, h, w) from the backbone's (N, Dp, h, w):
    pixel_pos 0: unchanged; 1: + the positional channels of pixel_features.py (points_m
    (N, h, w, 3), valid (N, h, w)); 2: + the backbone's own mask logit (mask_logits (N, h, w),
    a text-conditioned mask prior the queries can refine) + the positional channels."""
    if not pixel_pos:
        return pix
    feats = pixel_position_features(torch.as_tensor(points_m), torch.as_tensor(valid))
    if pixel_pos == 2:
        return torch.cat([pix, mask_logits[:, None].to(pix.dtype), feats], dim=1)
    return torch.cat([pix, feats], dim=1)


def uses_pixel_pos(decoder, net) -> int:
    """Which pixel inputs the decoder was built for (see pixel_inputs), from its pix_dim."""
    extra = decoder.cfg.pix_dim - net.cfg.d_pix
    modes = {0: 0, pixel_channels(): 1, pixel_channels() + 1: 2}
    if extra not in modes:
        raise ValueError(
            f"decoder pix_dim {decoder.cfg.pix_dim} must be the backbone's d_pix "
            f"{net.cfg.d_pix} + 0, {pixel_channels()} (positional) or {pixel_channels() + 1} "
            f"(mask prior + positional) channels"
        )
    return modes[extra]


class DecoderBatch(NamedTuple):
    """kw: the decoder's keyword inputs; masks: B tensors (K_b, N, h, w) of the phrase's
    instances; centers: B tensors (K_b, 3) [m]; primary: (B,) commanded instance (-1 absent);
    backbone: B pairs (presence logits (N,), mask logits (N, h, w)) of the frozen backbone."""

    kw: dict
    masks: list
    centers: list
    primary: torch.Tensor
    backbone: list


def build_inputs(
    net, cache: FeatureCache, text_cache, items, frame_aug_flags, pixel_pos=0
) -> DecoderBatch:
    """items: (scene, views, QuerySpec) triples -> decoder kwargs + GT lists."""
    mems, pixs, poss, vals, masks, cents, bbs = [], [], [], [], [], [], []
    for (s, views, q), cam in zip(items, frame_aug_flags, strict=True):
        mem, pix, mlog, pres = condition_views(
            net, cache, s, views, text_cache.pooled([q.target_phrase])
        )
        pos = np.asarray(cache.a["pos"][s][list(views)], np.float64)
        centers = np.asarray(
            [cache.objects_raw[s]["center_m"][k] for k in q.positives], np.float64
        ).reshape(-1, 3)
        ppos = np.asarray(cache.a["pix_pos"][s][list(views)], np.float64) if pixel_pos else None
        if cam:
            T0 = np.asarray(cache.a["T_world_cam"][s][views[0]])
            pos, centers = to_frame(T0, pos), to_frame(T0, centers)
            ppos = to_frame(T0, ppos) if pixel_pos else None
        if pixel_pos:
            pval = np.asarray(cache.a["pix_valid"][s][list(views)])
            pix = pixel_inputs(
                pix, torch.from_numpy(ppos).float(), torch.from_numpy(pval), pixel_pos, mlog
            )
        lab = np.asarray(cache.a["label2"][s][list(views)])
        m = (
            np.stack([lab == k + 1 for k in q.positives])
            if q.positives
            else np.zeros((0, *lab.shape), bool)
        )
        bbs.append((pres, mlog))
        mems.append(mem)
        pixs.append(pix)
        poss.append(torch.from_numpy(pos).float())
        vals.append(torch.from_numpy(np.asarray(cache.a["pos_valid"][s][list(views)])))
        masks.append(torch.from_numpy(m.astype(np.float32)))
        cents.append(torch.from_numpy(centers).float())
    text, pad = text_tokens(net, text_cache, [it[2].target_phrase for it in items])
    kw = {
        "memory": torch.stack(mems),
        "positions": torch.stack(poss),
        "text": text,
        "pixel_embeddings": torch.stack(pixs),
        "qualifier_index": torch.tensor([it[2].qualifier_index for it in items]),
        "position_valid": torch.stack(vals),
        "text_padding_mask": pad,
    }
    primary = torch.tensor(
        [q.positives.index(q.primary) if q.primary is not None else -1 for _, _, q in items]
    )
    return DecoderBatch(kw, masks, cents, primary, bbs)


class DecoderTask:
    """loop.Task over a FeatureCache."""

    def __init__(
        self,
        decoder,
        net,
        cache: FeatureCache,
        text_cache,
        vocab,
        batch_size: int,
        n_views: int,
        frame_aug: float,
        seed: int,
    ):
        self.model = decoder
        self.net, self.cache, self.text, self.vocab = net, cache, text_cache, vocab
        self.batch_size, self.n_views, self.frame_aug, self.seed = (
            batch_size,
            n_views,
            frame_aug,
            seed,
        )
        self.cross_view = decoder.cfg.mode == "cross_view"
        self.pixel_pos = uses_pixel_pos(decoder, net)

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
        return build_inputs(self.net, self.cache, self.text, items, flags, self.pixel_pos)

    def loss(self, model, batch):
        out = model(**batch.kw)
        return matched_loss(
            out,
            batch.masks,
            batch.centers,
            batch.primary,
            batch.kw["qualifier_index"],
            self.cross_view,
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


def train_decoder(cfg, resume: bool, progress: bool) -> Path:
    from perception.modeling.build import build_decoder
    from perception.training.loop import train
    from perception.training.textcache import TextCache
    from perception.training.vocab import load_vocabulary

    st = cfg.decoder
    base = cfg.base or cfg.out
    out = cfg.out / "decoder"
    vocab = load_vocabulary()
    text = TextCache.load_or_build(base / "text_cache.pt", vocab)
    bb_path = base / "pretrain" / "sim_backbone.pt"
    net = load_backbone_net(bb_path)
    cache = FeatureCache(base / "cache" / "train")
    val = FeatureCache(base / "cache" / "val")
    torch.manual_seed(st.train.seed)
    decoder = build_decoder(st.config, **st.overrides)
    task = DecoderTask(
        decoder, net, cache, text, vocab, st.batch_size, st.n_views, st.frame_aug, st.train.seed
    )

    def validate(model):
        from perception.training.quick_eval import quick_eval

        return quick_eval(model, net, val, text, vocab, n=96)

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
        save_decoder(
            decoder,
            out / DECODER_FILE,
            st.config,
            str(bb_path),
            {"overrides": dict(st.overrides), "params": n_params},
        )
        from perception.training.quick_eval import quick_eval

        m = quick_eval(decoder.eval(), net, val, text, vocab, n=200)
        (out / "metrics.json").write_text(json.dumps({"params": n_params, **m}, indent=1))
    return out / DECODER_FILE


def decoder_pixel_embeddings(net, decoder, pixel_embed, points_m, valid):
    """What a Localizer passes as ``pixel_embeddings`` to a decoder from this training area.

    net: the SimBackboneNet (``SimBackbone.net``); pixel_embed: (N, Dp, h, w) from
    ``condition``; points_m (N, H, W, 3) [m] and valid (N, H, W) at image resolution (the
    geometry provider's frame). Returns (N, decoder.cfg.pix_dim, h, w): the embeddings alone,
    or with the positional channels, or with the backbone's mask logit and them (pixel_inputs),
    as the decoder's pix_dim says."""
    mode = uses_pixel_pos(decoder, net)
    if mode == 0:
        return pixel_embed
    pts, ok = torch.nan_to_num(torch.as_tensor(points_m)), torch.as_tensor(valid)
    s = pts.shape[1] // pixel_embed.shape[-2]  # stride of the pixel embeddings (2)
    pts, ok = pts[:, s // 2 :: s, s // 2 :: s].float(), ok[:, s // 2 :: s, s // 2 :: s]
    with torch.no_grad():
        mlog = net.mask_head(pixel_embed)[:, 0] if mode == 2 else None
    return pixel_inputs(pixel_embed, pts, ok, mode, mlog)
