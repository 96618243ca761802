"""Exact nearest neighbours between 3D point clouds.

``nearest_distances``: the clouds perception compares pairwise (an instance's subsampled
points against a group's) hold hundreds to a few thousand points, where a chunked numpy brute
force is as fast as a KD-tree. ``nearest_owner``: one blob's pixels against every piece it
was cut into; on noisy depth a blob falls into tens of pieces, and one KD-tree over all of them
replaces a brute force per piece (27 ms -> a few ms per blob on the shifted world). scipy
is imported there, when a blob is first cut, not with the module (0.5 s cold, as in
perception.geometry.posegraph).
"""

from __future__ import annotations

import numpy as np

MAX_PAIRS = 1 << 21  # distances computed at once (memory: 16 bytes each)


def nearest_distances(queries: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(Q,) distance [m] from each of queries (Q, 3) to its nearest of points (P, 3); inf
    where points is empty."""
    q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.full(len(q), np.inf)
    if len(p) == 0 or len(q) == 0:
        return out
    px, py, pz = p[:, 0], p[:, 1], p[:, 2]
    step = max(1, MAX_PAIRS // len(p))
    for i in range(0, len(q), step):
        c = q[i : i + step]
        # squared distances summed axis by axis in place: no (Q, P, 3) difference array, and
        # the square root once per query (4x the speed of one einsum over it)
        acc = np.subtract.outer(c[:, 0], px)
        acc *= acc
        t = np.subtract.outer(c[:, 1], py)
        t *= t
        acc += t
        np.subtract.outer(c[:, 2], pz, out=t)
        t *= t
        acc += t
        out[i : i + step] = np.sqrt(acc.min(axis=1))
    return out


def nearest_owner(queries: np.ndarray, clouds: list[np.ndarray]) -> np.ndarray:
    """(Q,) index into clouds of the cloud (each (P_i, 3), at least one non-empty) that holds
    each of queries' (Q, 3) nearest point: the argmin over i of its distance to cloud i."""
    from scipy.spatial import cKDTree

    q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
    pts = [np.asarray(c, dtype=np.float64).reshape(-1, 3) for c in clouds]
    label = np.concatenate([np.full(len(c), i) for i, c in enumerate(pts)])
    if len(q) == 0:
        return np.zeros(0, int)
    _, idx = cKDTree(np.concatenate(pts)).query(q, k=1)
    return label[idx]
