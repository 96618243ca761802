"""Training losses of the paper (appendix "Loss Function Details"), as pure functions.

Shapes: B batch, N views, Q queries, H x W mask resolution, P sampled pixels per view.
Probabilities are sigmoid(logits). All means are plain means over the stated elements.

Matching is Hungarian-free (one ground-truth instance per sample, as the paper): in each view the
query with the best IoU against the ground truth is the positive; focal + dice and the centroid
loss use it, align + contrastive rank all queries by their IoU.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import NamedTuple

import torch
import torch.nn.functional as F


def focal_loss(
    logits: torch.Tensor, target: torch.Tensor, alpha: float = 0.75, gamma: float = 2.0
) -> torch.Tensor:
    """Sigmoid focal loss -alpha_t (1 - p_t)^gamma log(p_t), mean over all elements.
    logits, target: same shape (target in {0, 1}); alpha weights the foreground."""
    p = logits.sigmoid()
    ce = F.binary_cross_entropy_with_logits(logits, target, reduction="none")
    p_t = p * target + (1 - p) * (1 - target)
    alpha_t = alpha * target + (1 - alpha) * (1 - target)
    return (alpha_t * (1 - p_t) ** gamma * ce).mean()


def dice_loss(logits: torch.Tensor, target: torch.Tensor, eps: float = 1.0) -> torch.Tensor:
    """1 - (2 sum p m + eps) / (sum p + sum m + eps) per mask, mean over masks.
    logits, target: (M, H, W) (any leading shape M, last two dims summed)."""
    p = logits.sigmoid().flatten(-2)
    m = target.flatten(-2)
    dice = (2 * (p * m).sum(-1) + eps) / (p.sum(-1) + m.sum(-1) + eps)
    return (1 - dice).mean()


def mask_iou(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """IoU of the binarised masks (logit > 0) with the target. logits (..., H, W),
    target (..., H, W) broadcastable -> (...,). 0 when both are empty."""
    pred = (logits > 0).to(target.dtype)
    inter = (pred * target).flatten(-2).sum(-1)
    union = (pred + target - pred * target).flatten(-2).sum(-1)
    return inter / union.clamp_min(1.0)


def align_loss(
    score_logits: torch.Tensor,
    iou: torch.Tensor,
    alpha: float = 0.5,
    tau: float = 2.0,
    gamma: float = 2.0,
    rank: torch.Tensor | None = None,
) -> torch.Tensor:
    """IoU-aware focal loss on query confidences with the rank-aware soft target
    t = exp(-r / tau) * p^alpha * u^(1 - alpha), p = sigmoid(score) (detached in t), u = IoU,
    r = 0-based rank of the query by IoU (best = 0), or the given ``rank``. Loss
    -t (1 - p)^gamma log p - (1 - t) p^gamma log(1 - p), mean over queries.
    score_logits, iou, rank: (M, Q)."""
    p = score_logits.sigmoid()
    if rank is None:
        order = iou.argsort(dim=-1, descending=True)
        rank = torch.empty_like(order)
        rank.scatter_(-1, order, torch.arange(iou.shape[-1], device=iou.device).expand_as(order))
    t = torch.exp(-rank.to(p.dtype) / tau) * p.detach() ** alpha * iou.clamp_min(0) ** (1 - alpha)
    log_p = F.logsigmoid(score_logits)
    log_1mp = F.logsigmoid(-score_logits)
    loss = -t * (1 - p) ** gamma * log_p - (1 - t) * p**gamma * log_1mp
    return loss.mean()


def contrastive_ranking_loss(
    score_logits: torch.Tensor, iou: torch.Tensor, margin: float = 0.5
) -> torch.Tensor:
    """mean over pairs (i, j) with u_i > u_j of max(0, margin - (s_i - s_j)); s = score logits.
    (The paper writes a sum; the mean keeps the weight independent of Q.) (M, Q) inputs;
    0 when no pair is ordered."""
    s_diff = score_logits[..., :, None] - score_logits[..., None, :]  # s_i - s_j
    ordered = (iou[..., :, None] > iou[..., None, :]).to(score_logits.dtype)
    hinge = (margin - s_diff).clamp_min(0) * ordered
    return hinge.sum() / ordered.sum().clamp_min(1.0)


def centroid_loss(
    pred_m: torch.Tensor, target_m: torch.Tensor, beta_m: float = 0.05
) -> torch.Tensor:
    """Smooth-L1 on 3D centroids [m], mean over coordinates. pred, target (M, 3).
    beta_m: the L2-to-L1 switch [m]; 0.05 m so cm-level errors still get a useful gradient."""
    return F.smooth_l1_loss(pred_m, target_m, beta=beta_m)


def presence_loss(presence_logit: torch.Tensor, present: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy, mean. presence_logit (M,), present (M,) in {0, 1}."""
    return F.binary_cross_entropy_with_logits(presence_logit, present.to(presence_logit.dtype))


def sheaf_loss(
    mask_logits: torch.Tensor, points_m: torch.Tensor, valid: torch.Tensor, radius_m: float = 0.05
) -> torch.Tensor:
    """Cross-view consistency: over all pixel pairs (u_i in view i, u_j in view j, i < j) whose 3D
    points are closer than radius_m, the mean of (sigma(M_i(u_i)) - sigma(M_j(u_j)))^2.
    mask_logits (B, N, P); points_m (B, N, P, 3) [m]; valid (B, N, P) bool. 0 without pairs."""
    p = mask_logits.sigmoid()
    B, N, P = p.shape
    total = p.new_zeros(())
    count = p.new_zeros(())
    for i in range(N):
        for j in range(i + 1, N):
            close = torch.cdist(points_m[:, i], points_m[:, j]) < radius_m  # (B, P, P)
            close = close & valid[:, i, :, None] & valid[:, j, None, :]
            diff2 = (p[:, i, :, None] - p[:, j, None, :]) ** 2
            total = total + (diff2 * close).sum()
            count = count + close.sum()
    return total / count.clamp_min(1.0)


@dataclass(frozen=True)
class LossWeights:
    """Default weights (paper appendix). All must be >= 0."""

    focal: float = 2.0
    dice: float = 0.5
    align: float = 1.0
    contrastive: float = 0.3
    centroid: float = 0.5
    presence: float = 0.5
    sheaf: float = 0.1

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if not value >= 0:
                raise ValueError(f"LossWeights.{name} must be >= 0, got {value}")


class LossTargets(NamedTuple):
    """gt_masks: (B, N, H, W) {0, 1} target instance per view (at mask-logit resolution);
    centroid_m: (B, 3) [m] true object centre; present: (B,) {0, 1} object in the scene;
    points_m: (B, N, H, W, 3) [m] world points at mask resolution, optional (sheaf loss);
    points_valid: (B, N, H, W) bool, optional."""

    gt_masks: torch.Tensor
    centroid_m: torch.Tensor
    present: torch.Tensor
    points_m: torch.Tensor | None = None
    points_valid: torch.Tensor | None = None


def total_loss(
    outputs,
    targets: LossTargets,
    weights: LossWeights = LossWeights(),
    match_per_view: bool = True,
    sheaf_stride: int = 4,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """Weighted sum of all losses and the dict of (unweighted) parts.

    outputs: a DecoderOutput (mask_logits (B, N, Q, H, W), scores (B, N, Q),
    presence_logit (B, N), centroid (B, N, Q, 3)). Seg / rank / centroid terms use the views
    where the target is visible in samples where it is present. match_per_view: choose the
    positive query per view (per_view mode); False picks one query per sample by mean IoU over
    views (cross_view mode). Presence target: visible in that view (per view) or present
    (cross view). sheaf_stride subsamples pixels (every k-th row/column) for the sheaf term.
    """
    logits, scores = outputs.mask_logits, outputs.scores
    B, N, Q, H, W = logits.shape
    gt = targets.gt_masks.to(logits.dtype)
    if gt.shape != (B, N, H, W):
        raise ValueError(f"gt_masks must be {(B, N, H, W)}, got {tuple(gt.shape)}")
    visible = (gt.flatten(-2).sum(-1) > 0) & targets.present.bool()[:, None]  # (B, N)
    with torch.no_grad():
        iou = mask_iou(logits, gt[:, :, None])  # (B, N, Q)
        if match_per_view:
            best = iou.argmax(-1)  # (B, N)
        else:
            best = iou.mean(1).argmax(-1)[:, None].expand(B, N)
    idx = best[..., None, None, None].expand(B, N, 1, H, W)
    pos_logits = logits.gather(2, idx).squeeze(2)  # (B, N, H, W)
    # a zero that keeps every head in the graph (DDP needs all parameters used); +0.0, not -0.0
    zero = (logits.sum() + scores.sum() + outputs.centroid.sum()) * 0.0 + 0.0
    parts: dict[str, torch.Tensor] = {}
    if visible.any():
        parts["focal"] = focal_loss(pos_logits[visible], gt[visible])
        parts["dice"] = dice_loss(pos_logits[visible], gt[visible])
        parts["align"] = align_loss(scores[visible], iou[visible])
        parts["contrastive"] = contrastive_ranking_loss(scores[visible], iou[visible])
        cen = outputs.centroid.gather(2, best[..., None, None].expand(B, N, 1, 3)).squeeze(2)
        target_c = targets.centroid_m[:, None].expand(B, N, 3)
        parts["centroid"] = centroid_loss(cen[visible], target_c[visible])
    else:
        for name in ("focal", "dice", "align", "contrastive", "centroid"):
            parts[name] = zero
    pres_target = visible if match_per_view else targets.present.bool()[:, None].expand(B, N)
    parts["presence"] = presence_loss(outputs.presence_logit.reshape(-1), pres_target.reshape(-1))
    if targets.points_m is not None and N > 1:
        s = sheaf_stride
        pts = targets.points_m[:, :, ::s, ::s].reshape(B, N, -1, 3)
        val = (
            torch.ones(pts.shape[:3], dtype=torch.bool, device=pts.device)
            if targets.points_valid is None
            else targets.points_valid[:, :, ::s, ::s].reshape(B, N, -1)
        )
        sel = pos_logits[:, :, ::s, ::s].reshape(B, N, -1)
        keep = targets.present.bool()
        parts["sheaf"] = sheaf_loss(sel[keep], pts[keep], val[keep]) if keep.any() else zero
    else:
        parts["sheaf"] = zero
    w = asdict(weights)
    total = sum(w[name] * value for name, value in parts.items())
    return total, parts
