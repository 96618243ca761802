"""The lexicon: unseen words onto trained concepts by WordNet relations, never by guesswork."""

from __future__ import annotations

from pathlib import Path

import pytest

from perception.language import Lexicon, LexiconConfig, WordNet, WordNetError, build_lexicon
from perception.language.wordnet import find_wordnet_root

VOCAB = {
    "colour": {"red": ["red"], "blue": ["blue"], "green": ["green"], "black": ["black"]},
    "object": {
        "mug": ["mug", "teacup"],
        "bottle": ["bottle"],
        "box": ["box"],
        "bowl": ["bowl"],
        "plate": ["plate"],
        "fruit": ["lemon"],
    },
}


@pytest.fixture
def lexicon(wordnet_root) -> Lexicon:
    return Lexicon(VOCAB, WordNet(wordnet_root))


@pytest.mark.parametrize(
    ("phrase", "expected", "via"),
    [
        ("crimson mug", "red mug", "red"),  # synonym (shared adjective synset)
        ("flask", "bottle", "bottle"),  # a kind of bottle (hypernym)
        ("carton", "box", "box"),
        ("cup", "mug", "teacup"),  # the trained teacup is a kind of cup (one step down)
        ("navy blue bottle", "blue bottle", "blue"),  # a two-word collocation first
        ("navy-blue bottle", "blue bottle", "blue"),  # hyphenated: the same collocation
        ("dark box", "black box", "black"),  # similar-to between adjectives
        ("dishes", None, None),  # plural of "dish": bowl and plate tie -> unchanged
    ],
)
def test_rewrites(lexicon, phrase, expected, via):
    r = lexicon.rewrite(phrase)
    if expected is None:
        assert r.phrase == phrase and r.substitutions == ()
    else:
        assert r.phrase == expected
        assert via in {s.via for s in r.substitutions}


def test_known_words_and_non_words_are_left_alone(lexicon):
    for phrase in ("red mug", "blue teacup", "x7 mug", "mug"):
        assert lexicon.rewrite(phrase).phrase == phrase
        assert lexicon.rewrite(phrase).substitutions == ()


def test_no_sibling_paths(lexicon):
    # lime and lemon are both citrus: a sibling is no synonym
    assert lexicon.match("lime") is None


def test_a_rare_sense_outside_the_concept_kind_does_not_count(lexicon):
    # "jet" shares a drug-name synset with "green"; a colour is no artifact
    assert lexicon.match("jet") is None


def test_a_fruit_counts_its_food_and_plant_senses_and_only_a_fruit(wordnet_root):
    vocab = {"object": {"pear": ["pear"], "banana": ["banana"], "plate": ["plate"]}}
    lex = Lexicon(vocab, WordNet(wordnet_root))
    assert (lex.match("bosc").concept, lex.match("bosc").via) == ("pear", "pear")  # a food
    assert lex.match("dwarf banana").concept == "banana"  # a plant: WordNet's banana tree
    assert lex.match("herb") is None  # no step down into a plant: not every herb is a banana
    # "plate" is first an artifact: its main-course sense names no plate
    assert lex.match("main course") is None


def test_ties_between_concepts_stay_unchanged(lexicon):
    # a dish is a generalisation of both bowl and plate
    assert lexicon.match("dish") is None
    strict = Lexicon(VOCAB, lexicon.wordnet, LexiconConfig(margin=0.0))
    assert strict.match("dish") is not None  # without the margin one of them would win


def test_the_cost_limit_refuses_far_matches(wordnet_root):
    lex = Lexicon(VOCAB, WordNet(wordnet_root), LexiconConfig(max_cost=0.5))
    assert lex.match("flask") is None  # one hypernym step costs 1.0
    assert lex.match("crimson") is not None  # a synonym costs 0


def test_bad_vocabularies_and_configs_are_refused(wordnet_root):
    wn = WordNet(wordnet_root)
    with pytest.raises(ValueError, match="unknown concept kinds"):
        Lexicon({"flavour": {"sweet": ["sweet"]}}, wn)
    with pytest.raises(ValueError, match="at least one concept"):
        Lexicon({"colour": {}}, wn)
    with pytest.raises(ValueError, match="step"):
        LexiconConfig(step=-1.0)


def test_build_lexicon_modes(wordnet_root, tmp_path):
    assert build_lexicon(VOCAB, "none") is None
    assert build_lexicon(None, "wordnet", str(wordnet_root)) is None  # open vocabulary
    assert isinstance(build_lexicon(VOCAB, "wordnet", str(wordnet_root)), Lexicon)
    with pytest.raises(WordNetError):
        build_lexicon(VOCAB, "wordnet", str(tmp_path))
    assert build_lexicon(VOCAB, "auto", str(tmp_path)) is None  # warns, goes on without
    with pytest.raises(ValueError, match="allowed"):
        build_lexicon(VOCAB, "llm")


def _system_wordnet() -> Path | None:
    try:
        return find_wordnet_root()
    except WordNetError:
        return None


@pytest.mark.skipif(_system_wordnet() is None, reason="the WordNet database is not installed")
def test_the_shipped_vocabulary_on_the_real_wordnet():
    """The shipped backbone's trained words with the system WordNet: every synonym a user is
    likely to say for a trained concept either maps to it or stays unchanged, never elsewhere."""
    from perception.language.vocabulary import load_vocabulary

    vocab = load_vocabulary()
    lex = Lexicon(vocab.trained_words(), WordNet())
    assert lex.rewrite("crimson cup").phrase == "red mug"
    assert lex.rewrite("flask").phrase == "bottle"
    assert lex.rewrite("tin").phrase == "can"
    for word, wrong in (("lime", "yellow"), ("saucer", "bowl"), ("sphere", "cube")):
        got = lex.match(word)
        assert got is None or got.concept != wrong, (word, got)
    # the novel classes' fruit through WordNet's food and plant senses, and nothing else's
    full = Lexicon(vocab.with_novel().trained_words(), WordNet())
    for word, concept in (("bosc", "pear"), ("granny smith", "apple"), ("dwarf banana", "banana")):
        assert full.match(word).concept == concept, word
    for word in ("herb", "main course", "boxwood"):
        assert full.match(word) is None, word


def test_the_last_object_word_is_the_head_of_a_compound(lexicon):
    # "carton" alone is a box; before "mug" it is a modifier and is dropped
    r = lexicon.rewrite("crimson carton mug")
    assert r.phrase == "red mug"
    assert [(s.word, s.concept) for s in r.substitutions] == [("crimson", "red"), ("carton", "mug")]
    assert lexicon.rewrite("flask bottle").phrase == "bottle"  # no "bottle bottle"
    assert lexicon.rewrite("dish plate").phrase == "dish plate"  # unmatched words stay


def test_describe_reads_substitutions_and_their_json(lexicon):
    from perception.language import describe

    subs = lexicon.rewrite("crimson flask").substitutions
    lines = describe(subs)
    assert lines == describe([s._asdict() for s in subs])  # episode.json holds the dicts
    assert lines[0].startswith("read 'crimson' as 'red'") and "'bottle'" in lines[1]


def test_a_synonym_of_two_trained_classes_names_both(wordnet_root):
    vocab = {"object": {"can": ["can"], "canister": ["canister"], "bowl": ["bowl"],
                        "plate": ["plate"]}}  # fmt: skip
    lex = Lexicon(vocab, WordNet(wordnet_root))
    s = lex.match("tin")  # WordNet's tin is a can (first sense) and a canister
    assert (s.concept, s.also, s.via) == ("can", ("canister",), "can")
    assert s.cost == pytest.approx(0.0)
    # a broader word tied between classes ("dish": a bowl, a plate) is a synonym of neither
    assert lex.match("dish") is None
    wide = Lexicon(vocab, WordNet(wordnet_root), LexiconConfig(shared_max=2.0))
    assert wide.match("dish").also == ("plate",)  # what shared_max decides
    # a clear winner has no alternatives
    assert Lexicon({"object": {"can": ["can"]}}, WordNet(wordnet_root)).match("tin").also == ()


def test_a_colour_tied_between_two_colours_stays_unread(wordnet_root):
    vocab = {"colour": {"red": ["red"], "maroon": ["scarlet"]}}  # crimson: red and scarlet
    assert Lexicon(vocab, WordNet(wordnet_root)).match("crimson") is None
