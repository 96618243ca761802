"""A many-class query keeps only the classes its presence rule finds on the table."""

from __future__ import annotations

import numpy as np

from perception.proposals import Proposal, merge_proposals, present_proposals
from perception.result import Instance


def _prop(presence: float, x: float, score: float = 0.9) -> Proposal:
    c = np.array([x, 0.0, 0.0])
    inst = Instance(c, c, np.ones(3), score, ((0, 0),), 10, (c,), (score,))
    probs = np.zeros((1, 1, 4, 4), np.float32)
    return Proposal([inst], presence, probs, probs)


def test_classes_below_the_threshold_bring_no_candidates():
    props = [_prop(0.95, 0.0), _prop(0.40, 0.5, score=0.99), _prop(0.80, 1.0)]
    kept, labels = present_proposals(props, ["cube", "bowl", "ball"], 0.7)
    assert labels == ["cube", "ball"] and kept == [props[0], props[2]]
    merged = merge_proposals(kept, labels)
    assert merged.labels == ("cube", "ball") and merged.presence == 0.95


def test_all_kept_without_a_threshold_or_when_none_is_present():
    props = [_prop(0.3, 0.0), _prop(0.2, 0.5)]
    assert present_proposals(props, ["cube", "bowl"], 0.7) == (props, ["cube", "bowl"])
    assert present_proposals(props, ["cube", "bowl"], None) == (props, ["cube", "bowl"])
