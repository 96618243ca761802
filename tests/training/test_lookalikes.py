"""Lookalike absent phrases: a class the scene lacks, drawn by the backbone's confusion with a
visible object, with an empty target; the confusion matrix; the finetune stage that uses them."""

from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest
import torch

from perception.backbones.sim_backbone import SimBackboneConfig, SimBackboneNet, save_checkpoint
from perception.training.config import load_config
from perception.training.lookalikes import class_confusion, class_frequency, lookalike_absent
from perception.training.pretrain import PretrainTask, ViewStore
from perception.training.queries import SceneObjects
from perception.training.stages import run_finetune
from perception.training.textcache import TextCache, all_phrases
from perception.training.vocab import load_vocabulary

from .test_training import StubEncoder

VOCAB = load_vocabulary().with_novel()
CLASSES = list(VOCAB.classes)


def _objects(cls, color, visible):
    n = len(cls)
    return SceneObjects(
        tuple(cls), tuple(color), np.zeros((n, 3)), np.full((n, 3), 0.05), np.array(visible)
    )


def _split(text: str) -> tuple[str, str]:
    """(colour words or "", class) of a phrase."""
    hits = [
        (text[: -len(w)].strip(), c)
        for c in CLASSES
        for w in VOCAB.class_words(c, "train")
        if text == w or text.endswith(" " + w)
    ]
    assert hits, text
    return max(hits, key=lambda h: -len(h[0]))  # the longest class word


def _class_of(text: str) -> str:
    return _split(text)[1]


def test_a_lookalike_is_the_class_the_confusion_points_to_never_one_in_the_scene():
    objs = _objects(["mug", "bowl", "glass"], ["red", "white", "blue"], [True, True, False])
    conf = np.zeros((len(CLASSES), len(CLASSES)))
    conf[CLASSES.index("mug"), CLASSES.index("glass")] = 0.9  # in the scene (unseen here)
    conf[CLASSES.index("mug"), CLASSES.index("can")] = 0.6
    conf[CLASSES.index("bowl"), CLASSES.index("plate")] = 0.8
    rng = np.random.default_rng(0)
    texts = [lookalike_absent(objs, VOCAB, conf, rng) for _ in range(200)]
    got = Counter(_class_of(t) for t in texts)
    assert set(got) == {"can", "plate"}  # never glass: the scene has one, seen or not
    colours = [_split(t)[0] for t in texts]
    assert 60 < sum(bool(c) for c in colours) < 140  # the object's colour about half the time
    seen = VOCAB.color_words("red", "train") + VOCAB.color_words("white", "train")
    assert all(c in seen for c in colours if c)


def test_without_confusion_any_absent_class_and_none_without_a_visible_object():
    objs = _objects(["mug", "ball"], ["red", "red"], [True, False])
    rng = np.random.default_rng(1)
    conf = np.zeros((len(CLASSES), len(CLASSES)))
    got = {_class_of(lookalike_absent(objs, VOCAB, conf, rng, p_color=0.0)) for _ in range(300)}
    assert got == set(CLASSES) - {"mug", "ball"}
    unseen = _objects(["mug"], ["red"], [False])
    assert lookalike_absent(unseen, VOCAB, conf, rng) is None
    everything = _objects(CLASSES, ["red"] * len(CLASSES), [True] * len(CLASSES))
    assert lookalike_absent(everything, VOCAB, conf, rng) is None


def test_class_confusion_is_a_mean_mask_probability_per_class_pair(synth_data):
    store = ViewStore.load(synth_data)
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16))
    net.train()
    conf = class_confusion(net, store, TextCache(encoder=StubEncoder()), VOCAB, n_scenes=3)
    assert conf.shape == (len(CLASSES), len(CLASSES)) and net.training  # mode restored
    assert np.all(np.diag(conf) == 0) and np.all((conf >= 0) & (conf <= 1))
    seen = {c for o in store.objects for c in o.cls}
    rows = conf.sum(1) > 0
    assert rows.any() and all(CLASSES[i] in seen for i in np.nonzero(rows)[0])
    assert not rows[CLASSES.index("glass")]  # the synthetic scenes hold no novel class


def test_pretrain_batches_carry_lookalikes_with_empty_targets(synth_data):
    store = ViewStore.load(synth_data)
    net = SimBackboneNet(SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16))
    text = TextCache(encoder=StubEncoder())
    with pytest.raises(ValueError, match="confusion"):
        PretrainTask(net, store, text, VOCAB, 2, 0, hard_absent=0.5)
    conf = np.ones((len(CLASSES), len(CLASSES)))

    def absent_share(p):
        task = PretrainTask(net, store, text, VOCAB, 8, 0, phrases_per_image=4, hard_absent=p,
                            confusion=conf)  # fmt: skip
        batches = [task.batch(step, 0, 1) for step in range(6)]
        return batches[0], float(np.mean([(b["present"] == 0).float().mean() for b in batches]))

    (_, plain), (batch, hard) = absent_share(0.0), absent_share(0.5)
    assert plain < 0.3 and hard > 0.45  # 15% absent phrases; with half lookalikes, ~58%
    absent = batch["present"] == 0
    assert batch["target"][absent].sum() == 0 and batch["target"][~absent].sum() > 0


def test_the_finetune_stage_keeps_its_confusion_for_a_resumed_run(synth_data, tmp_path):
    out = tmp_path / "run"
    torch.manual_seed(0)
    cfg_net = SimBackboneConfig(widths=(8, 8, 16, 16), d_model=32, d_pix=16)
    save_checkpoint(SimBackboneNet(cfg_net), out / "pretrain" / "sim_backbone.pt")
    text = TextCache(encoder=StubEncoder())
    text.add(all_phrases(VOCAB, "train") + all_phrases(VOCAB, "val"))
    text.save(out / "text_cache.pt")
    recipe = tmp_path / "ft.yaml"
    recipe.write_text(
        f"name: t\nout: {out}\ntrain_data: {synth_data}\nval_data: {synth_data}\nclasses: all\n"
        f"finetune:\n  data: [{synth_data}]\n  hard_absent: 0.3\n  confusion_scenes: 3\n"
        "  batch_size: 2\n  phrases_per_image: 2\n  val_every: 10\n"
        "  train: {steps: 2, warmup_steps: 1, ckpt_every: 2, log_every: 1}\n"
    )
    cfg = load_config(recipe)
    run_finetune(cfg, resume=False, progress=False)
    saved = json.loads((out / "finetune" / "confusion.json").read_text())
    assert saved["classes"] == CLASSES and np.asarray(saved["confusion"]).shape == (16, 16)
    saved["confusion"][0][1] = 0.123  # a resumed run reads the stored matrix
    (out / "finetune" / "confusion.json").write_text(json.dumps(saved))
    run_finetune(cfg, resume=True, progress=False)
    again = json.loads((out / "finetune" / "confusion.json").read_text())
    assert again["confusion"][0][1] == 0.123
    bad = tmp_path / "bad.yaml"
    bad.write_text(recipe.read_text().replace("hard_absent: 0.3", "hard_absent: 1.5"))
    with pytest.raises(ValueError, match="hard_absent"):
        load_config(bad)


def test_rare_classes_are_drawn_as_the_source_by_their_weight(synth_data):
    objs = _objects(["mug", "bowl"], ["red", "white"], [True, True])
    conf = np.zeros((len(CLASSES), len(CLASSES)))
    conf[CLASSES.index("mug"), CLASSES.index("glass")] = 1.0
    conf[CLASSES.index("bowl"), CLASSES.index("plate")] = 1.0
    weight = np.ones(len(CLASSES))
    weight[CLASSES.index("bowl")] = 9.0  # a class nine times rarer
    rng = np.random.default_rng(2)
    got = Counter(
        _class_of(lookalike_absent(objs, VOCAB, conf, rng, source_weight=weight))
        for _ in range(400)
    )
    assert set(got) == {"glass", "plate"} and 0.8 < got["plate"] / 400 < 0.97
    store = ViewStore.load(synth_data)
    freq = class_frequency(store, VOCAB)
    assert freq.shape == (len(CLASSES),) and freq.min() >= 1
    assert freq[CLASSES.index("glass")] == 1  # never seen: the floor
    assert freq[:8].sum() > 8  # the synthetic scenes' classes were counted
