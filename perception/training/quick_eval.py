"""A fast validation metric logged during decoder training (the full protocol is eval.py):
on fixed val samples over the 4 rig views, the top-score query's mask IoU with the commanded
instance (predicted) and the best query's (oracle), at mask resolution, and absent rejection."""

from __future__ import annotations

import numpy as np
import torch

from perception.training.decoder_inputs import build_inputs, uses_pixel_pos
from perception.training.matching import hard_iou
from perception.training.queries import sample_query


@torch.no_grad()
def quick_eval(decoder, feats, vocab, n: int = 96, seed: int = 7, views=(0, 1, 2, 3)) -> dict:
    """feats: a features.FeatureSource over the val cache."""
    cache = feats.cache
    rng = np.random.default_rng(seed)
    items = []
    while len(items) < n:
        s = int(rng.integers(cache.n_scenes))
        q = sample_query(cache.objects(s, views), vocab, "val", rng)
        if q is not None:
            items.append((s, list(views), q))
    was = decoder.training
    decoder.eval()
    pred, orac, absent_ok, present_ok = [], [], [], []
    for i in range(0, n, 8):
        chunk = items[i : i + 8]
        pp = uses_pixel_pos(decoder, feats.d_pix)
        batch = build_inputs(feats, chunk, [False] * len(chunk), pp)
        masks, primary = batch.masks, batch.primary
        out = decoder(**batch.kw)
        B, N, Q, H, W = out.mask_logits.shape
        for b in range(B):
            found = bool(out.presence_logit[b].sigmoid().mean() > 0.5)
            if int(primary[b]) < 0:
                absent_ok.append(not found)
                continue
            present_ok.append(found)
            gt = masks[b][int(primary[b])].reshape(N, H * W)
            lg = out.mask_logits[b].reshape(N, Q, H * W)
            iou = hard_iou(lg, gt[:, None])  # (N, Q)
            vis = gt.sum(-1) > 0
            top = out.scores[b].argmax(-1)  # (N,)
            pred += iou[torch.arange(N), top][vis].tolist()
            orac += iou.amax(-1)[vis].tolist()
    decoder.train(was)
    return {
        "miou_top": float(np.mean(pred)),
        "miou_oracle": float(np.mean(orac)),
        "absent_reject": float(np.mean(absent_ok)) if absent_ok else float("nan"),
        "present_found": float(np.mean(present_ok)),
    }
