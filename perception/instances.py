"""Object-aware candidates: (view, query) masks merged into 3D instances.

The decoder proposes Q masks per view. A spatial word is resolved over *objects*, not masks,
so masks are lifted to 3D, merged across views by centroid distance, and each instance gets a
fused centre (perception.centroid) and a score. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.centroid import Plane, fused_centroid, view_centroid
from perception.result import Instance


@dataclass(frozen=True)
class InstanceConfig:
    """score_threshold: keep (view, query) masks with confidence above it [0, 1];
    mask_threshold: pixel probability threshold; merge_radius_m: masks whose 3D centroids are
    closer than this are one object [m]; min_pixels: smaller masks are noise;
    duplicate_iou: two queries of one view with masks overlapping this much are one proposal;
    touch_m / touch_fraction: masks from different views are also one object when at least
    this fraction of one's 3D points lie within touch_m of the other's (a large object's
    visible skins differ by more than merge_radius_m from view to view, but share its top and
    edges; distinct objects stand >= 2 cm apart); min_relative_score: instances whose consensus
    score is below this fraction of the best one's are dropped before selection (a qualifier
    must not pick a detection that only one view makes)."""

    score_threshold: float = 0.3
    mask_threshold: float = 0.5
    merge_radius_m: float = 0.05
    min_pixels: int = 6
    duplicate_iou: float = 0.5
    touch_m: float = 0.01
    touch_fraction: float = 0.1
    min_relative_score: float = 0.5

    def __post_init__(self) -> None:
        for name in ("score_threshold", "mask_threshold", "duplicate_iou", "min_relative_score"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"InstanceConfig.{name} must be in [0, 1]")
        if self.merge_radius_m <= 0 or self.min_pixels < 1:
            raise ValueError("InstanceConfig.merge_radius_m must be > 0 and min_pixels >= 1")


@dataclass
class _Proposal:
    view: int
    query: int
    score: float
    mask: np.ndarray
    center: np.ndarray
    points: np.ndarray  # (M, 3) subsample of the mask's 3D points [m]


def _touching(a: np.ndarray, b: np.ndarray, touch_m: float) -> float:
    """Fraction of the points of the smaller cloud within touch_m of the other cloud."""
    from scipy.spatial import cKDTree

    small, big = (a, b) if len(a) <= len(b) else (b, a)
    d, _ = cKDTree(big).query(small, k=1, distance_upper_bound=touch_m)
    return float(np.mean(np.isfinite(d)))


def build_instances(
    probs: np.ndarray,
    scores: np.ndarray,
    points: np.ndarray,
    valid: np.ndarray,
    plane: Plane | None,
    config: InstanceConfig = InstanceConfig(),
) -> list[Instance]:
    """Merge per-view query masks into 3D instances, best score first.

    probs: (N, Q, H, W) mask probabilities; scores: (N, Q) confidences in [0, 1];
    points: (N, H, W, 3) [m] in one frame; valid: (N, H, W) bool; plane: support plane or None.
    """
    N, Q, H, W = probs.shape
    if scores.shape != (N, Q) or points.shape != (N, H, W, 3) or valid.shape != (N, H, W):
        raise ValueError(
            f"shapes disagree: probs {probs.shape}, scores {scores.shape}, "
            f"points {points.shape}, valid {valid.shape}"
        )
    props: list[_Proposal] = []
    for v in range(N):
        kept: list[_Proposal] = []
        for q in np.argsort(-scores[v]):
            s = float(scores[v, q])
            if s < config.score_threshold:
                break
            mask = (probs[v, q] > config.mask_threshold) & valid[v]
            if mask.sum() < config.min_pixels:
                continue
            dup = False
            for k in kept:
                inter = np.logical_and(k.mask, mask).sum()
                if inter / max(1, np.logical_or(k.mask, mask).sum()) > config.duplicate_iou:
                    dup = True
                    break
            if dup:
                continue
            pts = points[v][mask]
            sub = pts[:: max(1, len(pts) // 400)]
            kept.append(_Proposal(v, int(q), s, mask, np.median(pts, axis=0), sub))
        props.extend(kept)
    props.sort(key=lambda p: -p.score)

    groups: list[list[_Proposal]] = []
    for p in props:
        best, best_d = None, np.inf
        for g in groups:
            if any(m.view == p.view for m in g):
                continue  # one object appears once per view
            d = float(np.linalg.norm(np.median([m.center for m in g], axis=0) - p.center))
            if d >= config.merge_radius_m:
                cloud = np.concatenate([m.points for m in g])
                if _touching(p.points, cloud, config.touch_m) < config.touch_fraction:
                    continue
            if d < best_d:
                best, best_d = g, d
        if best is None:
            groups.append([p])
        else:
            best.append(p)

    out = []
    for g in groups:
        view_c: list[np.ndarray | None] = [None] * N
        view_s = [0.0] * N
        chunks = []
        for m in g:
            w = np.where(m.mask, probs[m.view, m.query], 0.0)
            view_c[m.view] = view_centroid(w, points[m.view], valid[m.view])
            view_s[m.view] = m.score
            chunks.append(points[m.view][m.mask])
        est = fused_centroid(np.concatenate(chunks), plane)
        if est is None:
            continue
        out.append(
            Instance(
                center_m=est.center_m,
                skin_mean_m=est.skin_mean_m,
                extent_m=est.extent_m,
                # multi-view consensus: an object seen confidently in every view outranks a
                # one-view false positive (0 for views without a member)
                score=float(sum(m.score for m in g) / N),
                members=tuple((m.view, m.query) for m in g),
                n_pixels=int(sum(m.mask.sum() for m in g)),
                view_centroids_m=tuple(view_c),
                view_scores=tuple(view_s),
            )
        )
    out.sort(key=lambda i: -i.score)
    if out:
        out = [i for i in out if i.score >= config.min_relative_score * out[0].score]
    return out


def split_components(
    probs: np.ndarray, view_presence: np.ndarray, mask_threshold: float = 0.5, min_pixels: int = 6
) -> tuple[np.ndarray, np.ndarray]:
    """A semantic mask per view (one per phrase, all instances together, as a backbone alone
    gives) -> one proposal per 8-connected component, so instances can be told apart.

    probs: (N, 1, H, W) probabilities; view_presence: (N,) presence probabilities. Returns
    probs (N, M, H, W) (zero outside each component) and scores (N, M) = presence x the mean
    probability inside the component (0 for padding)."""
    import cv2

    N = probs.shape[0]
    if probs.ndim != 4 or probs.shape[1] != 1 or view_presence.shape != (N,):
        raise ValueError(f"probs must be (N, 1, H, W), presence (N,): {probs.shape}")
    comps: list[list[np.ndarray]] = []
    for v in range(N):
        n, lab = cv2.connectedComponents((probs[v, 0] > mask_threshold).astype(np.uint8), None, 8)
        cs = [lab == k for k in range(1, n)]
        comps.append([c for c in cs if c.sum() >= min_pixels])
    M = max(1, max(len(c) for c in comps))
    out = np.zeros((N, M, *probs.shape[2:]), np.float32)
    scores = np.zeros((N, M), np.float32)
    for v, cs in enumerate(comps):
        for m, c in enumerate(cs):
            out[v, m] = np.where(c, probs[v, 0], 0.0)
            scores[v, m] = float(view_presence[v]) * float(probs[v, 0][c].mean())
    return out, scores
