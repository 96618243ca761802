"""3D centroids from per-view masks and pointmaps.

Two estimates are kept and measured side by side:
- ``view_centroid``: the paper's estimate, mask-weighted unprojection in one view
  (c_i = sum M_i P_i / (sum M_i + eps)); the most confident view wins.
- ``fused_centroid``: all views' masked points in one frame, outliers rejected, then corrected
  for the fact that cameras see only the near surface: the centre of the object's extent between
  its top and the support plane it rests on, rather than the mean of its visible skin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

EPS = 1e-6


@dataclass(frozen=True)
class Plane:
    """A support plane n . p = offset_m, with unit normal pointing up (away from the support)."""

    normal: np.ndarray
    offset_m: float

    def height(self, p: np.ndarray) -> np.ndarray:
        """Signed height [m] of points (..., 3) above the plane."""
        return p @ self.normal - self.offset_m


TABLE_PLANE = Plane(np.array([0.0, 0.0, 1.0]), 0.0)  # sim / robot base frame: table top z = 0


def view_centroid(prob: np.ndarray, points: np.ndarray, valid: np.ndarray) -> np.ndarray | None:
    """Mask-weighted mean of one view's 3D points.

    prob: (H, W) mask probability in [0, 1]; points: (H, W, 3) [m]; valid: (H, W) bool.
    Returns (3,) or None when the mask has no valid pixels.
    """
    sel = valid & (prob > 0)  # only the mask's pixels weigh (a mask is a few % of a view)
    w = prob[sel].astype(np.float64)
    total = w.sum()
    if total < EPS:
        return None
    return (w[:, None] * points[sel]).sum(axis=0) / (total + EPS)


def gather_points(
    probs: list[np.ndarray], points: list[np.ndarray], valid: list[np.ndarray], thresh: float = 0.5
) -> np.ndarray:
    """All views' masked, valid points stacked: (M, 3) [m]."""
    chunks = [p[(m > thresh) & v] for m, p, v in zip(probs, points, valid, strict=True)]
    chunks = [c for c in chunks if len(c)]
    return np.concatenate(chunks, axis=0) if chunks else np.zeros((0, 3))


def reject_outliers(pts: np.ndarray, k: float = 3.0) -> np.ndarray:
    """Drop points farther than k robust sigmas (MAD) from the median, per axis."""
    if len(pts) < 8:
        return pts
    med = np.median(pts, axis=0)
    mad = np.median(np.abs(pts - med), axis=0) * 1.4826 + 1e-4
    keep = np.all(np.abs(pts - med) <= k * mad + 0.01, axis=1)
    return pts[keep] if keep.sum() >= 4 else pts


@dataclass(frozen=True)
class FusedEstimate:
    center_m: np.ndarray  # (3,) corrected centre
    skin_mean_m: np.ndarray  # (3,) mean of the visible points, uncorrected
    extent_m: np.ndarray  # (3,) robust extent along the plane's axes (u, v, normal)
    n_points: int


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    n = normal / np.linalg.norm(normal)
    a = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(n, a)
    u /= np.linalg.norm(u)
    v = np.cross(n, u)
    return np.stack([u, v, n])  # rows: u, v, n


def fused_centroid(
    pts: np.ndarray, plane: Plane | None = None, lo_pct: float = 2.0, hi_pct: float = 98.0
) -> FusedEstimate | None:
    """Centre of an object from its fused visible points (M, 3).

    With a support plane: the centre along the normal is halfway between the object's top and
    the plane (objects rest on it; cameras rarely see the bottom). Across the plane, the
    midpoint of the robust extent, which is unbiased when the views surround the object.
    Without a plane: the midpoint of the robust extent along each axis.
    """
    pts = reject_outliers(np.asarray(pts, dtype=np.float64))
    if len(pts) < 4:
        return None
    skin = pts.mean(axis=0)
    if plane is None:
        lo, hi = np.percentile(pts, [lo_pct, hi_pct], axis=0)
        return FusedEstimate((lo + hi) / 2, skin, hi - lo, len(pts))
    B = _plane_basis(plane.normal)
    local = pts @ B.T  # (M, 3) in (u, v, n) coordinates
    lo, hi = np.percentile(local, [lo_pct, hi_pct], axis=0)
    center_local = (lo + hi) / 2
    top = hi[2]
    bottom = plane.offset_m if top > plane.offset_m else lo[2]
    center_local[2] = (top + bottom) / 2
    extent = hi - lo
    extent[2] = top - bottom
    return FusedEstimate(center_local @ B, skin, extent, len(pts))


def fit_support_plane(
    points: np.ndarray,
    rng: np.random.Generator,
    iters: int = 200,
    tol_m: float = 0.005,
    viewpoints_m: np.ndarray | None = None,
) -> Plane | None:
    """RANSAC the dominant plane of a cloud (N, 3), e.g. the table in a pose-free frame.

    The normal is oriented towards the cameras (viewpoints_m (V, 3): the camera centres, which
    look down at the support surface). Without viewpoints, towards the side where most
    off-plane points lie — fragile when a floor is visible past the table edge.
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) < 50:
        return None
    # the hypotheses are drawn one by one (the generator's stream as before) and scored all
    # at once, in one (N, iters) array of point-plane distances
    s = np.stack([pts[rng.choice(len(pts), 3, replace=False)] for _ in range(iters)])
    a, b = s[:, 1] - s[:, 0], s[:, 2] - s[:, 0]
    n = np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                  a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)  # fmt: skip
    nn = np.linalg.norm(n, axis=1)
    ok = nn >= 1e-9
    if not ok.any():
        return None
    n, s0 = n[ok] / nn[ok, None], s[ok, 0]
    # (N, iters) by broadcasting, not a BLAS matmul: OpenBLAS's threads spin on after one and
    # halve the speed of the image encoder that runs next (45 -> 90 ms measured)
    dist = pts[:, :1] * n[:, 0] + pts[:, 1:2] * n[:, 1] + pts[:, 2:] * n[:, 2]
    dist -= np.einsum("ij,ij->i", n, s0)
    np.abs(dist, out=dist)
    counts = np.count_nonzero(dist < tol_m, axis=0)
    k = int(np.argmax(counts))  # the first best, as the loop kept it
    if counts[k] == 0:
        return None
    inl = dist[:, k] < tol_m  # the inliers it was counted by
    q = pts[inl]  # least-squares refit on the inliers
    c0 = q.mean(axis=0)
    _, _, vt = np.linalg.svd(q - c0, full_matrices=False)
    n = vt[2]
    off = float(n @ c0)
    if viewpoints_m is not None and len(viewpoints_m):
        side = np.median(np.asarray(viewpoints_m, dtype=np.float64) @ n - off)
    else:
        above = pts[~inl] @ n - off
        side = np.median(above) if len(above) else 1.0
    if side < 0:
        n, off = -n, -off
    return Plane(n, off)
