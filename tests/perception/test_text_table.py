"""The shipped MiniLM feature table: every phrase a closed-vocabulary Localizer asks its
backbone for is in it, equal to a live encoding, and a fresh Localizer uses it."""

import torch

from perception.backbones.sim_backbone import TEXT_TABLE
from perception.backbones.text import MiniLMTextEncoder, canonical_phrases, read_feature_table
from perception.localizer import DEFAULT_BACKBONE_CKPT, Localizer, LocalizerConfig


def test_the_shipped_table_holds_every_canonical_phrase_as_minilm_encodes_it():
    vocab = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)["vocabulary"]
    table = read_feature_table(DEFAULT_BACKBONE_CKPT.with_name(TEXT_TABLE))
    phrases = canonical_phrases(vocab)
    assert set(phrases) <= set(table)
    live = MiniLMTextEncoder()
    for p in (phrases[0], phrases[-1], "red mug", "gold platter"):
        f = live.encode(p)  # equal but for float rounding (the table's float16 at worst)
        assert table[p].tokens.shape == f.tokens.shape
        assert torch.allclose(table[p].tokens, f.tokens, atol=1e-3, rtol=1e-3)
        assert torch.allclose(table[p].pooled, f.pooled, atol=1e-3, rtol=1e-3)


def test_a_table_is_written_in_half_precision_and_read_back_as_float(tmp_path):
    from perception.backbones.text import write_feature_table

    live = MiniLMTextEncoder()
    path = write_feature_table(live, ["red mug", "bowl"], tmp_path / "t.pt")
    stored = torch.load(path, weights_only=True)["features"]["red mug"]
    assert stored[0].dtype == torch.float16 and stored[1].dtype == torch.float16
    back = read_feature_table(path)["red mug"]
    f = live.encode("red mug")
    assert back.tokens.dtype == torch.float32 and back.tokens.shape == f.tokens.shape
    err = (back.tokens - f.tokens).abs().max() / f.tokens.abs().max()
    assert 0 < err < 1e-3  # rounded, but by no more than float16's step


def test_the_shipped_checkpoints_stay_within_20_mb():
    folder = DEFAULT_BACKBONE_CKPT.parent
    total = sum(p.stat().st_size for p in folder.iterdir() if p.is_file())
    assert total <= 20e6, f"{folder}: {total / 1e6:.1f} MB"


def test_a_localizer_in_trained_words_never_loads_minilm():
    loc = Localizer.from_config(LocalizerConfig())
    parse = loc.understand("could you grab the red mug left of the white bowl, please")
    for phrase in parse.phrases:
        for text in loc.backbone_phrases(phrase):
            loc.backbone.encode_text(text)
    for text in loc.backbone_phrases(loc.understand("the yellow thing").target):
        loc.backbone.encode_text(text)  # a generic head: every class with the colour
    assert not loc.backbone.text_encoder.loaded
