"""decide(): from a query's 3D instances to found / not found / ambiguous."""

from __future__ import annotations

import numpy as np

from perception.decision import decide
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.result import AMBIGUOUS, FOUND, NOT_FOUND, Instance
from perception.spatial.selection import SpatialConvention


def _inst(center, extent, score) -> Instance:
    c = np.asarray(center, float)
    return Instance(c, c, np.asarray(extent, float), score, ((0, 0),), 100, (c,), (score,))


BALLS = [
    _inst([0.60, -0.34, 0.035], [0.07] * 3, 1.00),
    _inst([0.50, -0.20, 0.030], [0.06] * 3, 0.99),
    _inst([0.71, 0.00, 0.020], [0.045] * 3, 0.69),  # a cube half-read as a ball
]


WORDS = ObjectWords({"object": {"ball": [], "mug": [], "plate": []}})


def _decide(text, targets, refs=(), threshold=0.705, candidate_threshold=None):
    parse = understand(text, WORDS)
    refs = [list(refs)] if parse.relation is not None else []
    return decide(
        parse, list(targets), refs, targets[0].score if targets else 0.0,
        threshold, "instance_consensus", SpatialConvention(), 0.1, candidate_threshold,
    )  # fmt: skip


def test_an_instance_below_the_presence_threshold_is_no_selection_candidate():
    loose = _decide("the smallest ball", BALLS)
    assert loose.status == FOUND and loose.index == 2  # the weak false positive wins
    strict = _decide("the smallest ball", BALLS, candidate_threshold=0.705)
    assert strict.status == FOUND and strict.index == 1  # indices still index `targets`


def test_candidate_threshold_filters_references_and_maps_their_indices_back():
    plate_weak = _inst([0.46, 0.29, 0.03], [0.02, 0.03, 0.07], 0.40)
    plate = _inst([0.62, 0.18, 0.01], [0.17, 0.17, 0.02], 0.99)
    mugs = [
        _inst([0.68, -0.27, 0.04], [0.08] * 3, 0.99),
        _inst([0.49, 0.29, 0.04], [0.08] * 3, 0.9),
    ]
    d = _decide("the mug near the plate", mugs, [plate_weak, plate], candidate_threshold=0.705)
    assert d.status == FOUND and d.reference_index == 1
    # with only a weak reference, the reference is not found
    d = _decide("the mug near the plate", mugs, [plate_weak], candidate_threshold=0.705)
    assert d.status == NOT_FOUND and "reference" in d.message


def test_presence_below_threshold_is_not_found_and_close_scores_are_ambiguous():
    assert _decide("the ball", BALLS, threshold=1.5).status == NOT_FOUND
    assert _decide("the ball", BALLS[:2]).status == AMBIGUOUS
    assert _decide("the ball", BALLS[:1]).status == FOUND
