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
        f = live.encode(p)  # equal but for float rounding (it depends on torch's thread count)
        assert table[p].tokens.shape == f.tokens.shape
        assert torch.allclose(table[p].tokens, f.tokens, atol=1e-5, rtol=1e-5)
        assert torch.allclose(table[p].pooled, f.pooled, atol=1e-6, rtol=1e-5)


def test_a_localizer_in_trained_words_never_loads_minilm():
    loc = Localizer.from_config(LocalizerConfig())
    parse = loc.understand("could you grab the red mug left of the white bowl, please")
    for phrase in parse.phrases:
        for text in loc.backbone_phrases(phrase):
            loc.backbone.encode_text(text)
    for text in loc.backbone_phrases(loc.understand("the yellow thing").target):
        loc.backbone.encode_text(text)  # a generic head: every class with the colour
    assert not loc.backbone.text_encoder.loaded
