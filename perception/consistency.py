"""Multi-view consistency of one 3D instance's masks (pure numpy).

Two objects that touch at equal depth in one view are one blob there, and the depth split
cannot cut it; a mask can also bleed onto a neighbour. Another view that sees the two apart
knows better. So each pixel of a member mask is lifted to 3D and checked in the instance's
other member views: a view where that 3D point is visible (its own pixel there lies within
``tol_m`` of it: not occluded, not out of frame, not the object's far side) votes to keep the
pixel if it falls inside (a one-pixel dilation of) that view's member mask, else to drop it.
A pixel goes when drop votes outnumber keep votes; pixels no other view sees stay.
"""

from __future__ import annotations

import numpy as np

from perception.geometry.base import project_to_pixels


def consistent_masks(
    masks: list[np.ndarray],
    views: list[int],
    points: np.ndarray,
    valid: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    tol_m: float = 0.015,
) -> list[np.ndarray]:
    """masks: one (H, W) bool mask per member view ``views`` (distinct view indices);
    points: (N, H, W, 3) [m] in the frame of T_world_cam (N, 4, 4); valid: (N, H, W); K:
    (N, 3, 3). Returns the masks with the pixels the other member views contradict removed."""
    import cv2

    if len(masks) != len(views) or len(set(views)) != len(views):
        raise ValueError(f"one mask per distinct view: {len(masks)} masks, views {views}")
    if len(masks) < 2:
        return list(masks)
    H, W = valid.shape[1:]
    kernel = np.ones((3, 3), np.uint8)
    grown = [cv2.dilate(m.astype(np.uint8), kernel).astype(bool) for m in masks]
    out = []
    for a, (mask, va) in enumerate(zip(masks, views, strict=True)):
        rows, cols = np.nonzero(mask)
        p = points[va][rows, cols]
        keep = np.zeros(len(p), int)
        drop = np.zeros(len(p), int)
        for b, vb in enumerate(views):
            if b == a:
                continue
            idx, r, c = project_to_pixels(p, K[vb], T_world_cam[vb], (H, W))
            seen = valid[vb][r, c] & (np.linalg.norm(points[vb][r, c] - p[idx], axis=1) < tol_m)
            hit = grown[b][r, c]
            keep[idx[seen & hit]] += 1
            drop[idx[seen & ~hit]] += 1
        kept = np.zeros_like(mask)
        ok = drop <= keep
        kept[rows[ok], cols[ok]] = True
        out.append(kept)
    return out
