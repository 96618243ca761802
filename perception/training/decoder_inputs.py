"""The decoder's inputs on the training side: a batch of cached multi-view samples and their
GT-aware queries, conditioned through the frozen backbone (no grad), as the decoder and the
quick evaluation and the presence calibration take them."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from perception.modeling.pixel_inputs import pixel_input_mode, pixel_inputs
from perception.training.cache import FeatureCache
from perception.training.matching import to_frame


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


def uses_pixel_pos(decoder, net) -> int:
    """Which pixel inputs the decoder was built for (modeling.pixel_inputs), from its pix_dim."""
    return pixel_input_mode(decoder.cfg.pix_dim, net.cfg.d_pix)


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
