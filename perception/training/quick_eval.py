"""The validation metrics logged during decoder training (the full protocol is eval.py), on fixed
val samples over the 4 rig views: the decoder's Q queries scored as a detector of the instances
the phrase names, per view, at mask resolution (greedy by confidence, IoU >= 0.5).

- ``miou_top`` / ``miou_oracle``: the top-score query's and the best query's IoU with the
  commanded instance (for a plain phrase over two mugs the commanded one is a coin toss, so
  the gap between them overstates a selection failure); ``top_phrase_iou`` /
  ``oracle_phrase_iou``: the same against the named instance each query covers best;
- ``recall_conf``: share of the visible named instances a confident query (sigmoid(score) >=
  0.3, the Localizer's member threshold) covers; ``recall_oracle``: that any query covers;
- ``confident_per_view``, ``dup_per_view`` (confident queries on an instance a higher-scored one
  already covers: the Localizer's ``duplicate_iou`` merges them), ``fp_per_view`` (confident
  queries on no named instance), ``confident_per_absent_view``;
- ``score_auc``: how well the confidence ranks each instance's best query above the other
  queries (0.5: no better than chance);
- ``absent_reject`` / ``present_found``: the presence head at 0.5; ``presence_auc`` of the head
  and ``presence_auc_mask_max`` of the backbone's ``mask_max`` rule, present against absent.
"""

from __future__ import annotations

import numpy as np
import torch

from perception.presence import MASK_LOGIT_SCALE
from perception.training.decoder_inputs import build_inputs, uses_pixel_pos
from perception.training.matching import MIN_PIXELS, hard_iou
from perception.training.queries import sample_query

CONF = 0.3  # perception.instances.InstanceConfig.score_threshold
HIT_IOU = 0.5


def auc(pos, neg) -> float:
    """P(a positive scores above a negative), ties count half (Mann-Whitney U / n_pos n_neg)."""
    if len(pos) == 0 or len(neg) == 0:
        return float("nan")
    p, n = np.sort(np.asarray(pos, float)), np.sort(np.asarray(neg, float))
    below = np.searchsorted(n, p, side="left")
    ties = np.searchsorted(n, p, side="right") - below
    return float((below + 0.5 * ties).sum() / (len(p) * len(n)))


def view_stats(iou: np.ndarray, prob: np.ndarray, vis: np.ndarray) -> dict:
    """One view: iou (Q, K) of each query with each named instance, prob (Q,) confidences,
    vis (K,) bool instances visible in the view -> counts and the scores of each instance's
    best query (pos) and of the other queries (neg)."""
    ks = np.flatnonzero(vis)
    covered: set[int] = set()
    dup = fp = 0
    for q in np.argsort(-prob, kind="stable"):
        if prob[q] < CONF:
            break
        k = int(ks[np.argmax(iou[q, ks])]) if len(ks) else -1
        if k < 0 or iou[q, k] < HIT_IOU:
            fp += 1
        elif k in covered:
            dup += 1
        else:
            covered.add(k)
    best = [int(np.argmax(iou[:, k])) for k in ks if iou[:, k].max() >= HIT_IOU]
    label = np.zeros(len(prob), bool)
    label[best] = True
    return {"visible": len(ks), "covered_conf": len(covered), "covered_oracle": len(best),
            "confident": int((prob >= CONF).sum()), "dup": dup, "fp": fp,
            "pos": prob[label].tolist(), "neg": prob[~label].tolist()}  # fmt: skip


def sample_items(cache, vocab, n: int, seed: int, views=(0, 1, 2, 3)) -> list:
    """n (scene, views, QuerySpec) val samples, fixed by seed."""
    rng = np.random.default_rng(seed)
    items = []
    while len(items) < n:
        s = int(rng.integers(cache.n_scenes))
        q = sample_query(cache.objects(s, views), vocab, "val", rng)
        if q is not None:
            items.append((s, list(views), q))
    return items


@torch.no_grad()
def quick_eval(decoder, feats, vocab, n: int = 96, seed: int = 7, views=(0, 1, 2, 3)) -> dict:
    """feats: a features.FeatureSource over the val cache. The metrics of the module docstring."""
    items = sample_items(feats.cache, vocab, n, seed, views)
    was = decoder.training
    decoder.eval()
    pp = uses_pixel_pos(decoder, feats.d_pix)
    acc: dict[str, list] = {k: [] for k in ("top", "orac", "ptop", "porac", "absent", "present")}
    stats, pres, mmax = [], ([], []), ([], [])
    for i in range(0, n, 8):
        chunk = items[i : i + 8]
        batch = build_inputs(feats, chunk, [False] * len(chunk), pp)
        out = decoder(**batch.kw)
        B, N, Q, H, W = out.mask_logits.shape
        for b in range(B):
            k0 = int(batch.primary[b])
            p_head = float(out.presence_logit[b].sigmoid().mean())
            p_mask = float(torch.sigmoid(batch.backbone[b][1].amax().double() * MASK_LOGIT_SCALE))
            pres[k0 < 0].append(p_head)
            mmax[k0 < 0].append(p_mask)
            prob = out.scores[b].sigmoid().numpy()  # (N, Q)
            if k0 < 0:
                acc["absent"].append(p_head <= 0.5)
                stats += [view_stats(np.zeros((Q, 0)), prob[v], np.zeros(0, bool))
                          for v in range(N)]  # fmt: skip
                continue
            acc["present"].append(p_head > 0.5)
            gt = batch.masks[b].reshape(-1, N, H * W).transpose(0, 1)  # (N, K, P)
            lg = out.mask_logits[b].reshape(N, Q, 1, H * W)
            iou = hard_iou(lg, gt[:, None]).numpy()  # (N, Q, K)
            vis = (gt.sum(-1) >= MIN_PIXELS).numpy()  # (N, K)
            for v in np.flatnonzero(vis.any(1)):
                stats.append(view_stats(iou[v], prob[v], vis[v]))
                top = int(np.argmax(prob[v]))
                acc["ptop"].append(float(iou[v, top, vis[v]].max()))
                acc["porac"].append(float(iou[v][:, vis[v]].max()))
                if gt[v, k0].sum() > 0:
                    acc["top"].append(float(iou[v, top, k0]))
                    acc["orac"].append(float(iou[v, :, k0].max()))
    decoder.train(was)
    seen = [s for s in stats if s["visible"]]
    empty = [s for s in stats if not s["visible"]]
    n_vis = max(1, sum(s["visible"] for s in seen))

    def mean(x) -> float:
        return float(np.mean(x)) if len(x) else float("nan")

    return {
        "miou_top": mean(acc["top"]),
        "miou_oracle": mean(acc["orac"]),
        "top_phrase_iou": mean(acc["ptop"]),
        "oracle_phrase_iou": mean(acc["porac"]),
        "recall_conf": sum(s["covered_conf"] for s in seen) / n_vis,
        "recall_oracle": sum(s["covered_oracle"] for s in seen) / n_vis,
        "confident_per_view": mean([s["confident"] for s in seen]),
        "dup_per_view": mean([s["dup"] for s in seen]),
        "fp_per_view": mean([s["fp"] for s in seen]),
        "confident_per_absent_view": mean([s["confident"] for s in empty]),
        "score_auc": auc([x for s in seen for x in s["pos"]], [x for s in seen for x in s["neg"]]),
        "absent_reject": mean(acc["absent"]),
        "present_found": mean(acc["present"]),
        "presence_auc": auc(pres[0], pres[1]),
        "presence_auc_mask_max": auc(mmax[0], mmax[1]),
    }
