"""Training area end to end on synthetic shards: datasets, cache, the loop (loss goes down,
resume reproduces the uninterrupted run), matching loss, recipe config, a 2-process gloo DDP run
with identical parameters on both ranks."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet, save_checkpoint
from perception.modeling.build import build_decoder
from perception.modeling.pixel_inputs import pixel_channels, pixel_position_features
from perception.training.cache import FeatureCache, build_cache, load_backbone_net
from perception.training.config import load_config
from perception.training.data import ShardStore, multiview_sample, view_queries
from perception.training.decoder_task import DecoderTask
from perception.training.features import SimFeatures
from perception.training.loop import TrainConfig, lr_at, train
from perception.training.matching import matched_loss
from perception.training.textcache import TextCache
from perception.training.vocab import load_vocabulary

VOCAB = load_vocabulary()


class StubEncoder:
    """Deterministic pseudo-text features (no MiniLM in unit tests)."""

    def encode(self, texts):
        from types import SimpleNamespace

        t = texts[0]
        g = torch.Generator().manual_seed(sum(ord(c) * (i + 1) for i, c in enumerate(t)))
        tok = torch.randn(1, 3, 384, generator=g)
        pooled = torch.nn.functional.normalize(tok.mean(1), dim=-1)
        return SimpleNamespace(tokens=tok, pooled=pooled)


@pytest.fixture(scope="module")
def setup(synth_data, tmp_path_factory):
    root = tmp_path_factory.mktemp("run")
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16))
    bb = save_checkpoint(net, root / "bb.pt")
    build_cache(bb, synth_data, root / "cache", max_scenes=10, progress=False)
    return (
        root,
        load_backbone_net(bb),
        FeatureCache(root / "cache"),
        TextCache(encoder=StubEncoder()),
    )


def _task(setup, seed=0, pixel_pos=True):
    root, net, cache, text = setup
    torch.manual_seed(seed)
    dec = build_decoder("tiny", pix_dim=16 + (pixel_channels() + 1 if pixel_pos else 0))
    return DecoderTask(
        dec,
        SimFeatures(net, cache, text),
        VOCAB,
        batch_size=2,
        n_views=3,
        frame_aug=0.5,
        seed=seed,
    )


def test_datasets_give_consistent_samples(synth_data):
    store = ShardStore(synth_data)
    scenes = store.scenes(0)
    rng = np.random.default_rng(0)
    for s in scenes:
        for vq in view_queries(s, VOCAB, "train", rng):
            assert vq.target.shape == s.mask.shape[1:]
            assert (vq.target.sum() > 0) == vq.present
        smp = multiview_sample(s, VOCAB, "train", rng, n_views=3)
        if smp is None:
            continue
        q = smp.query
        assert smp.instance_masks.shape == (len(q.positives), 3, *s.mask.shape[1:])
        for k, j in enumerate(q.positives):  # masks are the instances' own pixels
            assert np.array_equal(smp.instance_masks[k], s.mask[list(smp.views)] == j + 1)


def test_cache_matches_backbone_and_positions(setup, synth_data):
    _, net, cache, _ = setup
    s = ShardStore(synth_data).scenes(0)[0]
    x = torch.from_numpy(s.rgb).permute(0, 3, 1, 2).float() / 255
    with torch.no_grad():
        f = net.encode(x)
    assert torch.allclose(
        torch.from_numpy(np.asarray(cache.a["f8"][0])).float(), f["f8"], atol=2e-2, rtol=1e-2
    )
    pos = np.asarray(cache.a["pos"][0])[np.asarray(cache.a["pos_valid"][0])]
    assert np.all(np.abs(pos[:, 2]) < 0.1)  # tokens lie on the table or on the boxes (z < 9 cm)


def test_matching_assigns_each_instance_its_own_query():
    torch.manual_seed(0)
    B, N, Q, H, W = 1, 2, 4, 8, 8
    gt = torch.zeros(2, N, H, W)
    gt[0, :, :4], gt[1, :, 4:] = 1, 1
    logits = torch.full((B, N, Q, H, W), -5.0)
    logits[0, :, 1, :4], logits[0, :, 3, 4:] = 5.0, 5.0  # queries 1 and 3 fit the two objects
    from perception.modeling.decoder import DecoderOutput

    out = DecoderOutput(
        logits.requires_grad_(),
        torch.zeros(B, N, Q, requires_grad=True),
        torch.zeros(B, N),
        torch.zeros(B, N, Q, 3),
        torch.zeros(B, N, Q, 3),
        None,
    )
    total, parts = matched_loss(
        out, [gt], [torch.zeros(2, 3)], torch.tensor([0]), torch.tensor([0])
    )
    assert parts["dice"] < 0.01  # the matched pairs are the perfect ones
    total.backward()
    g = out.scores.grad[0, 0]
    assert g[1] < 0 and g[3] < 0 and g[0] > 0 and g[2] > 0  # matched up, unmatched down


def test_tiny_training_reduces_loss(setup, tmp_path):
    task = _task(setup)
    fixed = task.batch(10_000, 0, 1)
    with torch.no_grad():
        before = task.loss(task.model, fixed)[0].item()
    cfg = TrainConfig(steps=16, lr=3e-3, warmup_steps=2, log_every=4, ckpt_every=16)
    train(task, cfg, tmp_path, show_progress=False)
    with torch.no_grad():
        after = task.loss(task.model, fixed)[0].item()
    assert after < 0.8 * before
    rows = (tmp_path / "loss_curve.csv").read_text().splitlines()
    assert rows[0].startswith("step,lr") and len(rows) == 5
    assert (tmp_path / "loss_curve.png").stat().st_size > 1000


def test_resume_reproduces_the_continuing_run(setup, tmp_path):
    cfg = TrainConfig(steps=4, lr=1e-3, warmup_steps=2, log_every=2, ckpt_every=2)
    a = _task(setup, pixel_pos=False)
    train(a, cfg, tmp_path / "a", show_progress=False)
    b = _task(setup, pixel_pos=False)
    train(b, cfg, tmp_path / "b", show_progress=False, stop_after=2)
    b2 = _task(setup, pixel_pos=False)  # a fresh process would rebuild the task, then resume
    train(b2, cfg, tmp_path / "b", resume=True, show_progress=False)
    for (ka, va), (kb, vb) in zip(
        a.model.state_dict().items(), b2.model.state_dict().items(), strict=True
    ):
        assert ka == kb and torch.equal(va, vb), ka


def test_pixel_position_features_ignore_the_frame_origin_and_invalid_pixels():
    g = torch.Generator().manual_seed(0)
    p = torch.rand(2, 5, 6, 3, generator=g)
    valid = torch.rand(2, 5, 6, generator=g) > 0.2
    f = pixel_position_features(p, valid)
    assert f.shape == (2, pixel_channels(), 5, 6)
    shifted = pixel_position_features(p + torch.tensor([0.7, -2.0, 0.3]), valid)
    assert torch.allclose(f, shifted, atol=1e-4)  # centred on the sample's mean point
    assert torch.all(f.permute(0, 2, 3, 1)[~valid] == 0)


def test_lr_schedule_warms_up_then_decays():
    cfg = TrainConfig(steps=100, lr=1e-3, warmup_steps=10, min_lr_ratio=0.1)
    lrs = [lr_at(s, cfg) for s in range(100)]
    assert lrs[0] == pytest.approx(1e-4) and lrs[9] == pytest.approx(1e-3)
    assert all(x >= y for x, y in zip(lrs[10:], lrs[11:], strict=False))
    assert lrs[-1] == pytest.approx(1e-4, rel=0.05)


def test_recipe_config_loads_and_rejects_unknown_keys(tmp_path):
    cfg = load_config(Path("perception/training/configs/sim.yaml"))
    assert cfg.decoder.config == "sim" and cfg.pretrain.train.lr == pytest.approx(1e-3)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nout: o\ntrain_data: a\nval_data: b\nlearning_rate: 3\n")
    with pytest.raises(ValueError, match="learning_rate"):
        load_config(bad)


DDP_SCRIPT = textwrap.dedent("""
    import os, sys, torch
    from torch import nn
    from perception.training.loop import TrainConfig, train

    class Toy:
        def __init__(self):
            torch.manual_seed(int(os.environ["RANK"]))  # different init: rank 0's must win
            self.model = nn.Sequential(nn.Linear(4, 8), nn.ReLU(), nn.Linear(8, 1))
        def batch(self, step, rank, world):
            g = torch.Generator().manual_seed(1000 * step + rank)  # different data per rank
            x = torch.randn(16, 4, generator=g)
            return x, x.sum(1, keepdim=True)
        def loss(self, model, b):
            l = ((model(b[0]) - b[1]) ** 2).mean()
            return l, {}

    t = Toy()
    train(t, TrainConfig(steps=4, lr=1e-2, warmup_steps=1, ckpt_every=4, threads=1), sys.argv[1],
          show_progress=False)
    torch.save(t.model.state_dict(), os.path.join(sys.argv[1], f"rank{os.environ['RANK']}.pt"))
""")


def test_ddp_two_gloo_ranks_hold_identical_parameters(tmp_path):
    script = tmp_path / "ddp_toy.py"
    script.write_text(DDP_SCRIPT)
    env = {**os.environ, "PYTHONPATH": str(Path.cwd()), "OMP_NUM_THREADS": "1"}
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "torch.distributed.run",
            "--nproc_per_node",
            "2",
            "--master_port",
            "29531",
            str(script),
            str(tmp_path),
        ],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr[-2000:]
    a, b = (torch.load(tmp_path / f"rank{k}.pt") for k in (0, 1))
    assert all(torch.equal(a[k], b[k]) for k in a)
    init = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.ReLU(), torch.nn.Linear(8, 1))
    assert not torch.equal(a["0.weight"], init.state_dict()["0.weight"])  # it trained
    blob = torch.load(tmp_path / "last.pt", weights_only=False)
    assert blob["step"] == 4 and json.dumps(blob["config"])


def test_pretraining_steps_and_backbone_metrics(synth_data, tmp_path):
    from perception.training.pretrain import PretrainTask, ViewStore, evaluate_backbone

    store = ViewStore.load(synth_data)
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16))
    text = TextCache(encoder=StubEncoder())
    task = PretrainTask(net, store, text, VOCAB, batch_size=4, seed=0, crop=48)
    b = task.batch(0, 0, 1)
    assert b["images"].shape == (4, 3, 48, 48) and b["target"].shape == (4, 48, 48)
    assert torch.equal((b["target"].flatten(1).sum(1) > 0).float(), b["present"])
    fixed = task.batch(99, 0, 1)
    before = task.loss(net, fixed)[0].item()
    train(
        task,
        TrainConfig(steps=8, lr=3e-3, warmup_steps=1, ckpt_every=8, log_every=8),
        tmp_path,
        show_progress=False,
    )
    assert task.loss(net, fixed)[0].item() < before
    m = evaluate_backbone(net, store, text, VOCAB, "val", n=8, batch=8)
    assert 0.0 <= m["miou"] <= 1.0 and 0.0 <= m["presence_acc"] <= 1.0


def test_presence_calibration_picks_a_rule_on_training_samples(setup):
    from perception.presence import RULES
    from perception.training.calibrate import calibrate_presence

    task = _task(setup)
    root, net, cache, text = setup
    cal = calibrate_presence(task.model, task.feats, VOCAB, n=16)
    assert cal["rule"] in RULES and 0.0 <= cal["threshold"] <= 1.0
    assert set(cal["rules"]) == set(RULES)
    assert 0.0 <= cal["heldout_balanced_acc"] <= 1.0


def test_multi_phrase_pretraining_with_dense_aux_labels(synth_data, tmp_path):
    """k phrases per view share one image pass; the aux head's labels are each pixel's true
    class / colour; both losses train."""
    from perception.training.pretrain import PretrainTask, ViewStore

    store = ViewStore.load(synth_data)
    torch.manual_seed(0)
    cfg = SimBackboneConfig(
        widths=(8, 8, 16, 16),
        d_model=32,
        d_pix=16,
        aux_classes=len(VOCAB.classes),
        aux_colors=len(VOCAB.colors),
    )
    net = SimBackboneNet(cfg)
    text = TextCache(encoder=StubEncoder())
    task = PretrainTask(
        net, store, text, VOCAB, batch_size=3, seed=0, phrases_per_image=2, aux_weight=0.5
    )
    b = task.batch(0, 0, 1)
    assert b["images"].shape[0] == 3 and b["target"].shape[0] == 6 and b["text"].shape[0] == 6
    lab = b["labels"]
    assert lab.shape == (3, 2, *b["images"].shape[-2:])
    # the label maps agree with the instance masks (no flip/crop in this check)
    task.augment = False
    b = task.batch(1, 0, 1)
    img = (b["images"][0].permute(1, 2, 0) * 255).round().byte().numpy()
    s, v = next(
        (s, v)
        for s in range(store.rgb.shape[0])
        for v in range(store.rgb.shape[1])
        if np.array_equal(store.rgb[s, v], img)
    )
    inst = store.mask[s, v]
    objs = store.objects[s]
    for k in np.unique(inst[inst > 0]):
        sel = inst == k
        assert (b["labels"][0, 0].numpy()[sel] == VOCAB.classes.index(objs.cls[k - 1]) + 1).all()
        assert (b["labels"][0, 1].numpy()[sel] == VOCAB.colors.index(objs.color[k - 1]) + 1).all()
    assert (b["labels"][0].numpy()[:, inst == 0] == 0).all()
    # phrase j of image i equals a single-phrase pass of image i
    out = net.eval()(b["images"], b["text"], 2)
    one = net(b["images"][1:2], b["text"][3:4])
    assert torch.allclose(out.mask_logits[3], one.mask_logits[0], atol=1e-5)
    assert out.aux_logits.shape[:2] == (3, len(VOCAB.classes) + len(VOCAB.colors) + 2)
    net.train()
    fixed = task.batch(7, 0, 1)
    before_total, before = task.loss(net, fixed)
    train(
        task,
        TrainConfig(steps=10, lr=3e-3, warmup_steps=1, ckpt_every=10, log_every=10),
        tmp_path,
        show_progress=False,
    )
    after_total, after = task.loss(net, fixed)
    assert after["aux"] < before["aux"] and after_total.item() < before_total.item()
    with pytest.raises(ValueError, match="phrase"):
        net(b["images"], b["text"][:5], 2)


def test_backbone_presence_rules_need_backbone_outputs():
    from perception.presence import presence_value

    pres, scores = torch.tensor([-5.0, -4.0]), torch.full((2, 3), -3.0)
    mask = torch.full((2, 4, 4), -6.0)
    mask[1, 2, 2] = 2.0
    assert presence_value("mask_max", pres, scores, None, mask) == pytest.approx(
        float(torch.sigmoid(torch.tensor(2.0 / 8)))
    )
    mask[0, 0, 0] = 40.0  # far beyond float32's sigmoid resolution: still below 1
    assert presence_value("mask_max", pres, scores, None, mask) < 1.0
    assert presence_value("backbone_max", pres, scores, torch.tensor([0.0, 1.0]), mask) == (
        pytest.approx(float(torch.sigmoid(torch.tensor(1.0))))
    )
    with pytest.raises(ValueError, match="backbone"):
        presence_value("mask_max", pres, scores)
    with pytest.raises(ValueError, match="rule"):
        presence_value("vibes", pres, scores)
