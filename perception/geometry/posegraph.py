"""Pose-graph pieces of the pose-free provider: matched view pairs (edges), their symmetric
reprojection residuals, the joint refinement of all poses over all edges, guided re-matching
and residual-based pruning. Poses T_w (N, 4, 4) are T_cam0_camk; view 0 stays fixed.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from perception.geometry.base import invert_se3
from perception.geometry.features import Features


class Edge(NamedTuple):
    i: int
    j: int
    T_cj_ci: np.ndarray  # (4, 4) from PnP (points of i, pixels of j)
    idx_i: np.ndarray  # inlier keypoint indices in view i
    idx_j: np.ndarray  # ... and in view j


def rt_to_T(rvec: np.ndarray, tvec: np.ndarray) -> np.ndarray:
    import cv2

    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3))[0]
    T[:3, 3] = np.asarray(tvec, np.float64).reshape(3)
    return T


def _directed(edges: list[Edge], feats: list[Features]):
    """Both directions of every edge: (a, b, X (M, 3) points of view a with depth, uv (M, 2)
    their matched keypoints in view b, sigma (M,) their combined expected noise [px])."""
    for e in edges:
        for a, b, ia, ib in ((e.i, e.j, e.idx_i, e.idx_j), (e.j, e.i, e.idx_j, e.idx_i)):
            X = feats[a].p_cam[ia]
            ok = np.all(np.isfinite(X), axis=1)
            sig = np.hypot(feats[a].sigma_px[ia][ok], feats[b].sigma_px[ib][ok])
            yield a, b, X[ok], feats[b].uv[ib][ok], sig


def residuals(
    T_w: np.ndarray,
    edges: list[Edge],
    feats: list[Features],
    Ks: np.ndarray,
    weighted: bool = True,
) -> list[np.ndarray]:
    """Per edge direction, the symmetric reprojection residuals under poses T_w (N, 4, 4): in
    units of the keypoints' expected noise when weighted, else [px]."""
    out = []
    for a, b, X, uv, sig in _directed(edges, feats):
        T_ba = invert_se3(T_w[b]) @ T_w[a]
        p = X @ T_ba[:3, :3].T + T_ba[:3, 3]
        uvw = p @ Ks[b].T
        z = np.maximum(uvw[:, 2:3], 1e-6)
        scale = sig[:, None] if weighted else 1.0
        out.append(((uvw[:, :2] / z - uv) / scale).ravel())
    return out


def guided(
    e: Edge, T_w: np.ndarray, feats: list[Features], Ks: np.ndarray, radius_px: float
) -> Edge:
    """Re-match pair e: each 3D keypoint of view i projected into j by the current poses picks
    the descriptor-nearest keypoint of j within radius_px, if that descriptor distance is no
    worse than the worst of the pair's verified inliers; each keypoint of j is used once."""
    from scipy.spatial import cKDTree

    fi, fj = feats[e.i], feats[e.j]
    ok = np.flatnonzero(np.all(np.isfinite(fi.p_cam), axis=1))
    T_ji = invert_se3(T_w[e.j]) @ T_w[e.i]
    p = fi.p_cam[ok] @ T_ji[:3, :3].T + T_ji[:3, 3]
    front = p[:, 2] > 1e-6
    ok, p = ok[front], p[front]
    uv = (p @ Ks[e.j].T)[:, :2] / p[:, 2:3]
    di, dj = fi.desc.astype(np.float32), fj.desc.astype(np.float32)
    tau = np.linalg.norm(di[e.idx_i] - dj[e.idx_j], axis=1).max()
    cands = cKDTree(fj.uv).query_ball_point(uv, r=radius_px)
    best: dict[int, tuple[float, int]] = {}
    for a, cs in zip(ok, cands, strict=True):
        if not cs:
            continue
        dist = np.linalg.norm(dj[cs] - di[a], axis=1)
        k = int(np.argmin(dist))
        b = cs[k]
        if dist[k] <= tau and (b not in best or dist[k] < best[b][0]):
            best[b] = (float(dist[k]), int(a))
    if len(best) <= len(e.idx_i):
        return e
    idx_j = np.array(sorted(best), dtype=int)
    idx_i = np.array([best[b][1] for b in idx_j], dtype=int)
    return Edge(e.i, e.j, e.T_cj_ci, idx_i, idx_j)


def prune(e: Edge, T_w: np.ndarray, feats: list[Features], Ks: np.ndarray, max_px: float) -> Edge:
    """Keep the matches whose reprojection error is below max_px in both directions (where
    both ends have depth) under poses T_w; the edge is kept whole if too few survive."""
    keep = np.ones(len(e.idx_i), bool)
    for a, b, ia, ib in ((e.i, e.j, e.idx_i, e.idx_j), (e.j, e.i, e.idx_j, e.idx_i)):
        X = feats[a].p_cam[ia]
        T_ba = invert_se3(T_w[b]) @ T_w[a]
        p = X @ T_ba[:3, :3].T + T_ba[:3, 3]
        uvw = p @ Ks[b].T
        with np.errstate(invalid="ignore", divide="ignore"):
            err = np.linalg.norm(uvw[:, :2] / uvw[:, 2:3] - feats[b].uv[ib], axis=1)
        keep &= ~(err > max_px)  # NaN (no depth at this end) does not reject
    if keep.sum() < 6:
        return e
    return Edge(e.i, e.j, e.T_cj_ci, e.idx_i[keep], e.idx_j[keep])


def jacobian(
    T_w: np.ndarray,
    dR: np.ndarray,
    edges: list[Edge],
    feats: list[Features],
    Ks: np.ndarray,
) -> np.ndarray:
    """d(weighted residuals) / dx for x = [r_1, t_1, ..., r_{N-1}, t_{N-1}] (Rodrigues vector
    and translation of each T_w[k], view 0 fixed), rows in the order of ``residuals``.
    dR: (N, 3, 3, 3), dR[k, i] = dR_k / dr_k[i]. Points p = R_b^T (R_a X + t_a - t_b)."""
    n_par = 6 * (len(T_w) - 1)
    blocks = []
    for a, b, X, _, sig in _directed(edges, feats):
        Ra, ta, Rb, tb = T_w[a, :3, :3], T_w[a, :3, 3], T_w[b, :3, :3], T_w[b, :3, 3]
        q = X @ Ra.T + ta - tb  # view-0 frame
        p = q @ Rb  # R_b^T q, as rows
        K = Ks[b]
        uvw = p @ K.T
        z = np.maximum(uvw[:, 2], 1e-6)
        uv = uvw[:, :2] / z[:, None]
        # d(u, v)/dp of the pinhole projection: (M, 2, 3)
        duv = (K[None, :2, :] - uv[:, :, None] * K[None, 2:3, :]) / z[:, None, None]
        rows = np.zeros((len(X), 2, n_par))
        if a > 0:
            c = 6 * (a - 1)
            dq = np.einsum("ijk,mk->mji", dR[a], X)  # column i: dR_a/dr_i @ X
            rows[:, :, c : c + 3] = duv @ np.einsum("lj,mlk->mjk", Rb, dq)
            rows[:, :, c + 3 : c + 6] = duv @ Rb.T
        if b > 0:
            c = 6 * (b - 1)
            rows[:, :, c : c + 3] = duv @ np.einsum("ilj,ml->mji", dR[b], q)
            rows[:, :, c + 3 : c + 6] -= duv @ Rb.T
        blocks.append((rows / sig[:, None, None]).reshape(-1, n_par))
    return np.concatenate(blocks) if blocks else np.zeros((0, n_par))


def unpack_poses(x: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
    """x (6 (n - 1),) -> T_w (n, 4, 4) with view 0 the identity, and dR (n, 3, 3, 3)."""
    import cv2

    T = np.repeat(np.eye(4)[None], n, axis=0)
    dR = np.zeros((n, 3, 3, 3))
    for k in range(1, n):
        R, J = cv2.Rodrigues(np.asarray(x[6 * (k - 1) : 6 * k - 3], np.float64))
        T[k, :3, :3], T[k, :3, 3] = R, x[6 * k - 3 : 6 * k]
        dR[k] = J.reshape(3, 3, 3)  # J row i: dR/dr_i, row-major
    return T, dR


def refine_joint(
    T_w: np.ndarray, edges: list[Edge], feats: list[Features], Ks: np.ndarray
) -> np.ndarray:
    """All poses but view 0's refined jointly over every edge's weighted symmetric reprojection
    residuals (robust Huber loss, analytic Jacobian)."""
    import cv2
    from scipy.optimize import least_squares

    n = len(T_w)
    x0 = np.concatenate(
        [np.r_[cv2.Rodrigues(T_w[k, :3, :3])[0].ravel(), T_w[k, :3, 3]] for k in range(1, n)]
    )

    def fun(x: np.ndarray) -> np.ndarray:
        return np.concatenate(residuals(unpack_poses(x, n)[0], edges, feats, Ks))

    def jac(x: np.ndarray) -> np.ndarray:
        return jacobian(*unpack_poses(x, n), edges, feats, Ks)

    sol = least_squares(fun, x0, jac=jac, loss="huber", f_scale=1.0, x_scale="jac", max_nfev=100)
    return unpack_poses(sol.x, n)[0]
