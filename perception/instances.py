"""Object-aware candidates: (view, query) masks merged into 3D instances.

The decoder proposes Q masks per view. A spatial word is resolved over *objects*, not masks,
so masks are lifted to 3D, merged across views by centroid distance, and each instance gets a
fused centre (perception.centroid) and a score. Pure numpy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.centroid import Plane, fused_centroid, view_centroid
from perception.consistency import consistent_masks
from perception.geometry.base import project_to_pixels
from perception.nearest import nearest_distances
from perception.result import Instance


@dataclass(frozen=True)
class InstanceConfig:
    """score_threshold: keep (view, query) masks with confidence above it [0, 1];
    mask_threshold: pixel probability threshold; merge_radius_m: masks whose 3D centroids are
    closer than this are one object [m]; min_pixels: smaller masks are noise;
    duplicate_iou: two queries of one view with masks overlapping this much are one proposal;
    duplicate_cover: also when this share of either mask lies inside the other (a decoder's
    partial mask of an object beside its whole mask: since an instance takes one mask per
    view, the partial would become a second instance of the same object: measured on val
    scenes, 14% of the shipped decoder's answers were "ambiguous" without it, 4% with it); the
    backbone's proposals are disjoint pieces of one mask, which it never touches; 1 disables;
    touch_m / touch_fraction: masks from different views are also one object when at least
    this fraction of one's 3D points lie within touch_m of the other's (a large object's
    visible skins differ by more than merge_radius_m from view to view, but share its top and
    edges; distinct objects stand >= 2 cm apart); min_relative_score: instances whose consensus
    score is below this fraction of the best one's are dropped before selection (a qualifier
    must not pick a detection that only one view makes); depth_gap_m: a backbone's semantic
    blob is cut where neighbouring pixels lie farther apart than this in 3D (split_by_depth),
    0 disables [m]; min_views: a consensus score divides by at least this many views (with
    cameras it divides by the views that could see the object), so one view alone, however
    confident, is never full evidence; consistency_tol_m: with cameras, a member mask loses the
    pixels the instance's other member views see outside their masks (perception.consistency:
    a blob spanning two touching objects in one view, a mask bleeding onto a neighbour); a
    3D point is seen by a view when that view's pixel lies within this distance of it, 0
    disables [m]; split_queries: a decoder's query masks are cut into connected components
    and depth pieces like a backbone's semantic mask (``split_queries``); below_support_m: with
    a support plane, an instance whose top lies more than this below it is no object on the
    support (a wrist camera sees the floor past the table's edge: a patch there 0.75 m down
    was "the can on the left") [m]; min_height_m: with a support plane, an instance whose top
    stands less than this above it is a mark on the support, not an object (a shadow, a
    texture, a flat thing under two fingertips' lowest height: the fingertips stop 6 mm over
    the table, so lower than 12 mm the pads would hold under 6 mm of it) [m]; same_object_m:
    groups whose centres (each fused from its members' points) lie closer than this are one
    object, united (one view's mask of it cut in two, by what stands in front or rests on
    it, became two groups, since a group takes one mask per view: on development episodes
    every candidate pair within 3 cm was one object, 10 of 10); off (0) by default: at 3 cm
    it also fused a blob of two touching cans with one of them (3 of 35 objects of the
    cluttered noisy scenes of tests/integration/test_geometry_on_sensor.py lost) [m]."""

    score_threshold: float = 0.3
    mask_threshold: float = 0.5
    merge_radius_m: float = 0.05
    min_pixels: int = 6
    duplicate_iou: float = 0.5
    duplicate_cover: float = 0.8
    touch_m: float = 0.01
    touch_fraction: float = 0.1
    min_relative_score: float = 0.5
    depth_gap_m: float = 0.02
    min_views: int = 2
    consistency_tol_m: float = 0.015
    split_queries: bool = True
    below_support_m: float = 0.02
    min_height_m: float = 0.012
    same_object_m: float = 0.0

    def __post_init__(self) -> None:
        for name in ("score_threshold", "mask_threshold", "duplicate_iou", "duplicate_cover",
                     "min_relative_score"):  # fmt: skip
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"InstanceConfig.{name} must be in [0, 1]")
        if min(self.depth_gap_m, self.consistency_tol_m, self.below_support_m,
               self.min_height_m, self.same_object_m) < 0:  # fmt: skip
            raise ValueError(
                "InstanceConfig.depth_gap_m, consistency_tol_m, below_support_m, min_height_m "
                "and same_object_m must be >= 0"
            )
        if self.min_views < 1:
            raise ValueError("InstanceConfig.min_views must be >= 1")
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
    box: tuple[int, int, int, int]  # the mask's rows r0:r1, columns c0:c1 [px]


def _touching(a: np.ndarray, b: np.ndarray, touch_m: float) -> float:
    """Fraction of the points of the smaller cloud within touch_m of the other cloud."""
    small, big = (a, b) if len(a) <= len(b) else (b, a)
    return float(np.mean(nearest_distances(small, big) <= touch_m))


def _apart(p: _Proposal, group: list[_Proposal], touch_m: float) -> bool:
    """Whether the axis-aligned boxes of p's points and the group's lie more than touch_m
    apart (then no point of one lies within touch_m of the other)."""
    lo = np.min([m.points.min(axis=0) for m in group], axis=0)
    hi = np.max([m.points.max(axis=0) for m in group], axis=0)
    gap = np.maximum(0.0, np.maximum(lo - p.points.max(axis=0), p.points.min(axis=0) - hi))
    return float(np.linalg.norm(gap)) > touch_m


def sees(
    cloud_m: np.ndarray,
    center_m: np.ndarray,
    extent_m: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    points_m: np.ndarray,
    valid: np.ndarray,
    n_samples: int = 32,
    min_fraction: float = 0.5,
) -> bool:
    """Whether a view could see an object other views found: of ``n_samples`` of its points
    (cloud_m (M, 3) [m]), at least ``min_fraction`` project into the image onto a valid pixel
    whose own 3D point (points_m (H, W, 3), valid (H, W)) lies on the object's bounding sphere
    (centre_m, radius half the extent + 1 cm). A pixel on the object's far side still lands on
    it; a pixel out of frame or on something in front does not, so a view that cannot see the
    object casts no vote against it."""
    sub = cloud_m[:: max(1, len(cloud_m) // n_samples)][:n_samples]
    _, row, col = project_to_pixels(sub, K, T_world_cam, valid.shape, min_z_m=1e-3)
    ok = valid[row, col]
    r = 0.5 * float(np.linalg.norm(extent_m)) + 0.01
    hit = ok & (np.linalg.norm(points_m[row, col] - center_m, axis=1) <= r)
    return bool(hit.sum() >= min_fraction * len(sub))


def build_instances(
    probs: np.ndarray,
    scores: np.ndarray,
    points: np.ndarray,
    valid: np.ndarray,
    plane: Plane | None,
    config: InstanceConfig = InstanceConfig(),
    K: np.ndarray | None = None,
    T_world_cam: np.ndarray | None = None,
) -> list[Instance]:
    """Merge per-view query masks into 3D instances, best score first.

    probs: (N, Q, H, W) mask probabilities; scores: (N, Q) confidences in [0, 1];
    points: (N, H, W, 3) [m] in one frame; valid: (N, H, W) bool; plane: support plane or None;
    K (N, 3, 3) / T_world_cam (N, 4, 4) in the points' frame, optional: with them an instance's
    consensus counts only the views that could see it (``seeing_views``), else all N views, and
    its member masks are made consistent across views (``consistency_tol_m``; the members'
    ``probs`` are zeroed, in place, where their masks were cut).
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
            box = _box(mask)
            if any(_duplicate(k.mask, mask, k.box, box, config) for k in kept):
                continue
            pts = points[v][mask]
            sub = pts[:: max(1, len(pts) // 400)]
            kept.append(_Proposal(v, int(q), s, mask, np.median(pts, axis=0), sub, box))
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
                if config.touch_fraction > 0 and _apart(p, g, config.touch_m):
                    continue  # their boxes lie farther apart than touch_m: no point touches
                cloud = np.concatenate([m.points for m in g])
                if _touching(p.points, cloud, config.touch_m) < config.touch_fraction:
                    continue
            if d < best_d:
                best, best_d = g, d
        if best is None:
            groups.append([p])
        else:
            best.append(p)

    if K is not None and T_world_cam is not None and config.consistency_tol_m > 0:
        for g in groups:
            _make_consistent(g, probs, points, valid, K, T_world_cam, config)
    if config.same_object_m > 0:
        groups = _unite_close(groups, probs, plane, config)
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
        cloud = np.concatenate(chunks)
        est = fused_centroid(cloud, plane)
        if est is None:
            continue
        if plane is not None:  # its top, from the estimate's cloud (outliers rejected)
            top_m = float(plane.height(est.center_m[None])[0]) + 0.5 * float(est.extent_m[2])
            if top_m < -config.below_support_m:
                continue  # under the support: the floor past its edge, not an object on it
            if top_m < config.min_height_m:
                continue  # flat on the support: a mark on it, nothing to pick or to point at
        members = {m.view for m in g}
        if K is not None and T_world_cam is not None:
            c, ext = est.center_m, est.extent_m
            seeing = members | {
                v
                for v in set(range(N)) - members
                if sees(cloud, c, ext, K[v], T_world_cam[v], points[v], valid[v])
            }
        else:
            seeing = set(range(N))
        out.append(
            Instance(
                center_m=est.center_m,
                skin_mean_m=est.skin_mean_m,
                extent_m=est.extent_m,
                # multi-view consensus: an object seen confidently in every view that could
                # see it outranks a one-view false positive (0 for those without a member)
                score=float(sum(m.score for m in g) / max(len(seeing), config.min_views)),
                members=tuple((m.view, m.query) for m in g),
                n_pixels=int(sum(m.mask.sum() for m in g)),
                view_centroids_m=tuple(view_c),
                view_scores=tuple(view_s),
                seeing_views=tuple(sorted(seeing)),
            )
        )
    out.sort(key=lambda i: -i.score)
    if out:
        out = [i for i in out if i.score >= config.min_relative_score * out[0].score]
    return out


def _box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """A non-empty (H, W) mask's bounding box: rows r0:r1, columns c0:c1 [px]."""
    rows, cols = np.any(mask, axis=1), np.any(mask, axis=0)
    r0, c0 = int(rows.argmax()), int(cols.argmax())
    return r0, len(rows) - int(rows[::-1].argmax()), c0, len(cols) - int(cols[::-1].argmax())


def _duplicate(a: np.ndarray, b: np.ndarray, box_a, box_b, config: InstanceConfig) -> bool:
    """Whether two masks of one view are one proposal (IoU, or one mostly inside the other);
    masks whose boxes (``_box``) do not meet share no pixel, so no test is needed (the pieces
    of one split blob are disjoint: most pairs)."""
    if box_a[0] >= box_b[1] or box_b[0] >= box_a[1] or box_a[2] >= box_b[3] or box_b[2] >= box_a[3]:
        return False
    inter = np.logical_and(a, b).sum()
    if inter / max(1, np.logical_or(a, b).sum()) > config.duplicate_iou:
        return True
    return config.duplicate_cover < 1.0 and inter > config.duplicate_cover * min(a.sum(), b.sum())


def _unite_close(groups, probs, plane: Plane | None, config: InstanceConfig):
    """Groups (best first) with each one whose centre lies within ``same_object_m`` of an
    earlier one's united with it: a member of a view the earlier group has is merged into
    that member (mask, points and the probs of its query), else added. Centres from the
    members' point subsamples (fused_centroid); a mark flat on the support (``min_height_m``)
    is united with nothing."""
    within_m = config.same_object_m
    centres = []
    for g in groups:
        pts = np.concatenate([m.points for m in g])
        if plane is not None and np.percentile(plane.height(pts), 98) < config.min_height_m:
            centres.append(None)  # flat: most groups of a cluttered table, and cheap to tell
            continue
        est = fused_centroid(pts, plane)
        centres.append(None if est is None else est.center_m)
    out: list[list[_Proposal]] = []
    out_c: list[np.ndarray | None] = []
    for g, c in zip(groups, centres, strict=True):
        host = None
        if c is not None:
            near = (h for h, hc in zip(out, out_c, strict=True)
                    if hc is not None and np.linalg.norm(hc - c) < within_m)  # fmt: skip
            host = next(near, None)
        if host is None:
            out.append(g)
            out_c.append(c)
            continue
        for m in g:
            same = next((k for k in host if k.view == m.view), None)
            if same is None:
                host.append(m)
                continue
            v, q = same.view, same.query
            probs[v, q] = np.where(m.mask, np.maximum(probs[v, q], probs[v, m.query]), probs[v, q])
            same.mask = same.mask | m.mask
            same.points = np.concatenate([same.points, m.points])
            same.center = np.median(same.points, axis=0)
            same.score = max(same.score, m.score)
    return out


def _make_consistent(group, probs, points, valid, K, T_world_cam, config) -> None:
    """Cut each member's mask to what the group's other views agree with (perception.
    consistency); zeroes ``probs`` of the member outside its new mask (the result's masks)."""
    if len(group) < 2:
        return
    masks = consistent_masks(
        [m.mask for m in group], [m.view for m in group], points, valid, K, T_world_cam,
        config.consistency_tol_m,
    )  # fmt: skip
    for m, new in zip(group, masks, strict=True):
        n = int(new.sum())
        if n < config.min_pixels or n == m.mask.sum():
            continue  # nothing cut, or too little left to replace the mask with
        probs[m.view, m.query][m.mask & ~new] = 0.0
        m.mask = new
        pts = points[m.view][new]
        m.center = np.median(pts, axis=0)
        m.points = pts[:: max(1, len(pts) // 400)]
