"""The grammar on the hand-written everyday commands (tests/language/data/everyday_commands.yaml):
every command parses to its expected compact form or is refused with its expected code."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
import yaml

from perception.language import build_lexicon
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.language.parse import NotUnderstood
from perception.localizer import DEFAULT_BACKBONE_CKPT

DATA = Path(__file__).parent / "data" / "everyday_commands.yaml"
CASES = [
    pytest.param(cmd, want, id=f"{cat}-{i}")
    for cat, items in yaml.safe_load(DATA.read_text()).items()
    for i, (cmd, want) in enumerate(items)
]


@pytest.fixture(scope="module")
def words() -> ObjectWords:
    """The shipped backbone's trained words, WordNet for the rest (as the Localizer reads)."""
    blob = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)
    vocab = blob["vocabulary"]
    return ObjectWords(vocab, lambda: build_lexicon(vocab, "wordnet"))


def test_the_file_covers_every_category_with_several_phrasings():
    data = yaml.safe_load(DATA.read_text())
    assert len(CASES) >= 300
    assert all(len(v) >= 5 for v in data.values()), {k: len(v) for k, v in data.items()}


@pytest.mark.parametrize("command, want", CASES)
def test_everyday_command(words, command, want):
    if want.startswith("!"):
        with pytest.raises(NotUnderstood) as e:
            understand(command, words)
        assert e.value.code == want[1:], str(e.value)
        assert str(e.value)  # a message for the operator
    else:
        try:
            got = understand(command, words)
        except NotUnderstood as e:
            pytest.fail(f"refused ({e.code}): {e}")
        assert got.compact() == want
        # every token has a role: nothing was skipped over
        assert all(role for _, role in got.tokens), got.tokens


def test_an_unknown_word_is_named_in_the_refusal(words):
    with pytest.raises(NotUnderstood) as e:
        understand("pick up the red giraffe please", words)
    assert e.value.words == ("giraffe",) and "giraffe" in str(e.value)


def test_an_open_vocabulary_backbone_takes_unknown_nouns():
    open_words = ObjectWords(None)
    p = understand("pick up the red violin left of the spaceship", open_words)
    assert p.target.surface == "red violin" and p.relation.references[0].surface == "spaceship"
    with pytest.raises(NotUnderstood) as e:  # shell text is still nothing to act on
        understand("rm -f *.txt", open_words)
    assert e.value.code in ("gibberish", "unknown_words")
