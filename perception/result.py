"""Typed results of a localization query."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from perception.language.parse import CommandParse, NotUnderstood

# status values of LocateResult
FOUND = "found"
NOT_FOUND = "not_found"
AMBIGUOUS = "ambiguous"
NOT_UNDERSTOOD = "not_understood"  # the command was refused before perception ran


@dataclass(frozen=True)
class Instance:
    """One 3D object candidate merged from (view, query) masks.

    center_m: (3,) fused centre (near-surface corrected) [m]; skin_mean_m: (3,) mean of the
    visible points; extent_m: (3,) robust extent [m]; score: multi-view consensus in [0, 1]
    (member confidences summed over views and divided by the views that could see it, or by
    all views without cameras; at least InstanceConfig.min_views);
    members: (view index, query index) pairs; n_pixels: mask pixels over all member views;
    view_centroids_m: per view, the paper's mask-weighted centroid or None where unseen;
    seeing_views: the views whose pixels could see it (its score's denominator).
    """

    center_m: np.ndarray
    skin_mean_m: np.ndarray
    extent_m: np.ndarray
    score: float
    members: tuple[tuple[int, int], ...]
    n_pixels: int
    view_centroids_m: tuple[np.ndarray | None, ...]
    view_scores: tuple[float, ...]
    seeing_views: tuple[int, ...] = ()

    @property
    def views(self) -> tuple[int, ...]:
        return tuple(sorted({v for v, _ in self.members}))

    def to_json(self) -> dict:
        return {
            "center_m": self.center_m.tolist(),
            "extent_m": self.extent_m.tolist(),
            "score": self.score,
            "views": list(self.views),
            "n_pixels": self.n_pixels,
        }


@dataclass(frozen=True)
class LocateResult:
    """The answer to one query on one capture.

    masks: (N, H, W) bool and probs: (N, H, W) float32 of the chosen instance per view (all
    False / 0 when nothing was found). centroid_m: (3,) fused centre in ``frame`` [m];
    centroid_view_m: the paper's estimate (chosen-view mask-weighted unprojection);
    per_view_centroids_m: every view's estimate (None where the object is unseen);
    chosen_view: the most confident view; presence_prob: the decoder's object-present
    probability; timings_s: per-stage wall time [s]; proposal_probs: (N, Q, H, W) the model's
    own target masks (a decoder's queries, else the semantic mask's components: what an oracle
    "best query" is taken over), only when asked for;
    substitutions: words of the target / reference phrase read through the lexicon
    (perception.language.parse.WordMeaning); parsed: the CommandParse (None when refused);
    refusal: for status not_understood, the NotUnderstood's code, message and words;
    chosen_class: the class of the chosen instance when the vocabulary names it (the command's
    head, or for a generic head the class phrase that found it), else None; contested: the
    target's instances the class competition dropped (another class word explained them
    better: perception.competition), which a moving camera may look at again.
    """

    text: str
    parsed: CommandParse | None
    status: str
    message: str
    frame: str
    presence_prob: float
    masks: np.ndarray
    probs: np.ndarray
    view_scores: np.ndarray
    centroid_m: np.ndarray | None
    centroid_view_m: np.ndarray | None
    per_view_centroids_m: tuple[np.ndarray | None, ...]
    chosen_view: int | None
    extent_m: np.ndarray | None
    candidates: tuple[Instance, ...]
    chosen_index: int | None
    references: tuple[Instance, ...] = ()
    reference_index: int | None = None
    selection_reason: str = ""
    view_names: tuple[str, ...] = ()
    timings_s: dict = field(default_factory=dict)
    proposal_probs: np.ndarray | None = None
    substitutions: tuple = ()
    refusal: dict | None = None
    chosen_class: str | None = None
    contested: tuple[Instance, ...] = ()

    @property
    def found(self) -> bool:
        return self.status == FOUND

    def to_json(self) -> dict:
        def vec(x):
            return None if x is None else [float(v) for v in x]

        return {
            "text": self.text,
            "status": self.status,
            "message": self.message,
            "frame": self.frame,
            "parsed": None if self.parsed is None else self.parsed.to_json(),
            "refusal": self.refusal,
            "presence_prob": self.presence_prob,
            "centroid_m": vec(self.centroid_m),
            "centroid_view_m": vec(self.centroid_view_m),
            "per_view_centroids_m": {
                n: vec(c) for n, c in zip(self.view_names, self.per_view_centroids_m, strict=False)
            },
            "chosen_view": None if self.chosen_view is None else self.view_names[self.chosen_view],
            "view_scores": {
                n: float(s) for n, s in zip(self.view_names, self.view_scores, strict=False)
            },
            "extent_m": vec(self.extent_m),
            "candidates": [c.to_json() for c in self.candidates],
            "contested": [c.to_json() for c in self.contested],
            "chosen_index": self.chosen_index,
            "references": [c.to_json() for c in self.references],
            "reference_index": self.reference_index,
            "selection_reason": self.selection_reason,
            "chosen_class": self.chosen_class,
            "substitutions": [s.to_json() for s in self.substitutions],
            "mask_pixels": {
                n: int(m.sum()) for n, m in zip(self.view_names, self.masks, strict=False)
            },
            "timings_s": self.timings_s,
        }


def refused_result(text: str, err: NotUnderstood, capture) -> LocateResult:
    """The answer to a command that was not understood: nothing located, the reason kept."""
    n = len(capture.views)
    h, w = capture.views[0].rgb.shape[:2]
    return LocateResult(
        text=text,
        parsed=None,
        status=NOT_UNDERSTOOD,
        message=str(err),
        frame=capture.frame,
        presence_prob=0.0,
        masks=np.zeros((n, h, w), bool),
        probs=np.zeros((n, h, w), np.float32),
        view_scores=np.zeros(n),
        centroid_m=None,
        centroid_view_m=None,
        per_view_centroids_m=(None,) * n,
        chosen_view=None,
        extent_m=None,
        candidates=(),
        chosen_index=None,
        view_names=tuple(v.name for v in capture.views),
        refusal=err.to_json(),
    )
