"""Evaluation pieces: per-query grading against ground truth, the whole protocol (the
Localizer on every variant) on synthetic shards, shipped float16 decoder checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet
from perception.modeling.build import build_decoder, load_decoder
from perception.modeling.pixel_inputs import pixel_channels
from perception.training.decoder_task import save_decoder
from perception.training.eval import Evaluator, Variant, evaluate, score_query, summarize
from perception.training.report import write_markdown
from perception.training.vocab import load_vocabulary


def test_protocol_runs_the_localizer_on_synthetic_scenes_and_reports_every_metric(
    synth_data, small_backbone, tmp_path
):
    torch.manual_seed(0)
    dec = build_decoder("tiny", pix_dim=16 + pixel_channels() + 1).eval()  # mask prior + pos
    path = save_decoder(dec, tmp_path / "d.pt", "tiny", "bb", {})
    blob = torch.load(path, weights_only=True)
    blob["state_dict"] = {k: v.half() for k, v in blob["state_dict"].items()}
    torch.save(blob, path)  # as shipped: float16
    dec16 = load_decoder(str(path))
    assert all(p.dtype == torch.float32 for p in dec16.parameters())
    variants = [Variant("backbone alone"), Variant("full", dec16)]
    ev = Evaluator(small_backbone(), variants)
    res = evaluate(ev, synth_data, 2, [0, 1], 0, load_vocabulary(), progress=False)
    m = res["variants"]["full"]["calibrated"]
    assert set(res["variants"]) == {"full", "backbone alone"}
    for k in ("miou", "oracle_miou", "macc", "grounding", "grounding_absent", "ambiguous"):
        assert k in m["mean"] and k in m["std"]
    # the oracle picks the best proposal per view: never below the predicted mask's IoU
    for v in res["variants"].values():
        assert v["calibrated"]["mean"]["oracle_miou"] >= v["calibrated"]["mean"]["miou"] - 1e-9
    shares = m["mean"]["share_seen_words"] + m["mean"]["share_held_out_words"]
    assert shares == pytest.approx(1.0)
    md = write_markdown(res)
    assert "| full |" in md and "backbone alone" in md and "held-out" in md
    # training phrasing never uses a held-out word
    res_t = evaluate(
        Evaluator(small_backbone(), variants[:1]),
        synth_data,
        2,
        [0],
        0,
        load_vocabulary(),
        progress=False,
        phrasing="train",
    )
    assert res_t["phrasing"] == "train"
    assert res_t["variants"]["backbone alone"]["calibrated"]["0"]["share_held_out_words"] == 0.0


def _answer(status, masks, centroid, props):
    from types import SimpleNamespace

    return SimpleNamespace(
        status=status,
        masks=masks,
        proposal_probs=props,
        centroid_m=centroid,
        centroid_view_m=None if centroid is None else centroid + 0.01,
    )


def test_score_query_grades_the_answer_against_ground_truth(synth_data):
    from perception.result import AMBIGUOUS, FOUND, NOT_FOUND
    from perception.training.data import ShardStore
    from perception.training.eval_query import SceneContext
    from perception.training.queries import QuerySpec

    scene = next(iter(ShardStore(synth_data).scenes(0)))
    ctx = SceneContext(scene, posefree=False)
    gt = ctx.gt_masks == 1  # object 0
    props = np.stack([gt, ctx.gt_masks == 2], 1).astype(np.float32)  # (N, 2, H, W)
    c0, c1 = scene.objects.center_m[0], scene.objects.center_m[1]
    q = QuerySpec("the thing", "class", "thing", 0, (0,), 0)

    right = score_query(ctx, q, _answer(FOUND, gt, c0 + 0.003, props), "calibrated")
    assert right["ground_ok"] and np.allclose(right["iou"], 1.0) and np.allclose(right["oracle"], 1)
    assert right["err_fused"] == pytest.approx(0.003 * np.sqrt(3), rel=1e-4)
    wrong = score_query(ctx, q, _answer(FOUND, ctx.gt_masks == 2, c1, props), "calibrated")
    assert not wrong["ground_ok"] and max(wrong["iou"]) == 0.0 and np.allclose(wrong["oracle"], 1)
    amb = score_query(ctx, q, _answer(AMBIGUOUS, gt, c0, props), "calibrated")
    assert not amb["ground_ok"] and amb["ambiguous"] and not amb["found"]
    miss = score_query(ctx, q, _answer(NOT_FOUND, gt * 0, None, props), "calibrated")
    assert not miss["ground_ok"] and max(miss["iou"]) == 0.0
    m = summarize([right, wrong, amb, miss])
    assert m["grounding"] == 0.25 and m["ambiguous"] == 0.25
    assert m["false_rejection"] == 0.25  # only the "not found" answer rejects a present target
    absent = QuerySpec("the zebra", "absent", "zebra", 0, (), None)
    assert score_query(ctx, absent, _answer(NOT_FOUND, gt * 0, None, props), "calibrated")[
        "ground_ok"
    ]
    assert not score_query(ctx, absent, _answer(AMBIGUOUS, gt, c0, props), "calibrated")[
        "ground_ok"
    ]


def test_held_out_word_detection():
    from perception.training.eval import uses_held_out_words

    held = load_vocabulary().held_out_words()
    assert "crimson" in held and "cup" in held
    assert uses_held_out_words("the crimson mug", held)
    assert uses_held_out_words("pick the cup, please", held)
    assert not uses_held_out_words("the red mug left of the bowl", held)
    assert not uses_held_out_words("the cupboard", held)  # whole words only


def test_the_localizer_builds_the_pixel_inputs_the_decoder_was_trained_with():
    """The Localizer's pixel inputs are the training cache's: points at the cell centres of the
    stride-2 embeddings, the backbone's own mask logit as the prior (modeling.pixel_inputs)."""
    from perception.modeling.pixel_inputs import cell_centres, pixel_input_mode, pixel_inputs

    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16)).eval()
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        o = net(x, torch.randn(1, 384))
    pts = torch.rand(2, 32, 32, 3)
    pts[0, 0, 0] = float("nan")  # invalid pixels carry NaN points (SceneGeometry)
    ok = torch.rand(2, 32, 32) > 0.1
    c_pts, c_ok = cell_centres(pts, ok, (16, 16))
    assert torch.equal(c_pts, torch.nan_to_num(pts)[:, 1::2, 1::2]) and torch.equal(
        c_ok, ok[:, 1::2, 1::2]
    )
    for extra, mode in ((0, 0), (pixel_channels(), 1), (pixel_channels() + 1, 2)):
        dec = build_decoder("tiny", pix_dim=16 + extra)
        assert pixel_input_mode(dec.cfg.pix_dim, 16) == mode
        got = pixel_inputs(o.pixel_embed, c_pts, c_ok, mode, o.mask_logits)
        assert got.shape == (2, 16 + extra, 16, 16)
    with pytest.raises(ValueError, match="pix_dim"):
        pixel_input_mode(16 + 5, 16)


def test_default_only_evaluates_just_the_shipped_default(synth_data, tmp_path):
    import argparse
    import json

    from perception.training.cli import eval_perception as ev_mod

    ap = argparse.ArgumentParser()
    ev_mod.add_arguments(ap)
    base = ["--data", str(synth_data), "--scenes", "1", "--seeds", "0", "--threads", "1"]
    args = ap.parse_args(
        [*base, "--posefree-scenes", "0", "--default-only", "--out", str(tmp_path)]
    )
    assert ev_mod.run(args) == 0
    res = json.loads((tmp_path / "metrics.json").read_text())
    assert list(res["variants"]) == ["backbone alone"] and res["data"] == str(synth_data)
    assert f"scenes of {synth_data}" in (tmp_path / "metrics.md").read_text()
    bad = ap.parse_args([*base, "--default-only", "--ablation", "x=y.pt", "--out", str(tmp_path)])
    with pytest.raises(ValueError, match="default-only"):
        ev_mod.run(bad)
