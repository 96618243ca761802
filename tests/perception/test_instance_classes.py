"""The instance classifier: crops of one masked object, the network's file, and the class
competition reading its probabilities instead of the class maps."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from perception.backbones.instance_classes import (
    CROP_CHANNELS,
    CROP_PX,
    OTHER,
    InstanceClassifier,
    InstanceClassNet,
    instance_crop,
    load_instance_classifier,
    save_instance_classifier,
)
from perception.competition import keep_by_class
from perception.geometry.base import SceneGeometry, ViewQuality
from perception.recognition import Reading, read_instances, recognised
from perception.result import Instance
from perception.size_prior import SizePrior


def _view(H=64):
    rgb = np.full((H, H, 3), 40, np.uint8)
    depth = np.full((H, H), 1.0, np.float32)  # the table 1 m away
    mask = np.zeros((H, H), bool)
    mask[20:30, 24:34] = True  # a 10 x 10 px object 5 cm nearer than the table
    rgb[mask] = (200, 30, 30)
    depth[mask] = 0.95
    return rgb, depth, mask


def test_crop_is_the_object_centred_with_its_mask_and_relative_depth():
    rgb, depth, mask = _view()
    c = instance_crop(rgb, depth, mask, fx_px=100.0)
    assert c.image.shape == (CROP_CHANNELS, CROP_PX, CROP_PX) and c.image.dtype == np.float32
    mid = CROP_PX // 2
    assert c.image[3, mid, mid] == pytest.approx(1.0) and c.image[3, 0, 0] == 0.0
    assert c.image[0, mid, mid] == pytest.approx(200 / 255 - 0.5, abs=1e-3)
    # depth relative to the object's median, in 5 cm units: the table reads +1
    assert c.image[4, mid, mid] == pytest.approx(0.0, abs=1e-3)
    assert c.image[4, 0, 0] == pytest.approx(1.0, abs=1e-3)
    # the side: 10 px grown by the padding, at 0.95 m and f = 100 px
    side_px = int(np.ceil(10 * 1.7)) + 2
    assert c.side_m == pytest.approx(side_px * 0.95 / 100.0)
    assert instance_crop(rgb, depth, np.zeros_like(mask), 100.0) is None


def test_crop_at_the_image_border_and_without_depth():
    rgb, depth, _ = _view()
    mask = np.zeros((64, 64), bool)
    mask[:6, :6] = True  # in the corner: the crop reaches outside the image
    nan_depth = np.where(mask, np.nan, depth)
    c = instance_crop(rgb, nan_depth, mask, 100.0)
    assert c.side_m == 0.0 and np.all(c.image[4] == 0.0)  # no valid depth in the mask
    assert np.all(c.image[:, 0, 0] == 0.0)  # outside the image reads as zero
    assert instance_crop(rgb, None, mask, 100.0).side_m == 0.0


def test_saved_classifier_loads_to_the_same_probabilities(tmp_path):
    torch.manual_seed(0)
    net = InstanceClassNet(3, width=8)
    with torch.no_grad():  # BatchNorm statistics away from their defaults
        for m in net.modules():
            if isinstance(m, torch.nn.BatchNorm2d):
                m.running_mean.uniform_(-0.1, 0.1)
                m.running_var.uniform_(0.5, 1.5)
    classes = ("box", "car", OTHER)
    save_instance_classifier(tmp_path / "c.pt", net, classes)
    loaded = load_instance_classifier(tmp_path / "c.pt")
    rgb, depth, mask = _view()
    crop = instance_crop(rgb, depth, mask, 100.0)
    p0 = InstanceClassifier(net, classes).probs([crop])
    p1 = loaded.probs([crop])
    assert loaded.classes == classes and p1.shape == (1, 3)
    assert np.allclose(p1.sum(1), 1.0) and np.allclose(p0, p1, atol=2e-3)  # float16 storage
    assert loaded.probs([]).shape == (0, 3)
    save_instance_classifier(tmp_path / "bad.pt", net, ("box", "car", "mug"))
    with pytest.raises(ValueError, match="other"):
        load_instance_classifier(tmp_path / "bad.pt")


class _Fixed:
    """A classifier double: each crop's class and colour by the crop's mean red value."""

    classes = ("box", "car", OTHER)
    colours = ("blue", "red")

    def predict(self, crops):
        cls, col = [], []
        for c in crops:
            red = c.image[0][c.image[3] > 0.5].mean() > 0.0
            cls.append([0.1, 0.8, 0.1] if red else [0.2, 0.1, 0.7])
            col.append([0.1, 0.9] if red else [0.8, 0.2])
        return np.array(cls, np.float32).reshape(-1, 3), np.array(col, np.float32).reshape(-1, 2)


def _inst(members):
    c = np.zeros(3)
    return Instance(c, c, np.full(3, 0.05), 0.9, tuple(members), 10, (c, c), (0.9, 0.9))


def _two_views():
    rgb, depth, mask = _view()
    rgb2 = rgb.copy()
    rgb2[mask] = (30, 30, 200)  # view 1 sees the object blue
    N, H = 2, 64
    geo = SceneGeometry(
        depth_m=np.stack([depth, depth]), valid=np.ones((N, H, H), bool),
        K=np.stack([np.diag([100.0, 100.0, 1.0])] * 2), T_world_cam=np.stack([np.eye(4)] * 2),
        points_world=np.zeros((N, H, H, 3), np.float32), frame="world",
        view_names=("a", "b"), quality=(ViewQuality(1.0), ViewQuality(1.0)), provider="test",
    )  # fmt: skip
    probs = np.zeros((N, 1, H, H), np.float32)
    probs[:, 0][:, mask] = 0.9
    return np.stack([rgb, rgb2]), geo, probs


def test_readings_average_member_views_and_other_can_win():
    rgbs, geo, probs = _two_views()
    both, red_only, blue_only = _inst([(0, 0), (1, 0)]), _inst([(0, 0)]), _inst([(1, 0)])
    readings = read_instances([both, red_only, blue_only], probs, rgbs, geo, _Fixed(), 0.5)
    s = [r.classes for r in readings]
    assert s[0]["car"] == pytest.approx(0.45) and s[0][OTHER] == pytest.approx(0.4)
    assert readings[0].colours["red"] == pytest.approx(0.55)
    assert s[1]["car"] == pytest.approx(0.8) and s[2][OTHER] == pytest.approx(0.7)
    kept = keep_by_class([both, red_only, blue_only], probs, {}, "car", 0.5, 0.05, scores=s)
    assert kept == [both, red_only]  # the blue one is none of the classes
    # a member mask with no pixel above the threshold adds no crop; none at all: zeros
    empty = read_instances([_inst([(0, 0)])], probs * 0, rgbs, geo, _Fixed(), 0.5)
    assert set(empty[0].classes.values()) == {0.0} and set(empty[0].colours.values()) == {0.0}
    # the size prior reads the trained classes only, OTHER passes through
    prior = SizePrior(mean={"box": (0.0, 0.0, 0.0), "car": (-3.0, -3.0, -3.0)},
                      std={"box": (1.0,) * 3, "car": (1.0,) * 3}, weight=0.5)  # fmt: skip
    assert keep_by_class([red_only], probs, {}, "car", 0.5, 0.05, prior, scores=s[1:2])


def test_recognised_needs_the_top_class_the_colour_and_two_views():
    two, one = _inst([(0, 0), (1, 0)]), _inst([(0, 0)])
    car_red = Reading({"box": 0.2, "car": 0.7, OTHER: 0.1}, {"blue": 0.1, "red": 0.9})
    box_top = Reading({"box": 0.5, "car": 0.45, OTHER: 0.05}, {"blue": 0.1, "red": 0.9})
    found = recognised([two, one, two], [car_red, car_red, box_top], "car", None, 0.5)
    assert len(found) == 1 and found[0].score == pytest.approx(0.7)  # one view; not its top
    assert recognised([two], [car_red], "car", "red", 0.6)[0].score == pytest.approx(0.63)
    assert recognised([two], [car_red], "car", "blue", 0.05)[0].score == pytest.approx(0.07)
    assert not recognised([two], [car_red], "car", "blue", 0.5)  # a blue car it is not
    assert not recognised([two], [car_red], "car", "green", 0.0)  # a colour it cannot read
    assert not recognised([two], [car_red], "car", None, 0.75)  # not sure enough
    # best first
    weak = Reading({"box": 0.1, "car": 0.55, OTHER: 0.35}, {})
    order = recognised([two, two], [weak, car_red], "car", None, 0.5)
    assert [i.score for i in order] == pytest.approx([0.7, 0.55])


@pytest.fixture(scope="module")
def default_capture():
    from sim.world import World

    with World(seed=0) as world:  # red mug, white bowl, green cube, yellow ball, blue bottle
        return world.capture(), world.object_states()


def test_the_localizer_recognises_what_the_phrase_mask_missed(default_capture):
    from perception.localizer import Localizer, LocalizerConfig

    cap, states = default_capture
    mug = next(s.center_world for s in states if s.cls == "mug")
    # a presence bar no phrase passes: only recognition can find anything
    strict = Localizer.from_config(LocalizerConfig(presence_threshold=0.999))
    assert strict.classifier is not None and strict.classifier.colours
    res = strict.locate(cap, "the red mug")
    assert res.status == "found", res.message
    assert np.linalg.norm(res.centroid_m - mug) < 0.02
    assert res.presence_prob >= strict.config.recognise_min_prob
    assert strict.locate(cap, "the blue mug").status == "not_found"  # the mug is red
    assert strict.locate(cap, "the car").status == "not_found"  # none on the table
    off = Localizer.from_config(LocalizerConfig(presence_threshold=0.999, recognise=False))
    assert off.locate(cap, "the red mug").status == "not_found"
    # a reference found by recognition orients the relation (without it: "reference 'mug'
    # not found")
    near = strict.locate(cap, "the bowl near the mug")
    assert "reference" not in near.message and near.status != "not_understood"


class _Recorder(_Fixed):
    """The _Fixed double that also keeps the crops it was given."""

    def __init__(self):
        self.seen = []

    def predict(self, crops):
        self.seen.extend(crops)
        return super().predict(crops)


def test_crops_of_a_rolled_view_are_turned_upright_as_the_classifier_was_trained():
    rgbs, geo, probs = _two_views()
    inst = _inst([(0, 0), (1, 0)])
    plain, turned = _Recorder(), _Recorder()
    read_instances([inst], probs, rgbs, geo, plain, 0.5)
    read_instances([inst], probs, rgbs, geo, turned, 0.5, turns=(0, 3))
    np.testing.assert_array_equal(turned.seen[0].image, plain.seen[0].image)  # not turned
    np.testing.assert_array_equal(turned.seen[1].image, np.rot90(plain.seen[1].image, 3, (1, 2)))
    assert not np.array_equal(turned.seen[1].image, plain.seen[1].image)  # the mask is not square
    assert turned.seen[1].side_m == plain.seen[1].side_m
