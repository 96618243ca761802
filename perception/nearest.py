"""Exact nearest-neighbour distances between small 3D point clouds (numpy, brute force).

The clouds perception compares (an instance's subsampled points, a blob's pixels against a few
hundred points of each piece) hold hundreds to a few thousand points, where a chunked brute
force is as fast as a KD-tree and needs no scipy import on the first query (0.4 s cold).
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
