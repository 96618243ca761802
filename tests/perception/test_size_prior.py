"""The competition's size prior: yaw-invariant log-extent features, a Gaussian per class fitted
from matched instances, scores adjusted by it, and the competition keeping what the geometry
names although the pixels lean to a lookalike."""

from __future__ import annotations

import numpy as np
import pytest

from perception.competition import keep_by_class
from perception.result import Instance
from perception.size_prior import FLOOR, SizePrior, fit_size_prior, size_features

GLASS = np.array([0.066, 0.068, 0.110])  # x, y, z [m]: tall
MUG = np.array([0.090, 0.064, 0.090])  # wider with its handle, shorter


def _samples(rng, n=30):
    out = []
    for _ in range(n):
        out.append((GLASS * rng.normal(1, 0.03, 3), "glass"))
        out.append((MUG * rng.normal(1, 0.03, 3), "mug"))
    return out


def test_features_are_log_height_then_long_and_short_side_whatever_the_yaw():
    a = size_features([0.10, 0.04, 0.07])
    assert np.allclose(a, np.log([0.07, 0.10, 0.04]))
    assert np.allclose(a, size_features([0.04, 0.10, 0.07]))  # turned by 90 deg
    assert np.isfinite(size_features([0.0, 0.0, 0.0])).all()  # a sliver: floored


def test_the_fitted_prior_tells_the_tall_glass_from_the_mug():
    prior = fit_size_prior(_samples(np.random.default_rng(0)), weight=0.3)
    assert set(prior.mean) == {"glass", "mug"}
    assert np.exp(prior.mean["glass"][0]) == pytest.approx(0.110, rel=0.03)
    assert min(min(s) for s in prior.std.values()) >= 0.05  # the floor in log units
    leaning_mug = {"glass": 0.55, "mug": 0.60}  # the pixels prefer the mug
    adj = prior.adjust(leaning_mug, GLASS)
    assert adj["glass"] == pytest.approx(0.55)  # the best-fitting class keeps its score
    assert adj["mug"] < adj["glass"]
    assert (
        max(prior.adjust(leaning_mug, MUG), key=lambda c: prior.adjust(leaning_mug, MUG)[c])
        == "mug"
    )
    # weight 0, or a class the prior has no size for: the scores as they were
    assert (
        fit_size_prior(_samples(np.random.default_rng(1)), 0.0).adjust(leaning_mug, GLASS)
        == leaning_mug
    )
    with_can = {**leaning_mug, "can": 0.1}
    assert prior.adjust(with_can, GLASS) == with_can
    # a wildly mis-measured instance costs at most the floor
    assert prior.log_likelihood(np.array([1.0, 1.0, 1.0]), "glass") == FLOOR


def test_thin_classes_are_left_out_and_the_prior_round_trips():
    rows = _samples(np.random.default_rng(2)) + [(GLASS, "can")] * 3
    prior = fit_size_prior(rows, 0.2)
    assert "can" not in prior.mean
    again = SizePrior.from_dict(prior.to_dict())
    assert again == prior
    with pytest.raises(ValueError, match="std"):
        SizePrior(mean={"a": (0, 0, 0)}, std={"a": (0.1, 0.0, 0.1)}, weight=0.1)
    with pytest.raises(ValueError, match="different classes"):
        SizePrior(mean={"a": (0, 0, 0)}, std={"b": (0.1, 0.1, 0.1)}, weight=0.1)


def _one_view(glass: float, mug: float, extent_m: np.ndarray):
    """One instance of the given extent, its member mask in one view, and class maps that
    read it as a glass and as a mug with those probabilities."""
    probs = np.zeros((1, 1, 8, 8), np.float32)
    probs[0, 0, :, :4] = 0.9
    maps = {"glass": np.full((1, 8, 8), glass, np.float32),
            "mug": np.full((1, 8, 8), mug, np.float32)}  # fmt: skip
    c = np.zeros(3)
    return Instance(c, c, extent_m, 0.9, ((0, 0),), 10, (c,), (0.9,)), probs, maps


def test_the_competition_keeps_a_glass_the_pixels_read_as_a_mug():
    tall, probs, maps = _one_view(0.55, 0.62, GLASS)
    assert keep_by_class([tall], probs, maps, "glass", 0.5, margin=0.05) == []
    prior = fit_size_prior(_samples(np.random.default_rng(3)), 0.3)
    assert keep_by_class([tall], probs, maps, "glass", 0.5, 0.05, prior) == [tall]
    assert keep_by_class([tall], probs, maps, "mug", 0.5, 0.05, prior) == []


def test_a_checkpoint_carries_its_prior_and_the_localizer_can_leave_it_out(tmp_path):
    import torch

    from perception.backbones.sim_backbone import (
        SimBackbone,
        SimBackboneConfig,
        SimBackboneNet,
        save_checkpoint,
    )
    from perception.localizer import Localizer, LocalizerConfig

    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16))
    path = save_checkpoint(net, tmp_path / "b.pt")
    assert SimBackbone(checkpoint=path).size_prior is None
    prior = fit_size_prior(_samples(np.random.default_rng(4)), 0.3)
    blob = torch.load(path, weights_only=True)
    torch.save({**blob, "size_prior": prior.to_dict()}, path)
    backbone = SimBackbone(checkpoint=path)
    assert backbone.size_prior == prior
    on = Localizer(backbone, None, None, LocalizerConfig(lexicon="none"))
    off = Localizer(backbone, None, None, LocalizerConfig(lexicon="none", size_prior=False))
    assert on.competition_size_prior() == prior and off.competition_size_prior() is None


def test_the_gate_refuses_an_instance_too_large_for_its_class_and_never_a_small_one():
    prior = fit_size_prior(_samples(np.random.default_rng(5)), 0.0, max_z=3.5)
    assert not prior.too_large(GLASS, "glass")
    assert prior.too_large(GLASS * [1.0, 1.0, 1.6], "glass")  # 60% taller: two merged?
    assert not prior.too_large(GLASS * 0.4, "glass")  # a partly seen glass measures small
    assert not prior.too_large(GLASS * 5, "can")  # no fitted size: no gate
    assert not fit_size_prior(_samples(np.random.default_rng(5)), 0.0).too_large(GLASS * 5, "glass")
    # the checkpoint keeps the gate; a prior stored before it had none
    assert SizePrior.from_dict(prior.to_dict()).max_z == 3.5
    old = {k: v for k, v in prior.to_dict().items() if k != "max_z"}
    assert SizePrior.from_dict(old).max_z == float("inf")
    with pytest.raises(ValueError, match="max_z"):
        SizePrior(mean={"a": (0, 0, 0)}, std={"a": (0.1, 0.1, 0.1)}, weight=0.1, max_z=0.0)


def test_the_competition_drops_a_glass_asked_for_as_a_mug_only_when_gated():
    taller, probs, maps = _one_view(0.40, 0.62, GLASS * [1.0, 1.0, 1.3])
    loose = fit_size_prior(_samples(np.random.default_rng(6)), 0.0)
    gated = fit_size_prior(_samples(np.random.default_rng(6)), 0.0, max_z=3.5)
    assert keep_by_class([taller], probs, maps, "mug", 0.5, 0.05, loose) == [taller]
    assert keep_by_class([taller], probs, maps, "mug", 0.5, 0.05, gated) == []
