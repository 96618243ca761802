"""Evaluation pieces: 3D candidate merging, per-query scoring, the whole protocol on synthetic
shards (structure and sanity of the numbers), shipped float16 decoder checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet
from perception.modeling.build import build_decoder
from perception.training.candidates import build_instances, components
from perception.training.decoder_task import load_decoder, save_decoder
from perception.training.eval import BackboneVariant, DecoderVariant, evaluate
from perception.training.pixel_features import pixel_channels
from perception.training.report import write_markdown
from perception.training.textcache import TextCache
from perception.training.vocab import load_vocabulary


def _two_objects(N=3, H=16):
    """Flat points grid with two 4x4 objects per view at x = 0.1 and x = 0.5 [m]."""
    pts = np.zeros((N, H, H, 3))
    pts[..., 0] = np.linspace(0, 0.6, H)[None, None, :]
    probs = np.zeros((N, 3, H, H), np.float32)
    probs[:, 0, 4:8, 2:6] = 0.9  # object A
    probs[:, 1, 4:8, 12:16] = 0.9  # object B
    probs[:, 2, 4:8, 2:6] = 0.8  # a duplicate query on A
    return probs, pts, np.ones((N, H, H), bool)


def test_members_merge_into_one_instance_per_object_with_consensus_scores():
    probs, pts, valid = _two_objects()
    conf = np.array([[0.9, 0.6, 0.8]] * 3)
    conf[1:, 1] = 0.0  # B is confident only in view 0
    insts = build_instances(probs, conf, pts, valid, plane=None)
    assert len(insts) == 2
    a, b = insts
    assert sorted(a.members) == [0, 1, 2] and sorted(b.members) == [0]
    assert a.score == np.float32(0.9) and abs(b.score - 0.6 / 3) < 1e-6
    assert a.centroid_m[0] < 0.2 < b.centroid_m[0]


def test_components_split_a_union_mask():
    p = np.zeros((10, 10), np.float32)
    p[1:3, 1:3], p[6:9, 6:9] = 0.9, 0.8
    cs = components(p)
    assert len(cs) == 2 and {float(c.max()) for c in cs} == {np.float32(0.9), np.float32(0.8)}


class _Stub:
    def encode(self, texts):
        from types import SimpleNamespace

        g = torch.Generator().manual_seed(len(texts[0]))
        tok = torch.randn(1, 2, 384, generator=g)
        return SimpleNamespace(tokens=tok, pooled=torch.nn.functional.normalize(tok.mean(1), -1))


def test_protocol_runs_on_synthetic_scenes_and_reports_every_metric(synth_data, tmp_path):
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16)).eval()
    text = TextCache(encoder=_Stub())
    dec = build_decoder("tiny", pix_dim=16 + pixel_channels() + 1).eval()  # mask prior + pos
    path = save_decoder(dec, tmp_path / "d.pt", "tiny", "bb", {})
    blob = torch.load(path, weights_only=True)
    blob["state_dict"] = {k: v.half() for k, v in blob["state_dict"].items()}
    torch.save(blob, path)  # as shipped: float16
    dec16 = load_decoder(path)
    assert all(p.dtype == torch.float32 for p in dec16.parameters())
    variants = [DecoderVariant("full", dec16, net, text), BackboneVariant(net, text)]
    res = evaluate(
        variants,
        net,
        synth_data,
        n_scenes=2,
        seeds=[0, 1],
        posefree_scenes=0,
        vocab=load_vocabulary(),
        progress=False,
    )
    m = res["variants"]["full"]["calibrated"]
    assert set(res["variants"]) == {"full", "backbone alone"}
    for k in ("miou", "oracle_miou", "macc", "grounding", "grounding_absent", "false_rejection"):
        assert k in m["mean"] and k in m["std"]
    # the oracle picks the best query per view: never below the predicted mask's IoU
    assert m["mean"]["oracle_miou"] >= m["mean"]["miou"] - 1e-9
    shares = m["mean"]["share_seen_words"] + m["mean"]["share_held_out_words"]
    assert shares == pytest.approx(1.0)
    md = write_markdown(res)
    assert "| full |" in md and "backbone alone" in md and "held-out" in md
    # training phrasing never uses a held-out word
    res_t = evaluate(
        variants[:1],
        net,
        synth_data,
        n_scenes=2,
        seeds=[0],
        posefree_scenes=0,
        vocab=load_vocabulary(),
        progress=False,
        phrasing="train",
    )
    assert res_t["phrasing"] == "train"
    assert res_t["variants"]["full"]["calibrated"]["0"]["share_held_out_words"] == 0.0


def test_held_out_word_detection():
    from perception.training.eval import uses_held_out_words

    held = load_vocabulary().held_out_words()
    assert "crimson" in held and "cup" in held
    assert uses_held_out_words("the crimson mug", held)
    assert uses_held_out_words("pick the cup, please", held)
    assert not uses_held_out_words("the red mug left of the bowl", held)
    assert not uses_held_out_words("the cupboard", held)  # whole words only


def test_localizer_helper_builds_the_pixel_inputs_the_decoder_was_trained_with():
    from perception.training.decoder_task import decoder_pixel_embeddings, pixel_inputs

    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16)).eval()
    x = torch.rand(2, 3, 32, 32)
    with torch.no_grad():
        o = net(x, torch.randn(1, 384))
    pts = torch.rand(2, 32, 32, 3)
    pts[0, 0, 0] = float("nan")  # invalid pixels carry NaN points (SceneGeometry)
    ok = torch.rand(2, 32, 32) > 0.1
    for extra, mode in ((0, 0), (pixel_channels(), 1), (pixel_channels() + 1, 2)):
        dec = build_decoder("tiny", pix_dim=16 + extra)
        got = decoder_pixel_embeddings(net, dec, o.pixel_embed, pts, ok)
        assert got.shape == (2, 16 + extra, 16, 16)
        want = pixel_inputs(
            o.pixel_embed, pts[:, 1::2, 1::2], ok[:, 1::2, 1::2], mode, o.mask_logits
        )
        assert torch.allclose(got, want, atol=1e-6)
