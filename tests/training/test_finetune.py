"""The finetune stage and its augmentations: closer views, sensor jitter, shifted-world data
with objects no trained word names, several datasets as one store."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import torch

from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet, save_checkpoint
from perception.training.augment import sensor_jitter, zoom
from perception.training.config import FinetuneStage, backbone_dir, load_config
from perception.training.pretrain import PretrainTask, ViewStore, view_sample
from perception.training.stages import run_finetune
from perception.training.textcache import TextCache, all_phrases
from perception.training.vocab import load_vocabulary

from .test_training import StubEncoder

VOCAB = load_vocabulary()


def _square_view(H=64, half=6, c=(30, 34)):
    img = np.full((H, H, 3), 120, np.uint8)
    lab = np.zeros((H, H), np.uint8)
    sl = (slice(c[0] - half, c[0] + half), slice(c[1] - half, c[1] + half))
    img[sl], lab[sl] = (200, 20, 20), 1
    return img, lab, (lab == 1).astype(np.float32)[None]


def test_zoom_enlarges_the_object_and_keeps_labels_on_its_pixels():
    img, lab, tgt = _square_view()
    rng = np.random.default_rng(0)
    zi, zl, zt = zoom(img, lab, tgt, 2.0, rng)
    assert zi.shape == img.shape and zl.shape == lab.shape and zt.shape == tgt.shape
    # a camera twice as close: about four times the object's pixels, all still labelled
    ratio = (zl == 1).sum() / (lab == 1).sum()
    assert 3.0 < ratio < 5.0
    assert np.array_equal(zt[0] > 0, zl == 1)
    red = (zi[..., 0] > 160) & (zi[..., 1] < 60)
    assert (red & (zl == 1)).sum() > 0.9 * red.sum()  # the red pixels are the labelled ones
    same = zoom(img, lab, tgt, 1.0, rng)
    assert same[0] is img and same[1] is lab  # z = 1: unchanged


def test_sensor_jitter_is_seeded_bounded_and_changes_the_image():
    x = torch.rand(3, 3, 16, 16)
    a = sensor_jitter(x.clone(), np.random.default_rng(5))
    b = sensor_jitter(x.clone(), np.random.default_rng(5))
    assert torch.equal(a, b) and a.shape == x.shape
    assert float(a.min()) >= 0.0 and float(a.max()) <= 1.0
    assert float((a - x).abs().mean()) > 1e-3
    # a white balance gain, not a new image: the channels stay correlated with the input
    assert np.corrcoef(a.flatten().numpy(), x.flatten().numpy())[0, 1] > 0.8


def _with_distractor(store: ViewStore) -> ViewStore:
    """Object 0 of every scene renamed to a class no trained word names."""
    objs = [dataclasses.replace(o, cls=("phone", *o.cls[1:])) for o in store.objects]
    return ViewStore(store.rgb, store.mask, objs, store.counts)


def test_objects_no_word_names_are_never_targets_and_label_background(synth_data):
    store = _with_distractor(ViewStore.load(synth_data))
    rng = np.random.default_rng(0)
    for s in range(store.rgb.shape[0]):
        for v in range(store.rgb.shape[1]):
            for _ in range(6):
                q = view_sample(store, s, v, VOCAB, "train", rng)
                if q is not None and q[2]:
                    assert not (q[1] * (store.mask[s, v] == 1)).any()  # never object 0
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16))
    task = PretrainTask(net, store, TextCache(encoder=StubEncoder()), VOCAB, 2, 0)
    lab = task._dense_labels(0, store.mask[0, 0])
    # its class is background; its colour is still a colour the vocabulary names
    assert (lab[0, store.mask[0, 0] == 1] == 0).all() and (lab[1, store.mask[0, 0] == 1] > 0).all()
    other = store.mask[0, 0] > 1
    assert other.any() and (lab[0, other] > 0).all()


def test_several_datasets_load_as_one_store(synth_data, synth_data_8views):
    one = ViewStore.load(synth_data)
    both = ViewStore.load_many([synth_data, synth_data], max_scenes=5)
    assert both.rgb.shape[0] == 2 * min(5, one.rgb.shape[0]) == len(both.objects)
    assert np.array_equal(both.rgb[:5], one.rgb[:5])
    with pytest.raises(ValueError, match="views or image size"):
        ViewStore.load_many([synth_data, synth_data_8views])


@pytest.mark.parametrize("context", [0, 12])
def test_finetune_stage_trains_the_pretrained_backbone_further(synth_data, tmp_path, context):
    out = tmp_path / "run"
    torch.manual_seed(0)
    cfg_net = SimBackboneConfig(
        widths=(8, 8, 16, 16),
        d_model=32,
        d_pix=16,
        aux_classes=len(VOCAB.classes),
        aux_colors=len(VOCAB.colors),
    )
    save_checkpoint(SimBackboneNet(cfg_net), out / "pretrain" / "sim_backbone.pt")
    text = TextCache(encoder=StubEncoder())
    for split in ("train", "val"):
        text.add(all_phrases(VOCAB, split))
    text.save(out / "text_cache.pt")  # the stage reads it: no MiniLM here
    recipe = tmp_path / "ft.yaml"
    recipe.write_text(
        f"name: t\nout: {out}\ntrain_data: {synth_data}\nval_data: {synth_data}\n"
        f"finetune:\n  data: [{synth_data}, {synth_data}]\n  val_data: [{synth_data}]\n"
        "  zoom_max: 2.0\n  sensor: true\n  batch_size: 2\n  phrases_per_image: 2\n"
        f"  val_every: 2\n  context_width: {context}\n"
        "  train: {steps: 3, warmup_steps: 1, ckpt_every: 3, log_every: 1}\n"
    )
    cfg = load_config(recipe)
    assert backbone_dir(cfg) == out / "finetune"
    assert backbone_dir(dataclasses.replace(cfg, finetune=None)) == out / "pretrain"
    path = run_finetune(cfg, resume=False, progress=False)
    assert path == out / "finetune" / "sim_backbone.pt"
    before = torch.load(out / "pretrain" / "sim_backbone.pt", weights_only=True)["state_dict"]
    after = torch.load(path, weights_only=True)["state_dict"]
    assert any(not torch.equal(before[k], after[k]) for k in before)
    # grown by a stride-16 context stage when asked: its weights are saved with it
    saved = torch.load(path, weights_only=True)
    assert saved["config"]["context_width"] == context
    assert any(k.startswith("enc16.") for k in after) == bool(context)
    m = json.loads((out / "finetune" / "metrics.json").read_text())
    name = Path(synth_data).name
    assert m["train_scenes"] == 14 and 0.0 <= m[f"{name}_miou"] <= 1.0 and "miou" in m
    # a recipe without the stage: nothing runs
    assert run_finetune(dataclasses.replace(cfg, finetune=None), False, False) is None


def test_the_finetune_recipes_start_from_the_sim_run_and_bad_recipes_get_one_line(tmp_path, capsys):
    import argparse

    from perception.training.cli import train as train_cli

    assert load_config(Path("perception/training/configs/sim.yaml")).finetune is None
    for name in ("finetune_shift", "finetune_wrist"):
        cfg = load_config(Path(f"perception/training/configs/{name}.yaml"))
        assert cfg.base == Path("runs/sim") and Path("data/wrist") in cfg.finetune.data
        assert backbone_dir(cfg) == Path(f"runs/{name}/finetune")
    with pytest.raises(ValueError, match="zoom_max"):
        FinetuneStage(data=(Path("a"),), zoom_max=0.5)
    with pytest.raises(ValueError, match="data"):
        FinetuneStage()
    with pytest.raises(ValueError, match="context_width"):
        FinetuneStage(data=(Path("a"),), context_width=-1)
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nout: o\ntrain_data: a\nval_data: b\nfinetune: {data: [a], zoom: 2}\n")
    args = argparse.Namespace(
        config=str(bad), out=None, base=None, decoder_set=[], decoder_train_set=[], stage=None
    )
    assert train_cli.run(args) == 2
    out = capsys.readouterr().out.strip()
    assert out.startswith("error:") and "zoom" in out and len(out.splitlines()) == 1
    # a start checkpoint that is not there: one line when the stage runs, nothing trained
    gone = tmp_path / "gone.yaml"
    gone.write_text(f"name: x\nout: {tmp_path / 'o'}\ntrain_data: a\nval_data: b\n"
                    "finetune: {data: [a], init: no/such.pt}\n")  # fmt: skip
    args = argparse.Namespace(config=str(gone), out=None, base=None, decoder_set=[],
                              decoder_train_set=[], stage=["finetune"], resume=False,
                              no_progress=True, backbone=None, backbone_weights=None,
                              decoder_quality=None)  # fmt: skip
    assert train_cli.run(args) == 2
    out = capsys.readouterr().out.strip().splitlines()
    assert out[-1] == "error: finetune: no backbone checkpoint no/such.pt to start from"
    assert not (tmp_path / "o" / "finetune").exists()
