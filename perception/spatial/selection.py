"""Object-aware spatial selection over candidate instances (paper appendix "Object-Aware Spatial
Selection", "Relational Queries"), from their 3D centroids and sizes.

Conventions (``SpatialConvention.frame``):
- ``robot`` (default): centroids in the world = robot base frame (x forward across the table,
  y to the robot's left, z up). The operator stands behind the robot looking along +x, so
  left = +y, right = -y, top/above/on top of = +z. Nearest/farthest = smallest/largest 3D distance
  to the robot base (the world origin); "in front of X" = nearer the base than X, "behind X" =
  farther.
- ``camera`` (the paper's): centroids in the OpenCV camera frame of the reference view (x right,
  y down, z forward). Left = -x, top/above = -y, nearest = smallest depth z, "in front of X" =
  smaller depth than X. Pass ``T_cam_world`` to ``select`` to convert world centroids.

Criteria: nearest / farthest / leftmost / rightmost / topmost / bottommost rank the candidates
(ordinal 1 = extreme, 2 = second); center = closest to the candidates' mean centroid; mid_depth =
median by distance; largest / smallest by size (mask pixel count, or 3D extent volume).
Relations: the target must beat the reference by ``relation_margin_m`` along the relation's axis
(left_of: target.y > ref.y + margin, ...); on_top_of also needs xy overlap (half extents, or
``on_top_radius_m`` without extents); near has no threshold. Among the (target, reference) pairs
that satisfy it, the pair with the smallest 3D distance wins; with ``reference_scores`` only the
best-scoring reference is used. A target that is the reference object itself (centres within
half the smaller box's thinnest side; without extents, 1 mm) is never paired with it.
``ambiguous`` is set when the runner-up is within ``tie_margin_m`` (sizes: within
``size_tie_ratio``), or for mid_depth with an even count. ``index`` None = nothing satisfies it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from perception.spatial.vocabulary import CRITERIA, RELATIONS

FRAMES = ("robot", "camera")


class SelectionError(ValueError):
    """Bad selection input (shapes, unknown criterion, missing sizes)."""


@dataclass(frozen=True)
class SpatialConvention:
    """frame: robot | camera; margins [m] (size_tie_ratio relative); near_max_m: "near X" /
    "next to X" holds within this centre distance [m]; operator_xy_m: where the operator
    stands, behind the robot, in the base frame [m] ("closest to me")."""

    frame: str = "robot"
    relation_margin_m: float = 0.02
    tie_margin_m: float = 0.01
    size_tie_ratio: float = 0.05
    on_top_radius_m: float = 0.06
    near_max_m: float = 0.5
    operator_xy_m: tuple[float, float] = (-0.6, 0.0)

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ValueError(f"SpatialConvention.frame {self.frame!r}; allowed: {FRAMES}")
        for name in (
            "relation_margin_m",
            "tie_margin_m",
            "size_tie_ratio",
            "on_top_radius_m",
            "near_max_m",
        ):
            if not getattr(self, name) >= 0:
                raise ValueError(f"SpatialConvention.{name} must be >= 0")


class Candidates(NamedTuple):
    """centroids_m (N, 3) [m]; sizes (N,) mask pixels or volume, optional; extents_m (N, 3)
    [m] bounding-box extents, optional; scores (N,) detection confidences, optional."""

    centroids_m: np.ndarray
    sizes: np.ndarray | None = None
    extents_m: np.ndarray | None = None
    scores: np.ndarray | None = None


class Selection(NamedTuple):
    """index: chosen candidate or None; criterion: what was applied; value: its criterion value
    (distance [m], coordinate [m] or size); ambiguous: a runner-up is within the tie margin;
    reference_index: the reference used (relations); reason: a short explanation."""

    index: int | None
    criterion: str
    value: float | None
    ambiguous: bool
    reference_index: int | None = None
    reason: str = ""


def as_centroids(c: np.ndarray, name: str) -> np.ndarray:
    c = np.asarray(c, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3 or not np.all(np.isfinite(c)):
        raise SelectionError(f"{name} must be a finite (N, 3) array [m], got shape {c.shape}")
    return c


# criterion -> (key function of (centroids, frame), larger_is_first)
def _key(criterion: str, c: np.ndarray, frame: str) -> tuple[np.ndarray, bool]:
    robot = frame == "robot"
    dist = np.linalg.norm(c, axis=1) if robot else c[:, 2]
    table = {
        "nearest": (dist, False),
        "farthest": (dist, True),
        "leftmost": (c[:, 1], True) if robot else (c[:, 0], False),
        "rightmost": (c[:, 1], False) if robot else (c[:, 0], True),
        "topmost": (c[:, 2], True) if robot else (c[:, 1], False),
        "bottommost": (c[:, 2], False) if robot else (c[:, 1], True),
    }
    return table[criterion]


def select_by_criterion(
    cands: Candidates,
    criterion: str,
    ordinal: int | None = 1,
    convention: SpatialConvention = SpatialConvention(),
) -> Selection:
    """Apply a qualifier criterion (vocabulary.CRITERIA) to the candidates."""
    if criterion not in CRITERIA:
        raise SelectionError(f"unknown criterion {criterion!r}; allowed: {', '.join(CRITERIA)}")
    c = as_centroids(cands.centroids_m, "centroids_m")
    n = len(c)
    k = ordinal or 1
    if n == 0:
        return Selection(None, criterion, None, False, reason="no candidates")
    if criterion == "center":
        key, desc = np.linalg.norm(c - c.mean(axis=0), axis=1), False
    elif criterion == "mid_depth":
        dist = np.linalg.norm(c, axis=1) if convention.frame == "robot" else c[:, 2]
        order = np.argsort(dist, kind="stable")
        i = int(order[(n - 1) // 2])
        amb = n % 2 == 0 and n > 0
        return Selection(
            i,
            criterion,
            float(dist[i]),
            bool(amb),
            reason="median by distance" + (" (even count)" if amb else ""),
        )
    elif criterion in ("largest", "smallest"):
        key, desc = _sizes(cands, n), criterion == "largest"
    else:
        key, desc = _key(criterion, c, convention.frame)
    if k > n:
        return Selection(
            None, criterion, None, False, reason=f"ordinal {k} asked but only {n} candidate(s)"
        )
    order = np.argsort(-key if desc else key, kind="stable")
    i = int(order[k - 1])
    neighbours = [int(order[j]) for j in (k - 2, k) if 0 <= j < n]
    if criterion in ("largest", "smallest"):
        tol = convention.size_tie_ratio * max(abs(float(key[i])), 1e-9)
    else:
        tol = convention.tie_margin_m
    amb = any(abs(float(key[j] - key[i])) < tol for j in neighbours)
    return Selection(i, criterion, float(key[i]), bool(amb), reason=f"rank {k} by {criterion}")


def _sizes(cands: Candidates, n: int) -> np.ndarray:
    if cands.sizes is not None:
        s = np.asarray(cands.sizes, dtype=np.float64)
    elif cands.extents_m is not None:
        s = np.prod(np.asarray(cands.extents_m, dtype=np.float64), axis=1)
    else:
        raise SelectionError("size criteria need sizes (mask pixels) or extents_m (N, 3)")
    if s.shape != (n,):
        raise SelectionError(f"sizes must have shape ({n},), got {s.shape}")
    return s


def relation_holds(
    relation: str, t: np.ndarray, r: np.ndarray, conv: SpatialConvention, overlap: np.ndarray
) -> np.ndarray:
    """t (N, 3), r (3,) -> bool (N,) relation holds (see module docstring)."""
    m = conv.relation_margin_m
    if conv.frame == "robot":
        lat, up, rng_t, rng_r = (
            t[:, 1] - r[1],
            t[:, 2] - r[2],
            np.linalg.norm(t, axis=1),
            np.linalg.norm(r),
        )
    else:  # camera: left = -x, up = -y, range = depth z
        lat, up, rng_t, rng_r = r[0] - t[:, 0], r[1] - t[:, 1], t[:, 2], r[2]
    table = {
        "left_of": lat > m,
        "right_of": -lat > m,
        "above": up > m,
        "below": -up > m,
        "in_front_of": rng_r - rng_t > m,
        "behind": rng_t - rng_r > m,
        "near": np.ones(len(t), dtype=bool),
        "on_top_of": (up > m) & overlap,
    }
    return table[relation]


def footprint_overlap(t: np.ndarray, r: np.ndarray, te, re_, conv: SpatialConvention) -> np.ndarray:
    """Horizontal overlap of target boxes with the reference box (robot: x, y; camera: x, z)."""
    axes = [0, 1] if conv.frame == "robot" else [0, 2]
    d = np.abs(t[:, axes] - r[axes])
    if te is not None and re_ is not None:
        return np.all(d <= (np.asarray(te)[:, axes] + np.asarray(re_)[axes]) / 2, axis=1)
    return np.linalg.norm(d, axis=1) <= conv.on_top_radius_m


def same_object(dist: np.ndarray, te, re_) -> np.ndarray:
    """Target candidates that are the reference object itself, detected by both phrases (a
    block half-read as a sphere): centres closer than half the smaller box's thinnest side,
    which two distinct objects, standing apart, cannot be. Without extents: within 1 mm."""
    if te is None or re_ is None:
        return dist <= 1e-3
    thin = np.minimum(np.asarray(te).min(axis=1), np.asarray(re_).min())
    return dist < np.maximum(0.5 * thin, 1e-3)


def select_by_relation(
    targets: Candidates,
    references: Candidates,
    relation: str,
    convention: SpatialConvention = SpatialConvention(),
) -> Selection:
    """The target candidate that satisfies ``relation`` w.r.t. the best reference."""
    if relation not in RELATIONS:
        raise SelectionError(f"unknown relation {relation!r}; allowed: {', '.join(RELATIONS)}")
    t = as_centroids(targets.centroids_m, "target centroids_m")
    r = as_centroids(references.centroids_m, "reference centroids_m")
    if len(t) == 0 or len(r) == 0:
        return Selection(None, relation, None, False, reason="no target or no reference")
    refs = range(len(r))
    if references.scores is not None:
        refs = [int(np.argmax(np.asarray(references.scores, dtype=np.float64)))]
    pairs: list[tuple[float, int, int]] = []
    for j in refs:
        te = targets.extents_m
        re_ = None if references.extents_m is None else np.asarray(references.extents_m)[j]
        ok = relation_holds(
            relation, t, r[j], convention, footprint_overlap(t, r[j], te, re_, convention)
        )
        dist = np.linalg.norm(t - r[j], axis=1)
        ok &= ~same_object(dist, te, re_)
        pairs += [(float(dist[i]), int(i), j) for i in np.flatnonzero(ok)]
    if not pairs:
        return Selection(None, relation, None, False, reason=f"no target is {relation} a reference")
    pairs.sort()
    best = pairs[0]
    runner = next((p for p in pairs[1:] if p[1] != best[1]), None)
    amb = runner is not None and runner[0] - best[0] < convention.tie_margin_m
    return Selection(
        best[1],
        relation,
        best[0],
        bool(amb),
        reference_index=best[2],
        reason=f"closest target {relation} reference {best[2]}",
    )


def to_camera_frame(c_world: np.ndarray, T_cam_world: np.ndarray) -> np.ndarray:
    """(N, 3) world points [m] -> the camera frame of T_cam_world (4, 4)."""
    c = as_centroids(c_world, "centroids_m")
    T = np.asarray(T_cam_world, dtype=np.float64)
    if T.shape != (4, 4):
        raise SelectionError(f"T_cam_world must be (4, 4), got {T.shape}")
    return c @ T[:3, :3].T + T[:3, 3]


def select(
    parsed,
    targets: Candidates,
    references: Candidates | None = None,
    convention: SpatialConvention = SpatialConvention(),
    T_cam_world: np.ndarray | None = None,
) -> Selection:
    """Resolve a ParsedQuery over candidates: the relation if any (the reference candidates are
    first narrowed by the reference qualifier), else the qualifier. Without either, the single
    candidate, or the highest-scoring one (ambiguous when there are several without scores).
    Centroids are world [m]; with frame 'camera' pass T_cam_world (else they must be p_cam)."""
    if convention.frame == "camera" and T_cam_world is not None:
        targets = targets._replace(centroids_m=to_camera_frame(targets.centroids_m, T_cam_world))
        if references is not None:
            references = references._replace(
                centroids_m=to_camera_frame(references.centroids_m, T_cam_world)
            )
    if parsed.relation is not None:
        if references is None:
            raise SelectionError(f"relation {parsed.relation!r} needs reference candidates")
        if parsed.reference_criterion is not None:
            ref_sel = select_by_criterion(
                references, parsed.reference_criterion, parsed.reference_ordinal, convention
            )
            if ref_sel.index is None:
                return ref_sel._replace(reason="reference: " + ref_sel.reason)
            references = Candidates(
                *(None if a is None else np.asarray(a)[[ref_sel.index]] for a in references)
            )
        return select_by_relation(targets, references, parsed.relation, convention)
    if parsed.criterion is not None:
        return select_by_criterion(targets, parsed.criterion, parsed.ordinal, convention)
    n = len(np.asarray(targets.centroids_m))
    if n == 0:
        return Selection(None, "none", None, False, reason="no candidates")
    if targets.scores is not None:
        s = np.asarray(targets.scores, dtype=np.float64)
        i = int(np.argmax(s))
        return Selection(i, "score", float(s[i]), False, reason="highest score")
    return Selection(
        0,
        "none",
        None,
        n > 1,
        reason="single candidate" if n == 1 else "several candidates and no qualifier or scores",
    )
