"""The wndb(5) reader: binary search over sorted index files, synsets read at their offsets."""

from __future__ import annotations

import pytest

from perception.language.wordnet import WordNet, WordNetError, find_wordnet_root


def test_every_lemma_is_found_and_its_synsets_name_it(wordnet_root, wordnet_synsets):
    wn = WordNet(wordnet_root)
    for _, pos, _, lemmas, _ in wordnet_synsets:
        for lemma in lemmas:
            keys = wn.synsets(lemma.replace("_", " "), pos)
            assert keys, lemma
            names = [wn.synset(k).lemmas for k in keys]
            assert any(lemma.replace("_", " ") in ls for ls in names)
    # the sense order of the index is kept: "green" the colour before the drug
    first, second = (wn.synset(k) for k in wn.synsets("green", "n"))
    assert (first.lexfile, second.lexfile) == (7, 6)


@pytest.mark.parametrize("word", ["aardvark", "zzz", "cupx", "blu", "", "navy blue green"])
def test_words_that_are_not_lemmas_have_no_synsets(wordnet_root, word):
    assert WordNet(wordnet_root).synsets(word, "n") == ()


def test_pointers_resolve_to_the_named_synsets(wordnet_root):
    wn = WordNet(wordnet_root)
    flask = wn.synset(wn.synsets("flask", "n")[0])
    (hyper,) = [p for p in flask.pointers if p.symbol == "@"]
    assert wn.synset((hyper.offset, hyper.pos)).lemmas == ("bottle",)
    red_a = wn.synset(wn.synsets("scarlet", "a")[0])
    assert red_a.pos == "a" and "crimson" in red_a.lemmas


def test_base_forms_use_the_exception_list_and_plural_rules(wordnet_root):
    wn = WordNet(wordnet_root)
    assert wn.base_forms("dishes", "n") == ("dish",)
    assert wn.base_forms("cups", "n") == ("cup",)
    assert wn.base_forms("boxes", "n") == ("box",)
    assert wn.base_forms("mugs", "a") == ()


def test_a_missing_database_names_where_it_looked_and_how_to_install(tmp_path):
    with pytest.raises(WordNetError, match="wordnet-base"):
        find_wordnet_root(tmp_path)
    with pytest.raises(WordNetError, match=str(tmp_path)):
        WordNet(tmp_path)


def test_wnsearchdir_is_honoured(wordnet_root, monkeypatch):
    monkeypatch.setenv("WNSEARCHDIR", str(wordnet_root))
    assert find_wordnet_root() == wordnet_root
