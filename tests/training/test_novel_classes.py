"""A recipe with ``classes: all``: the shifted world's novel classes become trained classes of
the sim backbone (the vocabulary, its held-out words, the widened dense head, the checkpoint's
words and what the Localizer then understands)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from perception.backbones.sim_backbone import (
    SimBackbone,
    SimBackboneConfig,
    SimBackboneNet,
    save_checkpoint,
    widen_aux_classes,
)
from perception.language.parse import NotUnderstood
from perception.localizer import Localizer, LocalizerConfig
from perception.training.config import load_config, recipe_vocabulary
from perception.training.vocab import load_vocabulary
from sim.datagen import class_order
from sim.objects import load_vocabulary as load_sim_vocabulary


def test_novel_classes_follow_the_trained_ones_in_datagen_order():
    base = load_vocabulary()
    full = base.with_novel()
    assert full.classes[: len(base.classes)] == base.classes
    assert len(full.classes) == len(base.classes) + 8
    # datagen's obj_class indices: trained classes first, then the others sorted
    named = [c for c in class_order(load_sim_vocabulary()) if c in full.classes]
    assert tuple(named) == full.classes
    assert full.with_novel().classes == full.classes  # idempotent


def test_the_first_synonym_of_a_novel_class_is_held_out_even_when_it_is_a_phrase():
    full = load_vocabulary().with_novel()
    held = set(full.held_out_words())
    assert {"plantain", "crab apple", "toy car", "tumbler"} <= held
    for cls in full.classes:
        train = full.class_words(cls, "train")
        assert cls in train
        assert not held & set(train), cls
        assert set(full.class_words(cls, "val")) >= set(train) | set(full.held_out_of(cls))
    assert full.trained_words()["object"]["apple"] == ["apple"]


def test_the_shipped_backbones_list_the_base_and_the_full_vocabulary():
    from perception.localizer import CHECKPOINT_DIR, DEFAULT_BACKBONE_CKPT

    base = load_vocabulary()
    shipped = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)
    assert shipped["vocabulary"] == base.with_novel().trained_words()
    # the base classes keep the words the eight-class backbone was trained on
    for kind, concepts in base.trained_words().items():
        assert {c: shipped["vocabulary"][kind][c] for c in concepts} == concepts
    decoder_own = torch.load(CHECKPOINT_DIR / "gasa_backbone.pt", weights_only=True)
    assert decoder_own["vocabulary"] == base.trained_words()


def test_widening_the_dense_head_keeps_every_trained_channel():
    torch.manual_seed(0)
    net = SimBackboneNet(SimBackboneConfig(aux_classes=8, aux_colors=8)).eval()
    d2 = net.encode(torch.rand(2, 3, 32, 32))["d2"]
    before = net.aux_head(d2)
    widen_aux_classes(net, 16)
    after = net.aux_head(d2)
    assert net.cfg.aux_classes == 16 and after.shape[1] == 17 + 9
    assert torch.allclose(after[:, :9], before[:, :9])  # background + the 8 trained classes
    assert torch.allclose(after[:, 17:], before[:, 9:])  # colours
    # a new class starts below the background at every pixel
    assert (after[:, 9:17] < after[:, :1] - 3.0).all()
    with pytest.raises(ValueError, match="cannot become"):
        widen_aux_classes(net, 12)


def test_a_recipe_names_its_class_set(tmp_path):
    recipe = tmp_path / "r.yaml"
    recipe.write_text("name: r\nout: o\ntrain_data: a\nval_data: b\nclasses: all\n")
    assert len(recipe_vocabulary(load_config(recipe)).classes) == 16
    recipe.write_text("name: r\nout: o\ntrain_data: a\nval_data: b\n")
    assert recipe_vocabulary(load_config(recipe)).classes == load_vocabulary().classes
    recipe.write_text("name: r\nout: o\ntrain_data: a\nval_data: b\nclasses: novel\n")
    with pytest.raises(ValueError, match="classes 'novel'"):
        load_config(recipe)


def _localizer(path) -> Localizer:
    return Localizer(SimBackbone(checkpoint=path), None, None, LocalizerConfig(lexicon="none"))


def test_a_backbone_trained_on_every_class_understands_a_banana(tmp_path):
    torch.manual_seed(0)
    full, base = load_vocabulary().with_novel(), load_vocabulary()
    net = SimBackboneNet(SimBackboneConfig(aux_classes=16, aux_colors=8))
    wide = save_checkpoint(net, tmp_path / "all.pt", vocabulary=full.trained_words())
    narrow = save_checkpoint(net, tmp_path / "base.pt", vocabulary=base.trained_words())
    parse = _localizer(wide).understand("pick up the yellow banana")
    assert parse.target.head is not None
    assert "banana" in _localizer(wide).backbone_phrases(parse.target)[0]
    with pytest.raises(NotUnderstood):
        _localizer(narrow).understand("pick up the yellow banana")
    # a held-out word of a novel class is no trained word: refused without a lexicon
    with pytest.raises(NotUnderstood):
        _localizer(wide).understand("pick up the plantain")
    assert np.isfinite(net.aux_head.weight.detach().numpy()).all()
