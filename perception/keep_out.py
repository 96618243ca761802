"""Keep-out volumes: space a capture's pixels must not be read from (the robot's own body).

A camera that sees the table also sees the arm above it, its base beside it and, on a wrist,
its own fingers. Perception has no class for "robot", so an arm link could become "the tall
bottle" or the base "the white dish" (development shifted-world episodes: a candidate stood
on the arm in 22 of 200, 15 of which failed; 4 of the 8 failures of the moved-camera
robustness axis). The robot layer knows where its body is when a view is taken (forward
kinematics of the measured joints): it attaches those volumes to the view as capsules in the
capture's frame, and the geometry stage drops the points inside them before anything is
proposed. Pure numpy.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NamedTuple

import numpy as np

if TYPE_CHECKING:
    from perception.geometry.base import SceneGeometry

# How far outside a capsule a point is still the robot [m]: the depth noise of an RGB-D
# camera at a metre and a calibration's few millimetres.
KEEP_OUT_MARGIN_M = 0.015


class Capsule(NamedTuple):
    """The points within radius_m of the segment a_m -> b_m (both (3,) [m], in the capture's
    frame); a == b is a sphere."""

    a_m: tuple[float, float, float]
    b_m: tuple[float, float, float]
    radius_m: float


def capsule(a_m, b_m, radius_m: float) -> Capsule:
    """A validated Capsule (finite ends, radius > 0); ValueError otherwise."""
    a = tuple(float(x) for x in np.asarray(a_m, float).reshape(-1))
    b = tuple(float(x) for x in np.asarray(b_m, float).reshape(-1))
    r = float(radius_m)
    if len(a) != 3 or len(b) != 3 or not np.all(np.isfinite(a + b)):
        raise ValueError("a capsule's ends must be two finite 3-vectors [m]")
    if not (np.isfinite(r) and r > 0):
        raise ValueError(f"a capsule's radius must be > 0 m, got {radius_m}")
    return Capsule(a, b, r)


def capsules_from_json(items) -> tuple[Capsule, ...]:
    """Capsules from ``[{"a_m": [x, y, z], "b_m": [...], "radius_m": r}, ...]``."""
    try:
        return tuple(capsule(c["a_m"], c["b_m"], c["radius_m"]) for c in items)
    except (KeyError, TypeError) as e:
        raise ValueError(f"keep_out: each capsule needs a_m, b_m and radius_m ({e})") from e


def capsules_to_json(capsules) -> list[dict]:
    return [{"a_m": list(c.a_m), "b_m": list(c.b_m), "radius_m": c.radius_m} for c in capsules]


def capsule_distance(points_m: np.ndarray, capsules) -> np.ndarray:
    """Distance [m] of each of points_m (..., 3) to the nearest capsule's surface (negative
    inside); +inf with no capsules. Same leading shape as points_m."""
    p = np.asarray(points_m, dtype=np.float64)
    out = np.full(p.shape[:-1], np.inf)
    for c in capsules:
        a, b = np.asarray(c.a_m), np.asarray(c.b_m)
        ab = b - a
        den = float(ab @ ab)
        t = np.zeros(p.shape[:-1]) if den == 0 else np.clip((p - a) @ ab / den, 0.0, 1.0)
        d = np.linalg.norm(p - (a + t[..., None] * ab), axis=-1) - c.radius_m
        np.minimum(out, d, out=out)
    return out


def inside_keep_out(points_m: np.ndarray, capsules, margin_m: float = KEEP_OUT_MARGIN_M):
    """Boolean mask (...,): points_m (..., 3) [m] within margin_m of any capsule. Only the
    points inside the capsules' padded bounding box are measured (a view is mostly table)."""
    p = np.asarray(points_m)
    hit = np.zeros(p.shape[:-1], bool)
    if not capsules:
        return hit
    ends = np.array([e for c in capsules for e in (c.a_m, c.b_m)])
    pad = max(c.radius_m for c in capsules) + margin_m
    with np.errstate(invalid="ignore"):
        near = np.all((p >= ends.min(0) - pad) & (p <= ends.max(0) + pad), axis=-1)
    if near.any():
        hit[near] = capsule_distance(p[near], capsules) <= margin_m
    return hit


def _pieces(capsules) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The capsules cut along their axes into pieces about a diameter long (at most 8 each):
    the same volume, in pieces whose bounding boxes are tight. (a (P, 3), b (P, 3), r (P,))."""
    a_all, b_all, r_all = [], [], []
    for c in capsules:
        a, b = np.asarray(c.a_m), np.asarray(c.b_m)
        n = int(np.clip(np.ceil(np.linalg.norm(b - a) / (2 * c.radius_m)), 1, 8))
        ends = a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]
        a_all.append(ends[:-1])
        b_all.append(ends[1:])
        r_all.append(np.full(n, c.radius_m))
    return np.concatenate(a_all), np.concatenate(b_all), np.concatenate(r_all)


_CORNERS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])  # (8, 3)


def view_keep_out(points_m, depth_m, capsules, K, T_world_cam, margin_m=KEEP_OUT_MARGIN_M):
    """inside_keep_out for one view (points_m (H, W, 3) [m], depth_m (H, W) z-depth [m], NaN
    where invalid; K (3, 3), T_world_cam (4, 4)), measured only where a capsule can be: each
    piece (``_pieces``) against the pixels within its padded bounding box's depth range and
    inside the image rectangle the box projects to (or, for a box reaching behind the
    camera, every pixel nearer than its far side). The arm is a few per cent of a table
    view's pixels: this keeps the filter to milliseconds at 640 x 480. (H, W) bool."""
    p = np.asarray(points_m)
    depth = np.asarray(depth_m)
    H, W = p.shape[:2]
    hit = np.zeros((H, W), bool)
    if not capsules:
        return hit
    A, B, R = _pieces(capsules)
    pad = R + margin_m
    lo, hi = np.minimum(A, B) - pad[:, None], np.maximum(A, B) + pad[:, None]
    corners = np.stack([lo, hi], 1)[:, _CORNERS, [0, 1, 2]]  # (P, 8, 3)
    T_cam_world = np.linalg.inv(T_world_cam)
    cam = corners @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    zlo, zhi = cam[..., 2].min(1), cam[..., 2].max(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = cam @ np.asarray(K, float).T
        u, v = uv[..., 0] / uv[..., 2], uv[..., 1] / uv[..., 2]
    front = zlo > 0.01  # wholly in front: its rectangle; else the whole image
    c0 = np.where(front, np.clip(np.floor(u.min(1)), 0, W), 0).astype(int)
    c1 = np.where(front, np.clip(np.ceil(u.max(1)) + 1, 0, W), W).astype(int)
    r0 = np.where(front, np.clip(np.floor(v.min(1)), 0, H), 0).astype(int)
    r1 = np.where(front, np.clip(np.ceil(v.max(1)) + 1, 0, H), H).astype(int)
    for i in np.flatnonzero((zhi > 0) & (r1 > r0) & (c1 > c0)):
        d = depth[r0[i] : r1[i], c0[i] : c1[i]]
        with np.errstate(invalid="ignore"):
            near = (d >= zlo[i]) & (d <= zhi[i])
        if not near.any():
            continue
        piece = (Capsule(tuple(A[i]), tuple(B[i]), float(R[i])),)
        sub = hit[r0[i] : r1[i], c0[i] : c1[i]]
        sub[near] |= capsule_distance(p[r0[i] : r1[i], c0[i] : c1[i]][near], piece) <= margin_m
    return hit


def without_keep_out(
    geo: SceneGeometry, keep_out, frame: str, margin_m: float = KEEP_OUT_MARGIN_M
) -> SceneGeometry:
    """The geometry with every view's points inside its own keep-out capsules (keep_out: one
    sequence of Capsule per view, in ``frame``) made invalid (NaN depth and points);
    ``meta["keep_out_dropped"]`` counts them per view. Unchanged when no view has capsules,
    or when the geometry is not in ``frame`` (a pose-free estimate anchored to a camera that
    has no pose: the capsules cannot be placed in it)."""
    if not any(keep_out) or geo.frame != frame:
        return geo
    gone = np.zeros(geo.valid.shape, bool)
    for v, caps in enumerate(keep_out):
        if caps:
            gone[v] = view_keep_out(geo.points_world[v], geo.depth_m[v], caps, geo.K[v],
                                    geo.T_world_cam[v], margin_m) & geo.valid[v]  # fmt: skip
    return geo.without_points(gone, "keep_out_dropped")
