"""Multi-instance matching loss for the GASA decoder (DETR-style, on the paper's loss terms).

Why not the single-positive ``perception.losses.total_loss``: the Localizer resolves qualifiers
and relations geometrically over 3D-merged candidates, so the Q queries must propose EVERY
instance the target phrase names (both red mugs), each with a confidence that ranks it. So in each
view (per_view mode; one assignment per sample over all views in cross_view mode) the Q queries
are matched one-to-one to the visible instances of the phrase by Hungarian matching on
BCE + Dice cost. Matched queries get focal + dice and centroid losses. The align and contrastive
ranking losses rank the confidences by a quality u per query:
- ``quality="matched"`` (the first recipe): u is the matched instance's IoU, 0 for an unmatched
  query, rank by u over all Q. Measured (benchmarks/decoder_diagnosis.py): the confidences
  barely rank (AUC 0.59) and cover half the instances, because a query's target depends on which
  of several near-identical queries the matching picked that step, not on its own mask;
- ``quality="every_query"``: u is each query's own IoU with the named instance it covers best,
  its rank counted among the queries on that instance (each instance's best query has rank 0, a
  duplicate is discounted by exp(-r / tau)), so confidence reads "my mask is one named object";
  duplicates (and partial masks) are what the Localizer's ``duplicate_iou`` and
  ``duplicate_cover`` merge.
With a qualifier embedding (index > 0) the non-commanded instances' u is scaled by
``other_scale``, so the commanded instance ranks first while the others stay proposed. Presence:
is any instance of the phrase visible in the view. Paper default weights (LossWeights); no sheaf
term (see README).
"""

from __future__ import annotations

from dataclasses import asdict

import numpy as np
import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment

from perception.losses import (
    LossWeights,
    align_loss,
    centroid_loss,
    contrastive_ranking_loss,
    dice_loss,
    focal_loss,
    presence_loss,
)

MIN_PIXELS = 2  # an instance with fewer mask-resolution pixels in a view is not a target there
QUALITIES = ("matched", "every_query")


def match_cost(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """logits (Q, P), targets (K, P) {0,1} -> (Q, K) cost = mean BCE + (1 - soft Dice)."""
    p = logits.sigmoid()
    bce = (F.softplus(logits).sum(1, keepdim=True) - logits @ targets.T) / logits.shape[1]
    dice = 1 - (2 * p @ targets.T + 1) / (p.sum(1, keepdim=True) + targets.sum(1)[None] + 1)
    return bce + dice


def hard_iou(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """logits (..., P), target (..., P) -> IoU of logit > 0 with target."""
    pred = (logits > 0).to(target.dtype)
    inter = (pred * target).sum(-1)
    union = (pred + target - pred * target).sum(-1)
    return inter / union.clamp_min(1.0)


def matched_loss(
    out,
    gt_masks,
    gt_centers,
    primary_k,
    qualifier_index,
    cross_view=False,
    weights: LossWeights | None = None,
    other_scale: float = 0.3,
    quality: str = "matched",
):
    """out: DecoderOutput (mask_logits (B, N, Q, H, W) ...). gt_masks: B tensors (K_b, N, H, W);
    gt_centers: B tensors (K_b, 3) [m] in the positions' frame; primary_k: (B,) commanded
    instance index (-1 absent); qualifier_index: (B,); quality: one of QUALITIES (module
    docstring). Returns (total, parts as floats)."""
    if quality not in QUALITIES:
        raise ValueError(f"quality {quality!r}; allowed: {QUALITIES}")
    logits = out.mask_logits
    B, N, Q, H, W = logits.shape
    det = logits.detach().reshape(B, N, Q, H * W)
    # pass 1 (no grad): assignments as flat index lists, so pass 2 gathers once (per-pair
    # indexing would allocate a full-size gradient for every pair)
    pb, pn, pq, tgt_rows, cen_rows = [], [], [], [], []
    row_b, row_n, u_rows, r_rows = [], [], [], []
    presence_t = torch.zeros(B, N)
    with torch.no_grad():
        for b in range(B):
            masks = gt_masks[b].to(logits.dtype).reshape(-1, N, H * W)  # (K, N, P)
            K = masks.shape[0]
            vis = masks.sum(-1) >= MIN_PIXELS  # (K, N)
            if K:
                presence_t[b] = vis.any(0).to(presence_t.dtype)
            scale = torch.ones(K)
            if int(qualifier_index[b]) > 0 and K > 1:
                scale[:] = other_scale
                scale[int(primary_k[b])] = 1.0
            groups = [[n] for n in range(N)] if not cross_view else [list(range(N))]
            for views in groups:
                u = torch.zeros(Q)
                ks = [k for k in range(K) if vis[k, views].any()]
                if ks:
                    cost = torch.zeros(Q, len(ks))
                    for n in views:
                        c = match_cost(det[b, n], masks[ks, n])
                        cost += c * vis[ks, n].to(c.dtype)[None]
                    qi, ki = linear_sum_assignment(cost.numpy())
                    for q, kk in zip(qi.tolist(), ki.tolist(), strict=True):
                        k = ks[kk]
                        vv = [n for n in views if vis[k, n]]
                        pb += [b] * len(vv)
                        pn += vv
                        pq += [q] * len(vv)
                        tgt_rows.append(masks[k, vv])
                        cen_rows.append(gt_centers[b][k].to(logits.dtype).expand(len(vv), 3))
                        u[q] = hard_iou(det[b, vv, q], masks[k, vv]).mean() * scale[k]
                rank = None
                if quality == "every_query" and ks:
                    u, rank = _own_quality(det[b], masks, vis, ks, views, scale)
                row_b.append(b)
                row_n.append(views[0])
                u_rows.append(u)
                r_rows.append(rank)
    parts: dict[str, torch.Tensor] = {}
    zero = logits.new_zeros(())
    if pb:
        ib, iN, iq = (torch.tensor(x) for x in (pb, pn, pq))
        pl = logits[ib, iN, iq].reshape(len(pb), H * W)
        pt = torch.cat(tgt_rows)
        parts["focal"] = focal_loss(pl, pt)
        parts["dice"] = dice_loss(pl.view(-1, H, W), pt.view(-1, H, W))
        parts["centroid"] = centroid_loss(out.centroid[ib, iN, iq], torch.cat(cen_rows))
    else:
        parts["focal"] = parts["dice"] = parts["centroid"] = zero
    S = out.scores[torch.tensor(row_b), torch.tensor(row_n)]
    U = torch.stack(u_rows).to(logits.dtype)
    R = None
    if quality == "every_query":
        Q_ = U.shape[1]
        R = torch.stack([r if r is not None else torch.arange(Q_) for r in r_rows])
    parts["align"] = align_loss(S, U, rank=R)
    parts["contrastive"] = contrastive_ranking_loss(S, U)
    pres_logit = out.presence_logit if not cross_view else out.presence_logit[:, :1]
    pres_tgt = presence_t if not cross_view else presence_t.amax(1, keepdim=True)
    parts["presence"] = presence_loss(pres_logit.reshape(-1), pres_tgt.reshape(-1))
    w = asdict(weights or LossWeights())
    total = sum(w[k] * v for k, v in parts.items())
    return total, {k: float(v.detach()) for k, v in parts.items()}


def _own_quality(det, masks, vis, ks, views, scale):
    """Each query's IoU with the named instance it covers best (mean over the group's views
    where that instance is visible, times its scale) and its rank among the queries on the same
    instance. det (N, Q, P) logits; masks (K, N, P); vis (K, N). Returns u (Q,), rank (Q,)."""
    per_k = []
    for k in ks:
        vv = [n for n in views if vis[k, n]]
        per_k.append(hard_iou(det[vv], masks[k, vv][:, None]).mean(0) * scale[k])  # (Q,)
    iou = torch.stack(per_k)  # (K', Q)
    u, best = iou.max(0)
    rank = torch.zeros(u.shape[0], dtype=torch.long)
    for kk in range(len(ks)):
        on = torch.nonzero(best == kk).flatten()
        order = on[u[on].argsort(descending=True)]
        rank[order] = torch.arange(len(order))
    return u, rank


def to_frame(T_world_frame: np.ndarray, p_world: np.ndarray) -> np.ndarray:
    """Points (..., 3) from the world into the frame whose pose is T_world_frame (4, 4)."""
    R, t = T_world_frame[:3, :3], T_world_frame[:3, 3]
    return (p_world - t) @ R
