"""Localizer plumbing with random weights: shapes, caching, typed errors (not accuracy)."""

import dataclasses

import numpy as np
import pytest

from perception.capture import Capture, CaptureError, View
from perception.instances import InstanceConfig
from perception.localizer import Localizer, LocalizerConfig
from perception.presence import PresenceCalibration
from perception.result import NOT_UNDERSTOOD
from perception.spatial.vocabulary import QUALIFIER_INDEX


def _capture(n=3, hw=(64, 64), seed=0):
    rng = np.random.default_rng(seed)
    H, W = hw
    K = np.array([[60.0, 0, W / 2], [0, 60.0, H / 2], [0, 0, 1]])
    views = []
    for i in range(n):
        T = np.eye(4)
        T[:3, 3] = [0.1 * i, 0.0, 0.0]
        depth = np.full(hw, 1.0, np.float32)
        depth[20:30, 20:30] = 0.9
        rgb = rng.integers(0, 255, (H, W, 3), dtype=np.uint8)
        views.append(View(f"cam{i}", rgb, depth, K, T))
    return Capture(tuple(views))


@pytest.fixture(scope="module")
def localizer():
    import torch

    torch.set_num_threads(1)
    cfg = LocalizerConfig(backbone_weights=None, decoder_checkpoint=None)
    from perception.backbones import build_backbone
    from perception.geometry import build_provider
    from perception.modeling.build import load_decoder

    return Localizer(
        build_backbone("sim"), load_decoder(None, "sim"), build_provider("calibrated"), cfg
    )


def test_locate_returns_consistent_shapes_and_caches_capture(localizer):
    cap = _capture()
    r1 = localizer.locate(cap, "the red mug")
    assert r1.masks.shape == (3, 64, 64) and r1.probs.shape == (3, 64, 64)
    assert r1.status in {"found", "not_found", "ambiguous"}
    assert 0.0 <= r1.presence_prob <= 1.0
    assert "image_encoder" in r1.timings_s and "geometry" in r1.timings_s
    # a second query on the same capture reuses geometry and image features
    r2 = localizer.locate(cap, "leftmost cube")
    assert "image_encoder" not in r2.timings_s and "decoder" in r2.timings_s
    assert r2.parsed.target.rank.criterion == "leftmost"
    doc = r2.to_json()
    assert doc["text"] == "leftmost cube" and set(doc["mask_pixels"]) == {"cam0", "cam1", "cam2"}
    if r1.found:
        assert r1.centroid_m.shape == (3,) and r1.chosen_view is not None


def test_decoder_query_masks_are_cut_into_proposals_and_kept_for_the_oracle(localizer):
    cap = _capture()
    prop = localizer.propose(cap, "the red mug")
    n_queries = localizer.decoder.cfg.num_queries
    assert prop.model_probs.shape == (3, n_queries, 64, 64)
    for inst in prop.instances:  # members index the cut proposals, not the queries
        for v, m in inst.members:
            assert (prop.probs[v, m] > 0.5).any()
    res = localizer.locate(cap, "the red mug", keep_proposals=True)
    assert res.proposal_probs.shape == prop.model_probs.shape
    whole = Localizer(
        localizer.backbone,
        localizer.decoder,
        localizer.geometry,
        dataclasses.replace(localizer.config, instances=InstanceConfig(split_queries=False)),
    ).propose(cap, "the red mug")
    assert whole.probs.shape == whole.model_probs.shape == prop.model_probs.shape


@pytest.mark.parametrize("conditioned", [False, True])
def test_decoder_gets_the_qualifier_only_when_configured(localizer, conditioned):
    seen = []

    class Spy:  # the decoder, recording the qualifier index it is given
        def __init__(self, inner):
            self.inner, self.cfg = inner, inner.cfg

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def __call__(self, **kw):
            seen.append(int(kw["qualifier_index"][0]))
            return self.inner(**kw)

    cfg = dataclasses.replace(localizer.config, decoder_qualifier=conditioned)
    loc = Localizer(localizer.backbone, Spy(localizer.decoder), localizer.geometry, cfg)
    assert loc.locate(_capture(), "the leftmost mug").parsed.target.rank.criterion == "leftmost"
    assert seen[0] == (QUALIFIER_INDEX["leftmost"] if conditioned else 0)


def test_locate_rejects_bad_queries_and_mismatched_views(localizer):
    cap = _capture()
    for bad in [
        "",
        "   ",
        "x" * 500,
        "don't pick up the mug",
        "rm -f *.txt",
        "the cube and the ball",
    ]:
        r = localizer.locate(cap, bad)  # refused before perception runs, with the reason
        assert r.status == NOT_UNDERSTOOD and r.centroid_m is None and not r.masks.any()
        assert r.refusal["code"] and r.message and r.to_json()["refusal"] == r.refusal
    small = _capture(1, (32, 32)).views[0]
    mixed = Capture(
        (cap.views[0], View("small", small.rgb, small.depth_m, small.K, small.T_world_cam))
    )
    with pytest.raises(CaptureError, match="one size"):
        localizer.locate(mixed, "the mug")


def test_backbone_alone_mode_runs_without_decoder():
    from perception.backbones import build_backbone
    from perception.geometry import build_provider

    loc = Localizer(
        build_backbone("sim"), None, build_provider("calibrated"), LocalizerConfig(decoder="none")
    )
    r = loc.locate(_capture(2), "the blue bowl")
    assert r.masks.shape == (2, 64, 64)


def test_backbone_alone_reads_presence_by_the_rule_shipped_in_its_checkpoint(tmp_path):
    import torch

    from perception.backbones import build_backbone
    from perception.backbones.sim_backbone import SimBackboneNet, save_checkpoint
    from perception.geometry import build_provider
    from perception.presence import presence_value

    torch.manual_seed(0)
    path = save_checkpoint(SimBackboneNet(), tmp_path / "bb.pt")
    blob = torch.load(path, weights_only=True)
    blob.update(presence_rule="mask_max", presence_threshold=0.62)
    torch.save(blob, path)
    bb = build_backbone("sim", checkpoint=str(path))
    loc = Localizer(bb, None, build_provider("calibrated"), LocalizerConfig(decoder="none"))
    assert loc.presence_threshold == pytest.approx(0.62)
    cap = _capture(2)
    r = loc.locate(cap, "the blue bowl")
    out = bb.condition(loc.set_capture(cap).image_feats, bb.encode_text("blue bowl").select(0))
    want = presence_value("mask_max", out.presence_logit, None, None, out.mask_logits)
    assert r.presence_prob == pytest.approx(want)
    if want < 0.62:
        assert r.status == "not_found" and "presence" in r.message
    else:
        assert "presence" not in r.message


def test_locate_cli_writes_masks_overlay_and_json(tmp_path):
    import json

    from sim.cli import main

    cap_dir = _capture(2, (32, 32)).save(tmp_path / "cap")
    out = tmp_path / "out"
    rc = main(
        [
            "locate",
            "--capture",
            str(cap_dir),
            "--text",
            "please grab the red mug",
            "--out",
            str(out),
        ]
    )
    assert rc in (0, 1)  # found or not: random weights
    doc = json.loads((out / "result.json").read_text())
    assert doc["parsed"]["compact"] == "red mug" and doc["parsed"]["verb"] == "grab"
    assert (out / "overlay.png").exists() and (out / "cam0_mask.png").exists()
    assert (
        main(["locate", "--capture", str(tmp_path / "nope"), "--text", "mug", "--out", str(out)])
        == 2
    )


def _consensus_localizer(n_views, min_height_m=None):
    """A backbone-alone Localizer with the instance-consensus rule (threshold 0.7), and a
    capture of ``n_views`` views sharing one pose; min_height_m: the instances' (None: the
    default; 0 keeps blobs painted on the table)."""
    import dataclasses

    from perception.backbones import build_backbone
    from perception.geometry import build_provider
    from perception.localizer import INSTANCE_CONSENSUS

    bb = build_backbone("sim")
    bb.presence = PresenceCalibration(INSTANCE_CONSENSUS, 0.7)
    height = {} if min_height_m is None else {"min_height_m": min_height_m}
    config = LocalizerConfig(decoder="none", instances=InstanceConfig(**height))
    loc = Localizer(bb, None, build_provider("calibrated"), config)
    one = _capture(1).views[0]
    cap = Capture(tuple(dataclasses.replace(one, name=f"cam{i}") for i in range(n_views)))
    return bb, loc, cap


def test_instance_consensus_presence_is_the_best_instances_multi_view_score():
    import dataclasses

    import torch

    bb, loc, cap = _consensus_localizer(2)
    real = bb.condition
    seen_in = {"views": (0, 1)}

    def blob_in_views(image, text):  # a confident blob over the near box, in some views
        out = real(image, text)
        logits = torch.full_like(out.mask_logits, -10.0)
        for v in seen_in["views"]:
            logits[v, 10:15, 10:15] = 10.0
        return dataclasses.replace(out, mask_logits=logits)

    bb.condition = blob_in_views
    both = loc.locate(cap, "the box")
    assert both.status == "found" and both.presence_prob == pytest.approx(1.0, abs=0.02)
    assert both.presence_prob == pytest.approx(both.candidates[0].score)
    seen_in["views"] = (0,)  # seen by one view of two: consensus 0.5 < 0.7
    single = loc.locate(cap, "the box")
    assert single.status == "not_found" and single.presence_prob == pytest.approx(0.5, abs=0.02)


def test_mask_and_consensus_presence_weighs_both_values():
    import dataclasses

    import torch

    from perception.presence import MASK_AND_CONSENSUS, combined_presence, presence_value

    bb, loc, cap = _consensus_localizer(2)
    weights = (-1.0, 0.6, 0.8)
    bb.presence = PresenceCalibration(MASK_AND_CONSENSUS, 0.5, weights=weights)
    real = bb.condition

    def blob_in_one_view(image, text):  # confident in view 0 only: consensus about 0.5
        out = real(image, text)
        logits = torch.full_like(out.mask_logits, -10.0)
        logits[0, 10:15, 10:15] = 10.0
        return dataclasses.replace(out, mask_logits=logits)

    bb.condition = blob_in_one_view
    r = loc.locate(cap, "the box")
    out = blob_in_one_view(loc.set_capture(cap).image_feats, bb.encode_text("box").select(0))
    m = presence_value("mask_max", out.presence_logit, None, None, out.mask_logits)
    want = combined_presence(weights, m, r.candidates[0].score)
    assert r.presence_prob == pytest.approx(want)
    assert want != pytest.approx(r.candidates[0].score) and want != pytest.approx(m)
    assert (r.status == "found") == (want >= 0.5)


def test_presence_weights_belong_to_the_combined_rule_only():
    from perception.presence import MASK_AND_CONSENSUS

    with pytest.raises(ValueError, match="3"):
        PresenceCalibration(MASK_AND_CONSENSUS, 0.5)
    with pytest.raises(ValueError, match="weights"):
        PresenceCalibration("mask_max", 0.5, weights=(1.0, 1.0, 1.0))
    blob = {"presence_rule": MASK_AND_CONSENSUS, "presence_threshold": 0.4,
            "presence_weights": [0.1, 0.2, 0.3]}  # fmt: skip
    assert PresenceCalibration.from_checkpoint(blob).weights == (0.1, 0.2, 0.3)


def test_new_presence_keys_replace_every_old_one():
    from perception.training.stages import with_presence

    old = {"model": 1, "presence_rule": "mask_and_consensus", "presence_weights": [1, 2, 3],
           "presence_thresholds": {"wrist": 0.3}}  # fmt: skip
    new = with_presence(old, {"presence_rule": "mask_max", "presence_threshold": 0.7})
    assert new == {"model": 1, "presence_rule": "mask_max", "presence_threshold": 0.7}
    assert with_presence(old, {}) is old  # nothing calibrated: the blob as it was


def test_instances_below_the_presence_threshold_are_no_selection_candidates():
    import dataclasses

    import torch

    bb, loc, cap = _consensus_localizer(3, min_height_m=0.0)  # the blobs lie on the table
    real = bb.condition

    def two_blobs(image, text):  # a big blob in every view, a small one in two views of three
        out = real(image, text)
        logits = torch.full_like(out.mask_logits, -10.0)
        logits[:, 0:5, 0:5] = 10.0
        logits[:2, 26:28, 2:4] = 10.0
        return dataclasses.replace(out, mask_logits=logits)

    bb.condition = two_blobs
    res = loc.locate(cap, "the smallest box")
    weak, strong = sorted(c.score for c in res.candidates)
    assert 0.5 < weak < 0.7 and strong > 0.99  # the small blob's consensus is below 0.7 ...
    assert res.status == "found" and res.candidates[res.chosen_index].score > 0.99  # ... so not it


def test_capture_content_key_follows_content_not_identity():
    import dataclasses

    a, b = _capture(seed=3), _capture(seed=3)
    assert a is not b and a.content_key() == b.content_key()
    rgb = a.views[1].rgb.copy()
    rgb[0, 0, 0] ^= 1  # one pixel, one bit
    changed = Capture((a.views[0], dataclasses.replace(a.views[1], rgb=rgb), a.views[2]))
    assert changed.content_key() != a.content_key()
    T = a.views[2].T_world_cam.copy()
    T[0, 3] += 1e-6  # a pose differing by a micrometre is another capture
    moved = Capture((*a.views[:2], dataclasses.replace(a.views[2], T_world_cam=T)))
    assert moved.content_key() != a.content_key()


def test_a_capture_rig_with_its_own_calibrated_threshold_uses_it():
    from dataclasses import replace

    from perception.backbones import build_backbone
    from perception.geometry import build_provider

    bb = build_backbone("sim")
    bb.presence = PresenceCalibration("instance_consensus", 0.7, {"wrist": 0.6})
    loc = Localizer(bb, None, build_provider("calibrated"), LocalizerConfig(decoder="none"))
    cap = _capture(2)
    wrist = Capture(cap.views, cap.frame, {"rig": "wrist"})
    assert loc.presence_threshold_for(cap) == 0.7  # no rig named: the default
    assert loc.presence_threshold_for(wrist) == 0.6
    assert loc.presence_threshold_for(Capture(cap.views, cap.frame, {"rig": "tripod"})) == 0.7
    fixed = replace(loc.config, presence_threshold=0.8)  # an explicit threshold always wins
    assert Localizer(bb, None, loc.geometry, fixed).presence_threshold_for(wrist) == 0.8
    r = loc.locate(wrist, "the blue bowl")
    if r.status == "not_found" and "presence" in r.message:
        assert "< 0.600" in r.message  # the message names the threshold it used
