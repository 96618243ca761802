"""The decoder's inputs on the training side: a batch of cached multi-view samples and their
GT-aware queries, conditioned through the frozen backbone of a ``features.FeatureSource`` (no
grad), as the decoder, the quick evaluation and the presence calibration take them."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch

from perception.modeling.pixel_inputs import pixel_input_mode, pixel_inputs
from perception.training.features import FeatureSource
from perception.training.matching import to_frame


def uses_pixel_pos(decoder, d_pix: int) -> int:
    """Which pixel inputs the decoder was built for (modeling.pixel_inputs), from its pix_dim
    and the backbone's pixel-embedding channels d_pix."""
    return pixel_input_mode(decoder.cfg.pix_dim, d_pix)


def _pad_text(tokens: list[torch.Tensor], pads: list[torch.Tensor]):
    """B (T_b, D) text tokens and (T_b,) padding masks -> (B, T, D), (B, T) padded at the end."""
    T = max(t.shape[0] for t in tokens)
    text = torch.zeros(len(tokens), T, tokens[0].shape[1])
    pad = torch.ones(len(tokens), T, dtype=torch.bool)
    for b, (t, p) in enumerate(zip(tokens, pads, strict=True)):
        text[b, : t.shape[0]], pad[b, : t.shape[0]] = t, p
    return text, pad


class DecoderBatch(NamedTuple):
    """kw: the decoder's keyword inputs; masks: B tensors (K_b, N, h, w) of the phrase's
    instances; centers: B tensors (K_b, 3) [m]; primary: (B,) commanded instance (-1 absent);
    backbone: B pairs (presence logits (N,), mask logits (N, h, w)) of the frozen backbone."""

    kw: dict
    masks: list
    centers: list
    primary: torch.Tensor
    backbone: list


@torch.no_grad()
def build_inputs(feats: FeatureSource, items, frame_aug_flags, pixel_pos=0) -> DecoderBatch:
    """items: (scene, views, QuerySpec) triples -> decoder kwargs + GT lists, each phrase
    conditioned through ``feats``' frozen backbone."""
    cache = feats.cache
    mems, pixs, poss, vals, masks, cents, bbs, toks, pads = [], [], [], [], [], [], [], [], []
    for (s, views, q), cam in zip(items, frame_aug_flags, strict=True):
        c = feats.condition(s, views, q.target_phrase)
        mem, pix, mlog, pres = c.memory, c.pixel_embed, c.mask_logits, c.presence_logit
        toks.append(c.text_tokens)
        pads.append(c.text_padding_mask)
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
    text, pad = _pad_text(toks, pads)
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
