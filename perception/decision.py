"""From one query's 3D instances to an answer: found, not found or ambiguous (pure function)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from perception.language.parse import CommandParse
from perception.result import AMBIGUOUS, FOUND, NOT_FOUND, Instance, LocateResult
from perception.spatial.resolve import resolve
from perception.spatial.selection import Candidates, SpatialConvention


class Decision(NamedTuple):
    """status (found / not_found / ambiguous), message, the chosen target and reference
    instance indices, and the selection's reason."""

    status: str
    message: str
    index: int | None = None
    reference_index: int | None = None
    reason: str = ""


def candidates(instances: list[Instance]) -> Candidates:
    """Instances as spatial-selection candidates (centres [m], volumes [m^3], extents, scores)."""
    return Candidates(
        np.array([i.center_m for i in instances]),
        sizes=np.array([float(np.prod(np.maximum(i.extent_m, 1e-3))) for i in instances]),
        extents_m=np.array([i.extent_m for i in instances]),
        scores=np.array([i.score for i in instances]),
    )


def decide(
    parse: CommandParse,
    targets: list[Instance],
    refs: Sequence[list[Instance]],
    presence: float,
    threshold: float,
    rule: str,
    convention: SpatialConvention,
    ambiguity_margin: float,
    candidate_threshold: float | None = None,
) -> Decision:
    """parse: the command's CommandParse; targets: instances of the target phrase (best score
    first); refs: one instance list per reference phrase of ``parse.relation`` (empty lists
    where that reference is absent); presence: the target's value by the presence ``rule``,
    absent below ``threshold``; a plain query whose runner-up instance scores within
    ``ambiguity_margin`` of the best is ambiguous.

    candidate_threshold: when the instances' scores are themselves presence values (the
    instance-consensus rule), an instance below it is by that same calibrated rule not the
    object, so it is no candidate for spatial selection either: otherwise a weak false
    positive (a cube half-read as a sphere) wins "the smallest sphere" or "the cup near the
    plate". The returned indices still index ``targets`` / the first reference list."""
    if candidate_threshold is not None:
        keep = [i for i, t in enumerate(targets) if t.score >= candidate_threshold]
        keep_r = [[i for i, r in enumerate(rs) if r.score >= candidate_threshold] for rs in refs]
        kept_refs = [[rs[i] for i in k] for rs, k in zip(refs, keep_r, strict=True)]
        d = decide(
            parse, [targets[i] for i in keep], kept_refs, presence, threshold, rule, convention,
            ambiguity_margin,
        )  # fmt: skip
        return d._replace(
            index=None if d.index is None else keep[d.index],
            reference_index=None if d.reference_index is None else keep_r[0][d.reference_index],
        )
    what = parse.target.surface or parse.target.phrase or "object"
    if presence < threshold or not targets:
        why = (
            f"presence {presence:.2f} < {threshold:.3f}, {rule}"
            if presence < threshold
            else ("no confident mask")
        )
        return Decision(NOT_FOUND, f"no {what!r} found ({why})", reason=why)
    rel = parse.relation
    if rel is not None:
        for phrase, rs in zip(rel.references, refs, strict=True):
            if not rs:
                msg = f"reference {phrase.surface or phrase.phrase or 'object'!r} not found"
                return Decision(NOT_FOUND, msg, reason=msg)
    sel = resolve(parse, candidates(targets), [candidates(r) for r in refs], convention)
    if sel.index is None:
        return Decision(
            NOT_FOUND, f"nothing satisfies {parse.text!r}: {sel.reason}", reason=sel.reason
        )
    if sel.ambiguous:
        msg = f"{parse.text!r} is ambiguous: {sel.reason}"
        return Decision(AMBIGUOUS, msg, sel.index, sel.reference_index, sel.reason)
    plain = rel is None and parse.target.rank is None
    if plain and len(targets) > 1:
        best, second = targets[0].score, targets[1].score
        if best - second < ambiguity_margin:
            msg = (
                f"{len(targets)} objects match {what!r} with scores "
                f"{best:.2f} and {second:.2f}; add a qualifier (e.g. 'leftmost')"
            )
            return Decision(AMBIGUOUS, msg, 0, None, "several similar-scoring instances")
    return Decision(FOUND, f"found {parse.text!r}", sel.index, sel.reference_index, sel.reason)


def locate_result(
    text: str,
    parsed: CommandParse,
    geo,
    decision: Decision,
    targets: list[Instance],
    refs: list[Instance],
    presence: float,
    probs: np.ndarray,
    labels: tuple[str, ...],
    mask_threshold: float,
    timings: dict,
    contested: tuple[Instance, ...] = (),
) -> LocateResult:
    """The LocateResult of a decision: the chosen instance's per-view masks (probs (N, M, H, W)
    at ``mask_threshold``), centroids, extent and class (its phrase's label for a generic
    head), with every candidate and those the class competition dropped (``contested``); geo:
    the capture's SceneGeometry."""
    N, (H, W) = geo.n_views, geo.hw
    masks = np.zeros((N, H, W), bool)
    pmaps = np.zeros((N, H, W), np.float32)
    idx = decision.index
    chosen = targets[idx] if idx is not None else None
    view_scores = np.zeros(N)
    c_view = chosen_view = chosen_class = None
    if chosen is not None:
        for v, q in chosen.members:
            pmaps[v] = probs[v, q]
            masks[v] = probs[v, q] > mask_threshold
        view_scores = np.array(chosen.view_scores)
        chosen_view = int(np.argmax(view_scores))
        c_view = chosen.view_centroids_m[chosen_view]
        chosen_class = labels[idx] if labels else parsed.target.head
    return LocateResult(
        text=text,
        parsed=parsed,
        substitutions=tuple(m for p in parsed.phrases for m in p.substitutions),
        status=decision.status,
        message=decision.message,
        frame=geo.frame,
        presence_prob=presence,
        masks=masks,
        probs=pmaps,
        view_scores=view_scores,
        centroid_m=None if chosen is None else chosen.center_m,
        centroid_view_m=c_view,
        per_view_centroids_m=(chosen.view_centroids_m if chosen else (None,) * N),
        chosen_view=chosen_view,
        extent_m=None if chosen is None else chosen.extent_m,
        candidates=tuple(targets),
        contested=tuple(contested),
        chosen_index=idx,
        references=tuple(refs),
        reference_index=decision.reference_index,
        selection_reason=decision.reason,
        view_names=geo.view_names,
        timings_s=timings,
        chosen_class=chosen_class,
    )
