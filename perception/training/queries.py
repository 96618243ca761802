"""Ground-truth-aware query generation (paper appendix "GT-Aware Spatial Augmentation",
"Relational Queries"), as pure functions of a scene's object metadata and a random generator.

Every qualifier or relation put into a query is checked against the ground truth with the same
selection code and the same ROBOT convention the Localizer resolves it with
(``perception.spatial.selection``: left = +y, nearest = closest to the base, ...), with margins
wider than the selection's own tie margins, so that the commanded instance is the one that
selection returns from ground-truth centroids, unambiguously.

Model inputs come from ``model_inputs(text)``: the parser's target phrase (what the backbone and
decoder are conditioned on) and the qualifier embedding index; the Localizer does the same.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from perception.spatial.parser import parse_query
from perception.spatial.selection import (
    Candidates,
    SpatialConvention,
    select_by_criterion,
    select_by_relation,
)
from perception.training.vocab import (
    HELD_OUT_COMBOS,
    TRAIN_QUALIFIER_PHRASES,
    TRAIN_RELATION_PHRASES,
    TRAIN_SECOND_PHRASES,
    VAL_QUALIFIER_PHRASES,
    VAL_RELATION_PHRASES,
    VAL_SECOND_PHRASES,
    Vocabulary,
)

KINDS = ("class", "color_class", "qualifier", "relation", "absent")
# ground-truth checks are stricter than selection's tie margins: estimated centroids are noisy
TRUTH_CONVENTION = SpatialConvention(
    frame="robot", relation_margin_m=0.03, tie_margin_m=0.03, size_tie_ratio=0.25
)


@dataclass(frozen=True)
class SceneObjects:
    """One scene's objects. cls / color: (O,) names; center_m: (O, 3) true centres [m] (world =
    robot base frame); size_m: (O, 3) AABB extents [m]; visible: (O,) bool, seen in >= 1 view."""

    cls: tuple[str, ...]
    color: tuple[str, ...]
    center_m: np.ndarray
    size_m: np.ndarray
    visible: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.cls)
        if len(self.color) != n or self.center_m.shape != (n, 3) or self.size_m.shape != (n, 3):
            raise ValueError(f"SceneObjects fields disagree on the object count {n}")
        if self.visible.shape != (n,):
            raise ValueError(f"visible must be ({n},), got {self.visible.shape}")

    def matching(self, cls: str, color: str | None) -> list[int]:
        """Visible objects of ``cls`` (and ``color`` when given)."""
        return [
            i
            for i in range(len(self.cls))
            if self.visible[i] and self.cls[i] == cls and (color is None or self.color[i] == color)
        ]


@dataclass(frozen=True)
class QuerySpec:
    """A query and its ground truth. positives: visible objects the target phrase names (object
    indices, 0-based); primary: the commanded object (None if absent); reference: relational
    reference object; kind: one of KINDS; qualifier_index: the parser's embedding index."""

    text: str
    kind: str
    target_phrase: str
    qualifier_index: int
    positives: tuple[int, ...]
    primary: int | None
    reference: int | None = None
    relation: str | None = None
    criterion: str | None = None

    @property
    def present(self) -> bool:
        return self.primary is not None


def model_inputs(text: str) -> tuple[str, int]:
    """(target phrase to condition on, qualifier index) exactly as the Localizer derives them."""
    p = parse_query(text)
    return p.target_phrase, p.qualifier_index


def _phrase(vocab: Vocabulary, cls: str, color: str | None, split: str, rng) -> str:
    cw = rng.choice(vocab.class_words(cls, split))
    if color is None:
        return str(cw)
    return f"{rng.choice(vocab.color_words(color, split))} {cw}"


def _qualifier_phrases(split: str) -> list[tuple[str, int, str]]:
    base = TRAIN_QUALIFIER_PHRASES if split == "train" else VAL_QUALIFIER_PHRASES
    second = TRAIN_SECOND_PHRASES if split == "train" else VAL_SECOND_PHRASES
    out = [(c, 1, p) for c, ps in base.items() for p in ps]
    out += [(c, 2, p) for c, ps in second.items() for p in ps]
    return out


def _with_qualifier(phrase: str, qual: str) -> str:
    return qual.format(obj=phrase) if "{obj}" in qual else f"{qual} {phrase}"


def true_qualifiers(objs: SceneObjects, group: list[int], target: int, split: str):
    """(criterion, ordinal, phrase) options that select ``target`` among ``group``."""
    cands = Candidates(objs.center_m[group], extents_m=objs.size_m[group])
    out = []
    for crit, ordinal, phrase in _qualifier_phrases(split):
        sel = select_by_criterion(cands, crit, ordinal, TRUTH_CONVENTION)
        if sel.index is not None and group[sel.index] == target and not sel.ambiguous:
            out.append((crit, ordinal, phrase))
    return out


def relation_holds(objs: SceneObjects, group: list[int], target: int, ref: int, rel: str) -> bool:
    """Selection over ``group`` (target phrase) against the single reference returns target."""
    sel = select_by_relation(
        Candidates(objs.center_m[group], extents_m=objs.size_m[group]),
        Candidates(objs.center_m[[ref]], extents_m=objs.size_m[[ref]]),
        rel,
        TRUTH_CONVENTION,
    )
    return sel.index is not None and group[sel.index] == target and not sel.ambiguous


def _color_allowed(cls: str, color: str, split: str) -> bool:
    return split == "val" or (color, cls) not in HELD_OUT_COMBOS


def _spec(text: str, kind: str, positives, primary, **kw) -> QuerySpec:
    phrase, qidx = model_inputs(text)
    return QuerySpec(text, kind, phrase, qidx, tuple(positives), primary, **kw)


def absent_query(objs: SceneObjects, vocab: Vocabulary, split: str, rng) -> QuerySpec | None:
    """A colour-class combination (or, 30%, a class) that no object in the scene has."""
    present = {(objs.color[i], objs.cls[i]) for i in range(len(objs.cls))}
    classes_present = set(objs.cls)
    if rng.random() < 0.3:
        free = [c for c in vocab.classes if c not in classes_present]
        if free:
            cls = str(rng.choice(free))
            return _spec(_phrase(vocab, cls, None, split, rng), "absent", (), None)
    combos = [
        (k, c)
        for c in vocab.classes
        for k in vocab.colors
        if (k, c) not in present and _color_allowed(c, k, split)
    ]
    if not combos:
        return None
    k, c = combos[int(rng.integers(len(combos)))]
    return _spec(_phrase(vocab, c, k, split, rng), "absent", (), None)


def sample_query(
    objs: SceneObjects,
    vocab: Vocabulary,
    split: str,
    rng: np.random.Generator,
    p_absent: float = 0.15,
    p_spatial: float = 0.3,
    p_relation: float = 0.15,
    multi_instance_only: bool = True,
    kind: str | None = None,
) -> QuerySpec | None:
    """One query for a scene (None when the asked ``kind`` is impossible in it).

    Without ``kind``: absent with p_absent, a relation with p_relation; otherwise a visible
    target named by colour + class or class, with a true qualifier prepended with p_spatial
    (only when several instances match, if multi_instance_only). With ``kind`` (evaluation):
    exactly that kind, unambiguous (class / color_class only when the phrase names one object).
    """
    if kind is not None and kind not in KINDS:
        raise ValueError(f"kind {kind!r}; allowed: {KINDS}")
    r = rng.random()
    if kind == "absent" or (kind is None and r < p_absent):
        return absent_query(objs, vocab, split, rng)
    # objects no trained word names (a shifted world's distractors) are never named
    vis = [int(i) for i in np.flatnonzero(objs.visible) if objs.cls[i] in vocab.classes]
    if not vis:
        return None
    if kind == "relation" or (kind is None and r < p_absent + p_relation):
        q = _relation_query(objs, vocab, split, rng, vis)
        if q is not None or kind == "relation":
            return q
    order = rng.permutation(vis).tolist()
    for t in order:
        c, k = objs.cls[t], objs.color[t]
        forms = [k, None] if _color_allowed(c, k, split) else [None]
        if kind is None and len(forms) == 2 and rng.random() < 0.4:
            forms.reverse()
        for color in forms:
            group = objs.matching(c, color)
            phrase = _phrase(vocab, c, color, split, rng)
            want_q = kind == "qualifier" or (kind is None and rng.random() < p_spatial)
            if want_q and (len(group) > 1 or not multi_instance_only):
                quals = true_qualifiers(objs, group, t, split)
                if quals:
                    crit, _, qp = quals[int(rng.integers(len(quals)))]
                    text = _with_qualifier(phrase, qp)
                    return _spec(text, "qualifier", group, t, criterion=crit)
            if kind == "qualifier":
                continue
            if kind is not None and (
                len(group) > 1 or kind != ("class" if color is None else "color_class")
            ):
                continue
            return _spec(phrase, "class" if color is None else "color_class", group, t)
    return None


def _relation_query(objs, vocab, split, rng, vis) -> QuerySpec | None:
    phrases = TRAIN_RELATION_PHRASES if split == "train" else VAL_RELATION_PHRASES
    rels = list(phrases)
    for t in rng.permutation(vis).tolist():
        for ref in rng.permutation(vis).tolist():
            if objs.cls[ref] == objs.cls[t]:
                continue
            rc, rk = objs.cls[ref], objs.color[ref]
            ref_color = rk if _color_allowed(rc, rk, split) else None
            if len(objs.matching(rc, ref_color)) != 1:  # the reference must be unique
                continue
            color = objs.color[t] if _color_allowed(objs.cls[t], objs.color[t], split) else None
            if rng.random() < 0.5 or color is None:
                color = None
            group = objs.matching(objs.cls[t], color)
            for rel in rng.permutation(rels).tolist():
                if relation_holds(objs, group, t, ref, rel):
                    rp = str(rng.choice(phrases[rel]))
                    text = (
                        f"{_phrase(vocab, objs.cls[t], color, split, rng)} {rp} the "
                        f"{_phrase(vocab, rc, ref_color, split, rng)}"
                    )
                    spec = _spec(text, "relation", group, t, reference=ref, relation=rel)
                    return spec
    return None
