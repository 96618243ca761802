"""Query vocabulary for training and validation: colour and class words with their synonyms, and
the held-out parts that only the validation split uses.

Held out from training (never in a training query text; the objects themselves still appear):
- the first synonym of every colour and class in ``scenes/objects.yaml`` (so "crimson" for red
  and "cup" for mug, the issue's examples), or the words an entry lists under ``held_out``
  (orange and green list none: see the note in that file);
- one colour-class combination per class and per colour (``HELD_OUT_COMBOS``, a Latin square);
- reworded spatial phrases: for every qualifier criterion and relation, the phrases listed in
  ``VAL_QUALIFIER_PHRASES`` / ``VAL_RELATION_PHRASES`` (all parse to the same criterion).

The object vocabulary itself (``Vocabulary``, ``load_vocabulary``) lives in
``perception.language.vocabulary``; it is re-exported here for the training code.
"""

from __future__ import annotations

from perception.language.vocabulary import (  # noqa: F401 (re-exported for the training code)
    SPLITS,
    Vocabulary,
    load_vocabulary,
)

# one per class and one per colour
HELD_OUT_COMBOS: frozenset[tuple[str, str]] = frozenset(
    {
        ("purple", "mug"),
        ("orange", "bowl"),
        ("white", "cube"),
        ("green", "ball"),
        ("yellow", "bottle"),
        ("blue", "can"),
        ("black", "plate"),
        ("red", "box"),
    }
)

# criterion -> phrases used in training; the validation split uses VAL_QUALIFIER_PHRASES
TRAIN_QUALIFIER_PHRASES: dict[str, tuple[str, ...]] = {
    "nearest": ("nearest", "closest"),
    "farthest": ("farthest", "far"),
    "leftmost": ("leftmost", "left"),
    "rightmost": ("rightmost", "right"),
    "topmost": ("topmost", "highest"),
    "bottommost": ("bottommost", "lowest"),
    "center": ("center", "middle"),
    "largest": ("largest", "biggest"),
    "smallest": ("smallest", "small"),
}
VAL_QUALIFIER_PHRASES: dict[str, tuple[str, ...]] = {
    "nearest": ("close",),
    "farthest": ("furthest", "distant"),
    "leftmost": ("{obj} on the left",),
    "rightmost": ("{obj} on the right",),
    "topmost": ("uppermost",),
    "bottommost": ("bottom",),
    "center": ("centermost", "central"),
    "largest": ("big",),
    "smallest": ("tiny",),
}
# second-ranked phrases (ordinal 2)
TRAIN_SECOND_PHRASES: dict[str, tuple[str, ...]] = {
    "nearest": ("second nearest",),
    "farthest": ("second farthest",),
    "leftmost": ("second leftmost",),
    "rightmost": ("second rightmost",),
}
VAL_SECOND_PHRASES: dict[str, tuple[str, ...]] = {
    "nearest": ("second closest",),
    "farthest": ("second furthest",),
    "leftmost": ("second {obj} from the left",),
    "rightmost": ("second {obj} from the right",),
}
TRAIN_RELATION_PHRASES: dict[str, tuple[str, ...]] = {
    "left_of": ("left of", "to the left of"),
    "right_of": ("right of", "to the right of"),
    "in_front_of": ("in front of",),
    "behind": ("behind",),
    "near": ("near", "next to"),
    "on_top_of": ("on top of",),
    "above": ("above",),
    "below": ("below",),
}
VAL_RELATION_PHRASES: dict[str, tuple[str, ...]] = {
    "left_of": ("on the left side of",),
    "right_of": ("on the right side of",),
    "in_front_of": ("in front of",),  # no other synonym parses to it
    "behind": ("in back of",),
    "near": ("beside", "close to"),
    "on_top_of": ("atop",),
    "above": ("over",),
    "below": ("underneath",),
}
