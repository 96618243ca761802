"""The Localizer hands the backbone its trained words and says what it rewrote."""

from __future__ import annotations

import numpy as np
import pytest

from perception.capture import Capture, View
from perception.language import Lexicon, WordNet
from perception.localizer import Localizer, LocalizerConfig

VOCAB = {"colour": {"red": ["red"]}, "object": {"mug": ["mug", "teacup"], "box": ["box"]}}


def _capture(n=2, hw=(32, 32)):
    rng = np.random.default_rng(0)
    K = np.array([[30.0, 0, hw[1] / 2], [0, 30.0, hw[0] / 2], [0, 0, 1]])
    views = []
    for i in range(n):
        T = np.eye(4)
        T[:3, 3] = [0.1 * i, 0.0, 0.0]
        rgb = rng.integers(0, 255, (*hw, 3), dtype=np.uint8)
        views.append(View(f"cam{i}", rgb, np.full(hw, 1.0, np.float32), K, T))
    return Capture(tuple(views))


def _checkpoint_with_vocabulary(tmp_path):
    """A random-weight sim backbone checkpoint that lists VOCAB as its trained words."""
    import torch

    from perception.backbones.sim_backbone import SimBackboneNet, save_checkpoint

    torch.manual_seed(0)
    path = save_checkpoint(SimBackboneNet(), tmp_path / "bb.pt")
    blob = torch.load(path, weights_only=True)
    blob["vocabulary"] = VOCAB
    torch.save(blob, path)
    return path


class _Recording:
    """Wraps a backbone and records the phrases its text encoder gets."""

    def __init__(self, backbone):
        self._bb, self.texts = backbone, []

    def encode_text(self, texts):
        self.texts.append(texts)
        return self._bb.encode_text(texts)

    def __getattr__(self, name):
        return getattr(self._bb, name)


@pytest.fixture(scope="module")
def backbone():
    import torch

    from perception.backbones import build_backbone

    torch.set_num_threads(1)
    return build_backbone("sim")  # random weights: plumbing only


def test_the_backbone_gets_trained_words_and_the_result_lists_them(backbone, wordnet_root):
    from perception.geometry import build_provider

    rec = _Recording(backbone)
    lex = Lexicon(VOCAB, WordNet(wordnet_root))
    # the class competition's maps ask every class word too: off, to see the phrases alone
    cfg = LocalizerConfig(class_competition=False)
    loc = Localizer(rec, None, build_provider("calibrated"), cfg, lex)
    r = loc.locate(_capture(), "the crimson cup left of the carton")
    assert rec.texts == ["red mug", "box"]
    assert [(s.word, s.concept) for s in r.substitutions] == [
        ("crimson", "red"),
        ("cup", "mug"),
        ("carton", "box"),
    ]
    assert r.parsed.target.surface == "crimson cup"  # the user's words are kept
    doc = r.to_json()
    assert [s["concept"] for s in doc["substitutions"]] == ["red", "mug", "box"]
    if not r.found:
        assert "crimson cup" in r.message or "carton" in r.message


def test_without_a_lexicon_phrases_go_in_unchanged(backbone):
    from perception.geometry import build_provider

    rec = _Recording(backbone)
    loc = Localizer(rec, None, build_provider("calibrated"), LocalizerConfig(lexicon="none"))
    r = loc.locate(_capture(), "the crimson cup")  # an open vocabulary: words as written
    assert rec.texts == ["crimson cup"] and r.substitutions == ()


def test_without_a_lexicon_a_closed_vocabulary_refuses_unseen_words(backbone):
    from perception.geometry import build_provider

    rec = _Recording(backbone)
    rec.vocabulary = VOCAB
    loc = Localizer(rec, None, build_provider("calibrated"), LocalizerConfig(lexicon="none"))
    r = loc.locate(_capture(), "the crimson cup")
    assert r.status == "not_understood" and rec.texts == []
    assert r.refusal["words"] == ["crimson", "cup"]


def test_from_config_builds_the_lexicon_from_the_checkpoint_vocabulary(
    tmp_path, wordnet_root, monkeypatch
):
    path = _checkpoint_with_vocabulary(tmp_path)
    monkeypatch.setenv("WNSEARCHDIR", str(wordnet_root))
    cfg = LocalizerConfig(backbone_weights=str(path), lexicon="wordnet")
    loc = Localizer.from_config(cfg)
    assert loc.backbone.vocabulary == VOCAB
    assert loc.rewrite("crimson teacup").phrase == "red teacup"
    assert (
        Localizer.from_config(LocalizerConfig(backbone_weights=str(path), lexicon="none")).lexicon
        is None
    )
    with pytest.raises(ValueError, match="lexicon"):
        LocalizerConfig(lexicon="gpt")


def test_the_shipped_backbone_lists_the_words_it_was_trained_on():
    import torch

    from perception.language.vocabulary import load_vocabulary
    from perception.localizer import DEFAULT_BACKBONE_CKPT

    vocab = load_vocabulary().with_novel()  # the shipped backbone: every class (classes: all)
    blob = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)
    assert blob["vocabulary"] == vocab.trained_words()
    tokens = {
        t
        for kind in blob["vocabulary"].values()
        for ws in kind.values()
        for w in ws
        for t in w.split()
    }
    assert not tokens & set(
        vocab.held_out_words()
    )  # the lexicon never sees a held-out word as known


def test_injected_parts_get_the_lexicon_the_config_asks_for(tmp_path, wordnet_root, monkeypatch):
    """Episodes build the Localizer from parts: the backbone's vocabulary still brings the
    lexicon (config lexicon='auto'), and lexicon='none' still turns it off."""
    from perception.backbones.sim_backbone import SimBackbone
    from perception.geometry import build_provider

    path = _checkpoint_with_vocabulary(tmp_path)
    monkeypatch.setenv("WNSEARCHDIR", str(wordnet_root))
    bb = SimBackbone(checkpoint=path)
    on = Localizer(bb, None, build_provider("calibrated"), LocalizerConfig())
    assert on.rewrite("crimson cup").phrase == "red mug"
    off = Localizer(bb, None, build_provider("calibrated"), LocalizerConfig(lexicon="none"))
    assert off.lexicon is None and off.rewrite("crimson cup").phrase == "crimson cup"


def test_locate_cli_says_how_it_read_unseen_words(tmp_path, wordnet_root, monkeypatch, capsys):
    import json

    from sim.cli import main

    cap_dir = _capture().save(tmp_path / "cap")
    out = tmp_path / "out"
    monkeypatch.setenv("WNSEARCHDIR", str(wordnet_root))
    args = [
        "locate",
        "--capture",
        str(cap_dir),
        "--text",
        "grab the crimson mug",
        "--out",
        str(out),
    ]
    assert main([*args, "--lexicon", "wordnet"]) in (0, 1)  # found or not
    assert "read 'crimson' as 'red'" in capsys.readouterr().out
    doc = json.loads((out / "result.json").read_text())
    assert [s["word"] for s in doc["substitutions"]] == ["crimson"]
    # a required WordNet that is not there: a clear error, exit code 2
    monkeypatch.setenv("WNSEARCHDIR", str(tmp_path / "empty"))
    monkeypatch.setattr("perception.language.wordnet.DEFAULT_ROOTS", ())
    assert main([*args, "--lexicon", "wordnet"]) == 2
    assert "wordnet-base" in capsys.readouterr().err


def test_a_word_naming_two_classes_asks_the_backbone_for_both(backbone, wordnet_root):
    from perception.geometry import build_provider
    from perception.language import describe

    vocab = {"colour": {"red": ["red"]}, "object": {"can": ["can"], "canister": ["canister"]}}
    rec = _Recording(backbone)
    rec.vocabulary = vocab
    lex = Lexicon(vocab, WordNet(wordnet_root))
    loc = Localizer(rec, None, build_provider("calibrated"), LocalizerConfig(), lex)
    r = loc.locate(_capture(), "grab the red tin")
    assert rec.texts == ["red can", "red canister"]  # either class may be the target
    assert r.parsed.target.heads == ("can", "canister")
    assert describe(r.to_json()["substitutions"]) == [
        "read 'tin' as 'can' or 'canister' (WordNet: via 'can')"
    ]
    if r.found:
        assert r.chosen_class in ("can", "canister")
