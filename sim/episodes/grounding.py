"""Ground truth grounding: which scene object a command names, from the simulator's truth.

The command is parsed by the same grammar as perception (``perception.language.grammar``) over
the words of ``scenes/objects.yaml`` (names and every synonym); the visible objects of each
phrase's class and colour (any class for a generic head) become candidates at their true
centres and sizes, and the parse is resolved by the same ``perception.spatial.resolve`` (robot
convention) the Localizer uses. This is
the oracle perception mode and the source of ``expected_object`` for ad-hoc commands.
"""

from __future__ import annotations

import functools
from typing import NamedTuple

import numpy as np

from perception.language import build_lexicon
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.language.parse import CommandParse, ObjectPhrase
from perception.language.vocabulary import load_vocabulary
from perception.spatial.resolve import resolve
from perception.spatial.selection import Candidates, SpatialConvention

MIN_VISIBLE_PX = 8  # an object with fewer ground-truth pixels in every view counts as hidden


class Grounding(NamedTuple):
    """status ("found" / "not_found" / "ambiguous"), name (object or None), reason."""

    status: str
    name: str | None
    reason: str


@functools.lru_cache(maxsize=1)
def scene_words() -> ObjectWords:
    """The object words of the scenes' vocabulary (``scenes/objects.yaml``: every colour and
    class with all its synonyms), with the WordNet lexicon for other words: how the ground
    truth reads a command."""
    vocab = load_vocabulary().all_words()
    return ObjectWords(vocab, lambda: build_lexicon(vocab, "auto"))


def understand_command(text: str) -> CommandParse:
    """The ground truth's parse of a command (raises NotUnderstood)."""
    return understand(text, scene_words())


def visible_objects(gt_masks: dict[str, np.ndarray], id_to_name: dict[int, str]) -> set[str]:
    """Names of objects with at least MIN_VISIBLE_PX ground-truth pixels in some view."""
    out = set()
    for m in gt_masks.values():
        ids, counts = np.unique(m, return_counts=True)
        out |= {
            id_to_name[int(i)]
            for i, c in zip(ids, counts, strict=True)
            if i > 0 and c >= MIN_VISIBLE_PX
        }
    return out


def ground(parse: CommandParse, states, visible: set[str]) -> Grounding:
    """Resolve a CommandParse over ground-truth ObjectStates (only ``visible`` ones count)."""

    def group(phrase: ObjectPhrase) -> list:
        return [
            s
            for s in states
            if s.name in visible
            and (phrase.head is None or s.cls == phrase.head)
            and (phrase.colour is None or s.color == phrase.colour)
        ]

    def cands(objs) -> Candidates:
        return Candidates(
            np.array([s.center_world for s in objs]).reshape(-1, 3),
            extents_m=np.array([s.aabb_max_world - s.aabb_min_world for s in objs]).reshape(-1, 3),
        )

    t = parse.target
    targets = group(t)
    if not targets:
        return Grounding("not_found", None, f"no visible {t.phrase or 'object'!r} in the scene")
    refs = []
    rel = parse.relation
    if rel is not None:
        pair = len(rel.references) == 2 and rel.references[0] == rel.references[1]
        for ref in rel.references:
            objs = group(ref)
            if not objs:
                return Grounding("not_found", None, f"reference {ref.phrase!r} not in the scene")
            if ref.rank is None and len(objs) > 1 and not pair:
                return Grounding(
                    "ambiguous", None, f"{len(objs)} objects match the reference {ref.phrase!r}"
                )
            refs.append(cands(objs))
    if rel is None and t.rank is None and len(targets) > 1:
        names = ", ".join(s.name for s in targets)
        return Grounding("ambiguous", None, f"{len(targets)} objects match {t.phrase!r}: {names}")
    sel = resolve(parse, cands(targets), refs, SpatialConvention())
    if sel.index is None:
        return Grounding("not_found", None, sel.reason)
    name = targets[sel.index].name
    return Grounding("ambiguous" if sel.ambiguous else "found", name, sel.reason)


def chosen_object(centroid_m, states, margin_m: float = 0.02) -> str | None:
    """The object a predicted centroid (3,) [m] lands on: the one whose true world AABB grown by
    margin_m contains it (nearest true centre among several), else None."""
    if centroid_m is None:
        return None
    c = np.asarray(centroid_m, float)
    inside = [
        s
        for s in states
        if np.all(c >= s.aabb_min_world - margin_m) and np.all(c <= s.aabb_max_world + margin_m)
    ]
    if not inside:
        return None
    return min(inside, key=lambda s: float(np.linalg.norm(c - s.center_world))).name
