"""Points that another view sees through are not surfaces (pure numpy).

A depth camera puts points where nothing is: flying pixels on an object's silhouette (depth
mixed between the edge and the table behind it), and whatever moved between the captures of a
moving camera (the arm itself). Such a point lies in the free space of the other views: their
rays toward it hit a surface farther away. A view that looks at a real surface point either
sees it (its own point there lies within ``tol_m``) or sees something nearer (an occluder); it
never sees past it. So each valid pixel's point is projected into every other view; a view
votes "through" when every pixel around the projection holds a surface more than ``tol_m``
farther from that camera, and "seen" when its pixel there holds the point. A point goes when
"through" votes outnumber "seen" votes. Missing depth is no evidence of free space: an invalid
pixel never votes through (counted as range 0 in the neighbourhood minimum), and a point no
other view looks at stays.
"""

from __future__ import annotations

import cv2
import numpy as np

from perception.geometry.base import SceneGeometry

FREE_SPACE_TOL_M = 0.015  # a view must see this much [m] past a point to vote it out


def ranges(points: np.ndarray, valid: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """(N, H, W) float32 [m]: each valid pixel's distance from its camera, 0 where invalid
    (points (N, H, W, 3) in T_world_cam's (N, 4, 4) frame)."""
    rng = np.linalg.norm(points - T_world_cam[:, None, None, :3, 3], axis=-1)
    return np.where(valid & np.isfinite(rng), rng, 0.0).astype(np.float32)


def nearest_range(rng: np.ndarray) -> np.ndarray:
    """(H, W) [m]: the smallest of one view's ranges (H, W) (``ranges``) in each pixel's 3x3
    neighbourhood. Invalid pixels count as range 0; the neighbourhood keeps a point near a
    silhouette edge from being voted out by a pixel that just misses the object."""
    return cv2.erode(rng, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_REPLICATE)


def depth_edges(rng: np.ndarray, valid: np.ndarray, tol_m: float) -> np.ndarray:
    """(N, H, W) bool: pixels at or next to a depth discontinuity, where flying pixels lie: the
    range from the camera (rng (N, H, W), ``ranges``) bends by more than tol_m [m] across a
    pixel (second difference along a row or a column; a slanted flat surface, whose range
    changes steadily, does not bend), or a neighbour has no depth; grown by one pixel. Only
    these are put to the vote, so a surface's own noise away from its edges is never tested."""
    out = np.zeros(valid.shape, bool)
    k = np.ones((3, 3), np.uint8)
    for v in range(len(valid)):
        r = rng[v]
        bend = np.zeros(r.shape, bool)
        bend[1:-1, :] |= np.abs(r[:-2, :] + r[2:, :] - 2.0 * r[1:-1, :]) > tol_m
        bend[:, 1:-1] |= np.abs(r[:, :-2] + r[:, 2:] - 2.0 * r[:, 1:-1]) > tol_m
        out[v] = valid[v] & cv2.dilate(bend.astype(np.uint8), k).astype(bool)
    return out


def seen_through(
    points: np.ndarray,
    valid: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    tol_m: float = FREE_SPACE_TOL_M,
) -> np.ndarray:
    """(N, H, W) bool: the valid pixels whose points the other views see through (more votes
    through than seen). points: (N, H, W, 3) [m] in T_world_cam's frame (N, 4, 4); valid:
    (N, H, W); K: (N, 3, 3) [px] (pinhole: distortion is in the pixels' points already)."""
    N, H, W = valid.shape
    out = np.zeros((N, H, W), bool)
    if N < 2 or tol_m <= 0:
        return out
    rng_all = ranges(points, valid, T_world_cam)
    view, rows, cols = np.nonzero(valid & depth_edges(rng_all, valid, tol_m))
    p = points[view, rows, cols].astype(np.float32)
    through = np.zeros(len(p), np.int16)
    seen = np.zeros(len(p), np.int16)
    for b in range(N):
        near = nearest_range(rng_all[b])
        other = np.flatnonzero(view != b)
        R = T_world_cam[b][:3, :3].astype(np.float32)
        t = T_world_cam[b][:3, 3].astype(np.float32)
        x = (p[other] - t) @ R  # camera b's frame (R^T (p - t), row-wise)
        z = x[:, 2]
        front = z > 1e-6
        other, x, z = other[front], x[front], z[front]
        u = K[b][0, 0] * x[:, 0] / z + K[b][0, 2]
        v = K[b][1, 1] * x[:, 1] / z + K[b][1, 2]
        c = np.rint(u).astype(np.int64)
        r = np.rint(v).astype(np.int64)
        inside = (c >= 0) & (c < W) & (r >= 0) & (r < H)
        other, r, c, x = other[inside], r[inside], c[inside], x[inside]
        rng = np.linalg.norm(x, axis=1)
        through[other[near[r, c] > rng + tol_m]] += 1
        gap = np.linalg.norm(points[b][r, c] - p[other], axis=1)
        seen[other[valid[b][r, c] & (gap < tol_m)]] += 1
    gone = through > seen
    out[view[gone], rows[gone], cols[gone]] = True
    return out


def without_free_space(geo: SceneGeometry, tol_m: float = FREE_SPACE_TOL_M) -> SceneGeometry:
    """The geometry with the points other views see through made invalid (NaN depth and
    points); ``meta["free_space_dropped"]`` counts them per view. Unchanged for one view."""
    if geo.n_views < 2 or tol_m <= 0:
        return geo
    pts = np.nan_to_num(np.asarray(geo.points_world), nan=0.0)
    gone = seen_through(pts, np.asarray(geo.valid, bool), geo.K, geo.T_world_cam, tol_m)
    return geo.without_points(gone, "free_space_dropped")
