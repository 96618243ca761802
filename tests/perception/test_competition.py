"""Class competition: a candidate another class word explains better is dropped; the
Localizer asks every class word once per capture."""

from __future__ import annotations

import numpy as np
import pytest

from perception.competition import class_margin, instance_class_scores, keep_by_class
from perception.result import Instance


def _inst(members, score=0.9):
    c = np.zeros(3)
    return Instance(c, c, np.ones(3), score, tuple(members), 10, (c, c), (score, score))


def _scene():
    """Two views of 8 x 8 pixels, two proposals: proposal 0 at the left, 1 at the right."""
    probs = np.zeros((2, 2, 8, 8), np.float32)
    probs[:, 0, :, :4] = 0.9
    probs[:, 1, :, 4:] = 0.9
    box = np.zeros((2, 8, 8), np.float32)
    plate = np.zeros((2, 8, 8), np.float32)
    box[:, :, :4], plate[:, :, :4] = 0.8, 0.3  # the left object reads as a box
    box[:, :, 4:], plate[:, :, 4:] = 0.6, 0.7  # the right one more as a plate
    plate[1, :, 4:] = 0.9  # above all in view 1
    return probs, {"box": box, "plate": plate}


def test_scores_average_the_member_masks_over_views():
    probs, maps = _scene()
    right = _inst([(0, 1), (1, 1)])
    s = instance_class_scores(right, probs, maps, 0.5)
    assert s["box"] == pytest.approx(0.6) and s["plate"] == pytest.approx(0.8)
    assert class_margin(s, "box") == pytest.approx(-0.2)
    assert class_margin({"box": 0.4}, "box") == float("inf")
    # a member with no pixel over the threshold is skipped; none at all: zeros
    probs[1, 1] = 0.1
    assert instance_class_scores(right, probs, maps, 0.5)["plate"] == pytest.approx(0.7)
    probs[0, 1] = 0.1
    assert instance_class_scores(right, probs, maps, 0.5) == {"box": 0.0, "plate": 0.0}


def test_keep_by_class_drops_what_another_class_explains_better():
    probs, maps = _scene()
    left, right = _inst([(0, 0), (1, 0)]), _inst([(0, 1), (1, 1)], 0.8)
    assert keep_by_class([left, right], probs, maps, "box", 0.5) == [left]
    assert keep_by_class([left, right], probs, maps, "plate", 0.5) == [right]
    # a margin lets a close runner-up stand
    assert keep_by_class([left, right], probs, maps, "box", 0.5, margin=0.25) == [left, right]
    with pytest.raises(ValueError, match="no class map"):
        keep_by_class([left], probs, maps, "mug", 0.5)


def test_the_localizer_asks_each_class_word_once_per_capture(monkeypatch):
    from perception.localizer import Localizer, LocalizerConfig

    loc = Localizer.from_config(LocalizerConfig(class_competition=True, class_scores="maps"))
    asked: list[str] = []
    encode = loc.backbone.encode_text

    def spy(text):
        asked.append(text)
        return encode(text)

    monkeypatch.setattr(loc.backbone, "encode_text", spy)
    from sim.world import World

    with World(seed=0) as world:
        cap = world.capture()
    for q in ("the mug", "the red mug", "the bowl"):
        loc.locate(cap, q)
    # each class word once for the maps; "mug" and "bowl" once more as the queries themselves
    counts = {c: asked.count(c) for c in loc.words.classes}
    assert counts == {c: 2 if c in ("mug", "bowl") else 1 for c in loc.words.classes}
    off = Localizer.from_config(LocalizerConfig(class_competition=False))
    monkeypatch.setattr(off.backbone, "encode_text", spy)
    asked.clear()
    off.locate(cap, "the mug")
    assert asked == ["mug"]
    # the instance classifier reads the candidates itself: no class map is asked for
    clf = Localizer.from_config(LocalizerConfig())
    assert clf.classifier is not None
    monkeypatch.setattr(clf.backbone, "encode_text", spy)
    asked.clear()
    assert clf.locate(cap, "the mug").status == "found"
    assert asked == ["mug"]


def test_compete_reads_presence_from_the_instances_it_keeps():
    from perception.competition import compete
    from perception.proposals import Proposal

    probs, maps = _scene()
    right, left = _inst([(0, 1), (1, 1)], 0.95), _inst([(0, 0), (1, 0)], 0.7)
    prop = Proposal([right, left], 0.95, probs, probs)
    out = compete(prop, maps, "box", 0.5, 0.0, consensus_presence=True)
    assert out.instances == [left] and out.presence == pytest.approx(0.7)
    assert out.contested == (right,)  # kept aside: a moving camera may look at it again
    assert compete(prop, maps, "box", 0.5, 0.0, consensus_presence=False).presence == 0.95
    assert compete(prop, maps, "box", 0.5, 1.0, True) is prop  # nothing dropped: unchanged


@pytest.fixture(scope="module")
def default_capture():
    from sim.world import World

    with World(seed=0) as world:  # red mug, white bowl, green cube, yellow ball, blue bottle
        return world.capture()


def test_a_lookalike_of_an_absent_class_is_refused(default_capture):
    from perception.localizer import Localizer, LocalizerConfig

    assert LocalizerConfig().class_competition  # on by default
    default = Localizer.from_config(LocalizerConfig())
    pear = default.locate(default_capture, "the pear")
    assert pear.status == "not_found"  # the yellow ball's lookalike ...
    assert not pear.candidates and pear.contested  # ... kept aside for another look
    assert pear.to_json()["contested"][0]["center_m"] == list(pear.contested[0].center_m)
    loc = Localizer.from_config(LocalizerConfig(class_margin=0.0))
    assert loc.locate(default_capture, "the apple").status == "not_found"  # the ball's lookalike
    assert loc.locate(default_capture, "the ball").status == "found"
    off = Localizer.from_config(LocalizerConfig(class_competition=False))
    assert off.locate(default_capture, "the apple").status == "found"  # what it refuses


def test_a_reference_keeps_its_instances_where_the_competition_drops_them_all(
    default_capture, monkeypatch
):
    import perception.localizer as localizer

    # (without recognition, which would find what the stub drops again)
    loc = localizer.Localizer.from_config(localizer.LocalizerConfig(recognise=False))
    monkeypatch.setattr(localizer, "compete", lambda prop, *a: prop._replace(instances=[]))
    assert loc.locate(default_capture, "the ball").status == "not_found"  # a target: dropped
    res = loc.locate(default_capture, "the mug left of the bowl")
    assert res.status == "not_found" and "reference" not in res.message  # the target dropped
    monkeypatch.setattr(
        localizer, "compete",
        lambda prop, maps, head, *a: prop._replace(instances=[]) if head == "bowl" else prop,
    )  # fmt: skip
    res = loc.locate(default_capture, "the mug left of the bowl")
    assert res.status == "found", res.message  # the bowl kept as the reference


def test_the_margin_follows_the_captures_rig(default_capture):
    import dataclasses

    from perception.localizer import Localizer, LocalizerConfig

    wrist = dataclasses.replace(default_capture, meta={**default_capture.meta, "rig": "wrist"})
    loc = Localizer.from_config(LocalizerConfig())
    assert loc.class_margin_for(default_capture) == loc.class_margin_for(wrist) == 0.05
    assert loc.locate(wrist, "the canister").status == "not_found"  # the bottle's lookalike
    off = Localizer.from_config(LocalizerConfig(class_margin_by_rig=(("wrist", float("inf")),)))
    assert off.class_margin_for(wrist) == float("inf")  # no competition on that rig
    assert off.locate(wrist, "the canister").status == "found"  # the lookalike, unchecked
    # a margin that keeps everything on fixed cameras, none on the wrist: the apple (the
    # ball's lookalike) found on one, refused on the other
    cfg = LocalizerConfig(class_margin=1.0, class_margin_by_rig=(("wrist", 0.0),))
    loc = Localizer.from_config(cfg)
    assert loc.locate(default_capture, "the apple").status == "found"
    assert loc.locate(wrist, "the apple").status == "not_found"
