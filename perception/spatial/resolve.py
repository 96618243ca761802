"""Resolve a typed command parse over 3D candidates (pure functions, robot or camera frame).

The parse (``perception.language.parse``) says what to select; this module says which
candidate that is, from centroids [m], extents [m] and scores alone (no language model):

- references first: a reference with its own rank is selected by it; a plain reference with
  several candidates takes the best-scoring one, or is ambiguous without scores (ground truth);
  "between the two cubes" needs exactly two;
- a relation filters the targets against the reference (``selection.relation_holds`` for the
  directional relations, ``near`` within ``SpatialConvention.near_max_m``, ``inside`` within the
  reference's footprint and above its bottom, ``between`` near the segment joining the two
  references); the superlatives ``closest_to`` / ``farthest_from`` rank by distance to it;
- a rank (nearest, leftmost, second from the right, tallest, ...) orders the remaining
  candidates; nearest / farthest measure from the robot base or, anchored on the operator
  ("closest to me"), from ``SpatialConvention.operator_xy_m`` behind it; an ordinal beyond the
  number of candidates selects nothing, with that reason;
- a positive size word beside a rank keeps the candidates on that side of the largest size gap
  ("the small cube on the left": among the small cubes).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from perception.language.parse import CommandParse, ObjectPhrase, Rank
from perception.spatial.selection import (
    Candidates,
    Selection,
    SpatialConvention,
    as_centroids,
    footprint_overlap,
    relation_holds,
    same_object,
    select_by_criterion,
)

SIZE_GAP_RATIO = 1.5  # the size split of a positive size word needs this ratio across the gap
BETWEEN_T = (0.15, 0.85)  # where along the segment joining the two references
BETWEEN_LATERAL = 0.4  # at most this fraction of the segment's length off it


def _take(c: Candidates, idx: Sequence[int]) -> Candidates:
    return Candidates(*(None if a is None else np.asarray(a)[list(idx)] for a in c))


def _heights(c: Candidates) -> np.ndarray:
    if c.extents_m is None:
        raise ValueError("tallest / shortest need extents_m")
    return np.asarray(c.extents_m, float)[:, 2]


def select_by_rank(c: Candidates, rank: Rank, conv: SpatialConvention) -> Selection:
    """A ranking qualifier over candidates (criteria of selection plus tallest / shortest and
    the operator anchor)."""
    crit, k = rank.criterion, rank.ordinal or 1
    pts = as_centroids(c.centroids_m, "centroids_m")
    n = len(pts)
    if n == 0:
        return Selection(None, crit, None, False, reason="no candidates")
    if crit in ("tallest", "shortest") or (rank.anchor == "operator" and conv.frame == "robot"):
        if crit in ("tallest", "shortest"):
            key, desc, tol = _heights(c), crit == "tallest", conv.tie_margin_m / 2
        else:
            d = np.linalg.norm(pts[:, :2] - np.asarray(conv.operator_xy_m), axis=1)
            key, desc, tol = d, crit == "farthest", conv.tie_margin_m
        if k > n:
            return Selection(None, crit, None, False, reason=_beyond(k, n))
        order = np.argsort(-key if desc else key, kind="stable")
        i = int(order[k - 1])
        amb = any(abs(float(key[order[j]] - key[i])) < tol for j in (k - 2, k) if 0 <= j < n)
        return Selection(i, crit, float(key[i]), bool(amb), reason=f"rank {k} by {crit}")
    sel = select_by_criterion(c, crit, rank.ordinal, conv)
    if sel.index is None and k > n:
        return sel._replace(reason=_beyond(k, n))
    if rank.implicit_direction and sel.index is not None:
        sel = sel._replace(reason=sel.reason + " (an ordinal with no side counts from the left)")
    return sel


def _beyond(k: int, n: int) -> str:
    return f"asked for number {k}, but there {'is' if n == 1 else 'are'} only {n}"


def size_split(c: Candidates, criterion: str) -> list[int]:
    """The candidates on the ``criterion`` side of the largest size gap (all when no gap of
    SIZE_GAP_RATIO exists)."""
    n = len(np.asarray(c.centroids_m))
    if n < 2:
        return list(range(n))
    if criterion in ("tallest", "shortest"):
        s = _heights(c)
    else:
        s = np.asarray(c.sizes if c.sizes is not None else np.prod(c.extents_m, axis=1), float)
    order = np.argsort(s, kind="stable")
    ratios = s[order][1:] / np.maximum(s[order][:-1], 1e-12)
    j = int(np.argmax(ratios))
    if ratios[j] < SIZE_GAP_RATIO:
        return list(range(n))
    small, large = order[: j + 1], order[j + 1 :]
    keep = small if criterion in ("smallest", "shortest") else large
    return sorted(int(i) for i in keep)


def _reference_index(
    phrase: ObjectPhrase, c: Candidates, conv: SpatialConvention
) -> tuple[int | None, str]:
    n = len(np.asarray(c.centroids_m))
    if n == 0:
        return None, "reference not found"
    if phrase.rank is not None:
        sel = select_by_rank(c, phrase.rank, conv)
        if sel.index is None or sel.ambiguous:
            return None, "reference: " + sel.reason + (" (ambiguous)" if sel.ambiguous else "")
        return sel.index, ""
    if n == 1:
        return 0, ""
    if c.scores is not None:
        return int(np.argmax(np.asarray(c.scores, float))), ""
    return None, f"{n} objects match the reference {phrase.phrase or 'object'!r}"


def resolve(
    parse: CommandParse,
    targets: Candidates,
    references: Sequence[Candidates] = (),
    conv: SpatialConvention = SpatialConvention(),  # noqa: B008 (frozen)
) -> Selection:
    """The target candidate ``parse`` names. references: the candidates of each reference
    phrase of ``parse.relation`` (in order; the same ones twice for "between the two Xs")."""
    t = parse.target
    idx = list(range(len(np.asarray(targets.centroids_m))))
    if t.size_filter is not None and idx:
        idx = size_split(targets, t.size_filter)
    sub = _take(targets, idx)
    rel = parse.relation
    if rel is None:
        sel = _plain_or_rank(t, sub, conv)
    else:
        if len(references) != len(rel.references):
            raise ValueError(f"{rel.kind} needs {len(rel.references)} reference candidate sets")
        sel, j = _relation(parse, sub, references, conv)
        sel = sel._replace(reference_index=j)
    if sel.index is not None:
        sel = sel._replace(index=idx[sel.index])
    return sel


def _plain_or_rank(t: ObjectPhrase, c: Candidates, conv: SpatialConvention) -> Selection:
    n = len(np.asarray(c.centroids_m))
    if t.rank is not None:
        return select_by_rank(c, t.rank, conv)
    if n == 0:
        return Selection(None, "none", None, False, reason="no candidates")
    if c.scores is not None:
        i = int(np.argmax(np.asarray(c.scores, float)))
        return Selection(i, "score", float(np.asarray(c.scores)[i]), False, reason="highest score")
    return Selection(
        0, "none", None, n > 1,
        reason="single candidate" if n == 1 else f"{n} candidates and no qualifier",
    )  # fmt: skip


def _relation(
    parse: CommandParse,
    targets: Candidates,
    references: Sequence[Candidates],
    conv: SpatialConvention,
) -> tuple[Selection, int | None]:
    """(selection, index of the first reference used)."""
    rel, first_ref = parse.relation, None
    t = as_centroids(targets.centroids_m, "target centroids_m")
    if len(t) == 0:
        return Selection(None, rel.kind, None, False, reason="no target candidates"), first_ref
    same_phrase = len(rel.references) == 2 and rel.references[0] == rel.references[1]
    if same_phrase:  # "between the two cubes"
        r = references[0]
        m = len(np.asarray(r.centroids_m))
        if m != 2:
            return Selection(
                None, rel.kind, None, False, reason=f"expected two, found {m}"
            ), first_ref
        ref_pts = [np.asarray(r.centroids_m, float)[k] for k in (0, 1)]
        ref_ext = [None if r.extents_m is None else np.asarray(r.extents_m)[k] for k in (0, 1)]
    else:
        ref_pts, ref_ext = [], []
        for phrase, r in zip(rel.references, references, strict=True):
            j, why = _reference_index(phrase, r, conv)
            if j is None:
                return Selection(None, rel.kind, None, False, reason=why), first_ref
            first_ref = j if first_ref is None else first_ref
            ref_pts.append(np.asarray(r.centroids_m, float)[j])
            ref_ext.append(None if r.extents_m is None else np.asarray(r.extents_m)[j])
    te = targets.extents_m
    not_ref = np.ones(len(t), bool)
    for p, e in zip(ref_pts, ref_ext, strict=True):
        not_ref &= ~same_object(np.linalg.norm(t - p, axis=1), te, e)
    kind = rel.kind
    if kind in ("closest_to", "farthest_from"):
        d = np.linalg.norm(t - ref_pts[0], axis=1)
        return _rank_within(
            parse.target, targets, not_ref, d, kind == "farthest_from", kind, conv
        ), first_ref
    if kind == "between":
        a, b = ref_pts[0][:2], ref_pts[1][:2]
        ab = b - a
        length = float(np.linalg.norm(ab))
        if length < 1e-6:
            return Selection(
                None, kind, None, False, reason="the two references coincide"
            ), first_ref
        s = (t[:, :2] - a) @ ab / length**2
        lateral = np.abs((t[:, 0] - a[0]) * ab[1] - (t[:, 1] - a[1]) * ab[0]) / length
        ok = not_ref & (s > BETWEEN_T[0]) & (s < BETWEEN_T[1])
        ok &= lateral < BETWEEN_LATERAL * length
        return _rank_within(parse.target, targets, ok, lateral, False, kind, conv), first_ref
    r, re_ = ref_pts[0], ref_ext[0]
    d = np.linalg.norm(t - r, axis=1)
    if kind == "inside":
        bottom = r[2] - (0.0 if re_ is None else float(re_[2]) / 2)
        ok = footprint_overlap(t, r, te, re_, conv) & (t[:, 2] > bottom) & (d > 0)
    elif kind == "near":
        ok = d <= conv.near_max_m
    else:
        ok = relation_holds(kind, t, r, conv, footprint_overlap(t, r, te, re_, conv))
    return _rank_within(parse.target, targets, ok & not_ref, d, False, kind, conv), first_ref


def _rank_within(
    target: ObjectPhrase,
    c: Candidates,
    ok: np.ndarray,
    key: np.ndarray,
    desc: bool,
    kind: str,
    conv: SpatialConvention,
) -> Selection:
    """Among the candidates satisfying the relation: the target's own rank if it has one,
    else the best by ``key`` (ambiguous when the runner-up is within the tie margin)."""
    keep = [int(i) for i in np.flatnonzero(ok)]
    if not keep:
        return Selection(None, kind, None, False, reason=f"no candidate is {kind} the reference")
    if target.rank is not None:
        sel = select_by_rank(_take(c, keep), target.rank, conv)
        return sel if sel.index is None else sel._replace(index=keep[sel.index])
    k = np.asarray(key, float)[keep]
    order = np.argsort(-k if desc else k, kind="stable")
    i = int(order[0])
    amb = len(keep) > 1 and abs(float(k[order[1]] - k[i])) < conv.tie_margin_m
    return Selection(keep[i], kind, float(k[i]), bool(amb), reason=f"best {kind} the reference")
