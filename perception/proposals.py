"""Per-view proposals from mask probabilities: one per object, so instances can be told apart.

A backbone alone gives one semantic mask per view (all instances of the phrase together); a
decoder gives Q query masks, and one of them may still span two objects. Both are cut into
8-connected components, each component again where it spans a depth gap (two objects that
overlap in the image stand apart in 3D), before perception.instances merges them across views.
Pure numpy (+ OpenCV connected components).
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from perception.nearest import nearest_owner
from perception.result import Instance

SAME_INSTANCE_M = 0.03  # two phrases' instances closer than this are one object [m]


class Proposal(NamedTuple):
    """One phrase's proposals before selection. instances: 3D instances, best score first;
    presence: the object-present value by the calibrated rule; probs: (N, M, H, W) proposal
    probability maps (instances' members index them); model_probs: (N, Q, H, W) the model's
    own masks before they were cut into proposals (a decoder's Q queries; without a decoder
    the same as probs), what an oracle "best query" is taken over."""

    instances: list[Instance]
    presence: float
    probs: np.ndarray
    model_probs: np.ndarray
    labels: tuple[str, ...] = ()  # per instance, the phrase that found it (merged proposals)
    contested: tuple[Instance, ...] = ()  # instances the class competition dropped
    found_by: str = "phrase"  # or perception.recognition.RECOGNISED: presence is its probability


def merge_proposals(props: list[Proposal], labels: list[str]) -> Proposal:
    """Several phrases' proposals as one ("the red one": every class with that colour): their
    instances together (member indices shifted into the stacked maps), the same object found
    by two phrases kept once at its better score, each labelled with its phrase's label (the
    class, for the grasp planner); presence the best of them."""
    offsets = np.cumsum([0] + [p.probs.shape[1] for p in props[:-1]])
    merged: list[tuple[Instance, str]] = []
    for p, off, label in zip(props, offsets, labels, strict=True):
        for inst in p.instances:
            members = tuple((v, int(q + off)) for v, q in inst.members)
            merged.append((dataclasses.replace(inst, members=members), label))
    merged.sort(key=lambda il: -il[0].score)
    kept: list[tuple[Instance, str]] = []
    for inst, label in merged:
        if all(np.linalg.norm(inst.center_m - k.center_m) >= SAME_INSTANCE_M for k, _ in kept):
            kept.append((inst, label))
    return Proposal(
        [i for i, _ in kept],
        max(p.presence for p in props),
        np.concatenate([p.probs for p in props], axis=1),
        np.concatenate([p.model_probs for p in props], axis=1),
        tuple(label for _, label in kept),
    )


def present_proposals(
    props: list[Proposal], labels: list[str], threshold: float | None
) -> tuple[list[Proposal], list[str]]:
    """The phrases of a many-class query ("the smallest thing", "the tin": can or canister)
    whose own presence reaches ``threshold``, with their labels: a class the calibrated rule
    calls absent brings no candidates. All of them when none does (the merged presence then
    reports not found) or without a threshold."""
    if threshold is None or not any(p.presence >= threshold for p in props):
        return props, labels
    keep = [i for i, p in enumerate(props) if p.presence >= threshold]
    return [props[i] for i in keep], [labels[i] for i in keep]


def split_components(
    probs: np.ndarray,
    view_presence: np.ndarray,
    mask_threshold: float = 0.5,
    min_pixels: int = 6,
    points: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    gap_m: float = 0.02,
) -> tuple[np.ndarray, np.ndarray]:
    """A semantic mask per view (one per phrase, all instances together, as a backbone alone
    gives) -> one proposal per object, so instances can be told apart: its 8-connected
    components, each further cut where it spans a depth gap (with ``points``), since two
    objects that overlap in the image are one blob there but stand apart in 3D.

    probs: (N, 1, H, W) probabilities; view_presence: (N,) presence probabilities;
    points: (N, H, W, 3) [m] and valid: (N, H, W), optional; gap_m: see ``split_by_depth``.
    Returns probs (N, M, H, W) (zero outside each proposal) and scores (N, M) = presence x the
    mean probability inside the proposal (0 for padding)."""
    N = probs.shape[0]
    if probs.ndim != 4 or probs.shape[1] != 1 or view_presence.shape != (N,):
        raise ValueError(f"probs must be (N, 1, H, W), presence (N,): {probs.shape}")
    _check_points(probs, points, valid)
    per_view = [
        [
            (c, probs[v, 0], float(view_presence[v]) * float(probs[v, 0][c].mean()))
            for c in _pieces(probs[v, 0], mask_threshold, min_pixels, points, valid, v, gap_m)
        ]
        for v in range(N)
    ]
    return _pack(per_view, probs.shape[2:])


def split_queries(
    probs: np.ndarray,
    scores: np.ndarray,
    score_threshold: float = 0.3,
    mask_threshold: float = 0.5,
    min_pixels: int = 6,
    points: np.ndarray | None = None,
    valid: np.ndarray | None = None,
    gap_m: float = 0.02,
) -> tuple[np.ndarray, np.ndarray]:
    """A decoder's query masks -> the same per-object proposals: each confident query's mask
    (score >= score_threshold) cut into its connected components and depth pieces, each piece
    keeping its query's score. A query whose mask spans two objects (it follows the backbone's
    union mask) would otherwise be one candidate between them.

    probs: (N, Q, H, W); scores: (N, Q); points / valid / gap_m as in ``split_components``.
    Returns probs (N, M, H, W) and scores (N, M), zero-padded."""
    N, Q = scores.shape
    if probs.ndim != 4 or probs.shape[:2] != (N, Q):
        raise ValueError(f"probs must be (N, Q, H, W) with scores (N, Q): {probs.shape}")
    _check_points(probs, points, valid)
    per_view = []
    for v in range(N):
        keep = [q for q in np.argsort(-scores[v]) if scores[v, q] >= score_threshold]
        per_view.append(
            [
                (c, probs[v, q], float(scores[v, q]))
                for q in keep
                for c in _pieces(probs[v, q], mask_threshold, min_pixels, points, valid, v, gap_m)
            ]
        )
    return _pack(per_view, probs.shape[2:])


def _pack(per_view, hw) -> tuple[np.ndarray, np.ndarray]:
    """Per view a list of (mask (H, W) bool, probability map, score) -> probs (N, M, H, W), zero
    outside each mask, and scores (N, M), zero-padded to the most pieces of any view."""
    M = max(1, max(len(p) for p in per_view))
    out = np.zeros((len(per_view), M, *hw), np.float32)
    scores = np.zeros((len(per_view), M), np.float32)
    for v, pieces in enumerate(per_view):
        for m, (mask, prob, score) in enumerate(pieces):
            out[v, m] = np.where(mask, prob, 0.0)
            scores[v, m] = score
    return out, scores


def _check_points(probs: np.ndarray, points, valid) -> None:
    N, _, H, W = probs.shape
    if points is not None and (
        points.shape != (N, H, W, 3) or valid is None or valid.shape != points.shape[:3]
    ):
        raise ValueError(f"points must be (N, H, W, 3) with valid (N, H, W): {points.shape}")


def _pieces(prob, mask_threshold, min_pixels, points, valid, v, gap_m) -> list[np.ndarray]:
    """One view's probability map (H, W) -> its 8-connected components of at least min_pixels,
    each cut at depth gaps when ``points`` are given."""
    import cv2

    n, lab = cv2.connectedComponents((prob > mask_threshold).astype(np.uint8), None, 8)
    cs = [c for c in (lab == k for k in range(1, n)) if c.sum() >= min_pixels]
    if points is not None and gap_m > 0:
        cs = [p for c in cs for p in split_by_depth(c, points[v], valid[v], gap_m, min_pixels)]
    return cs


def split_by_depth(
    mask: np.ndarray,
    points: np.ndarray,
    valid: np.ndarray,
    gap_m: float = 0.02,
    min_pixels: int = 6,
) -> list[np.ndarray]:
    """Cut one image blob into the pieces that are apart in 3D.

    Pixels with a neighbour farther than the threshold in 3D are set aside (threshold:
    ``gap_m``, or 2.5 x the blob's median neighbour spacing where that is larger; x sqrt 2 on
    diagonals), the rest split into 8-connected pieces (so each piece is continuous in 3D), and
    every blob pixel goes to the piece with the nearest 3D point. Pieces that then meet across
    any pixel edge shorter than the threshold are one surface and rejoin (a bowl's inside and
    outside meet along the sides of its rim); only pieces of at least ``min_pixels`` count.
    Adjacent pixels of distinct objects measured >= 3 cm apart on the sim data, and of one
    surface mostly < 2 cm (a pixel spans ~8 mm at 1 m).
    mask / valid: (H, W) bool; points: (H, W, 3) [m]. Returns a list of (H, W) bool masks."""
    m = mask & valid
    if m.sum() < 2 * min_pixels:
        return [mask]
    # work on the blob's bounding box (the cost is then per blob, not per image)
    rows, cols = np.nonzero(mask)
    box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
    crop = _split_crop(m[box], points[box], gap_m, min_pixels)
    if crop is None:
        return [mask]
    pieces = []
    for c in crop:
        full = np.zeros_like(mask)
        full[box] = c
        pieces.append(full)
    # invalid-depth pixels of the blob stay with its largest piece
    biggest = max(range(len(pieces)), key=lambda i: pieces[i].sum())
    pieces[biggest] |= mask & ~m
    return [p for p in pieces if p.sum() >= min_pixels]


def _split_crop(m: np.ndarray, points: np.ndarray, gap_m: float, min_pixels: int):
    """split_by_depth on a cropped valid blob ``m``: its pieces, or None when it is one."""
    import cv2

    H, W = m.shape
    steps = ((0, 1), (1, 0), (1, 1), (1, -1))
    pairs = []
    for dy, dx in steps:
        a = (slice(0, H - dy), slice(max(0, -dx), W - max(0, dx)))
        b = (slice(dy, H), slice(max(0, dx), W - max(0, -dx)))
        both = m[a] & m[b]
        pairs.append((a, b, both, np.linalg.norm(points[a] - points[b], axis=-1)))
    # the threshold follows the blob's own pixel footprint, so coarse cameras do not cut
    # every surface: at least 2.5 x its median neighbour spacing, per unit step length
    spacing = float(np.median(np.concatenate([d[ok] for _, _, ok, d in pairs[:2]])))
    thr = max(gap_m, 2.5 * spacing)
    cut = np.zeros_like(m)
    for (dy, dx), (a, b, both, d) in zip(steps, pairs, strict=True):
        far = both & (d > thr * np.hypot(dy, dx))
        cut[a] |= far
        cut[b] |= far
    if not cut.any():
        return None
    n, lab = cv2.connectedComponents((m & ~cut).astype(np.uint8), None, 8)
    sizes = np.bincount(lab[m & ~cut], minlength=n)
    big = [k for k in range(1, n) if sizes[k] >= min_pixels]
    if len(big) < 2:
        return None
    ys, xs = np.nonzero(m)
    pts = points[ys, xs]
    subs = [own[:: max(1, len(own) // 300)] for own in (points[lab == k] for k in big)]
    owner = np.full((H, W), -1)
    owner[ys, xs] = nearest_owner(pts, subs)
    # pieces that meet anywhere across a pixel edge that is not a depth gap are one surface
    # (setting aside whole pixels also drops the near edges beside a gap: a bowl's rim
    # meets its inside along the sides, not across the front)
    root = list(range(len(big)))

    def find(i: int) -> int:
        while root[i] != i:
            i = root[i]
        return i

    for (dy, dx), (a, b, both, d) in zip(steps, pairs, strict=True):
        la, lb = owner[a], owner[b]
        near = both & (la != lb) & (d <= thr * np.hypot(dy, dx))
        for i, j in {(int(x), int(y)) for x, y in zip(la[near], lb[near], strict=True)}:
            root[find(j)] = find(i)
    groups = sorted({find(i) for i in range(len(big))})
    if len(groups) < 2:
        return None
    label = np.where(owner >= 0, np.array([find(i) for i in range(len(big))])[owner], -1)
    return [label == g for g in groups]
