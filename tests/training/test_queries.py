"""GT-aware query generation: every qualifier / relation is TRUE for the commanded object under
the robot convention (checked here independently of the selection code), absent queries name
nothing in the scene, and held-out words / combinations / phrasings stay out of training."""

from __future__ import annotations

import numpy as np
import pytest

from perception.spatial.parser import parse_query
from perception.training.queries import KINDS, SceneObjects, sample_query
from perception.training.vocab import (
    HELD_OUT_COMBOS,
    VAL_QUALIFIER_PHRASES,
    VAL_RELATION_PHRASES,
    load_vocabulary,
)

VOCAB = load_vocabulary()


def random_scene(rng) -> SceneObjects:
    n = int(rng.integers(2, 9))
    cls = list(rng.choice(VOCAB.classes, n))
    if rng.random() < 0.7:
        cls[1] = cls[0]
    col = list(rng.choice(VOCAB.colors, n))
    if rng.random() < 0.5:
        col[1] = col[0]
    xy = rng.uniform([0.4, -0.4], [0.9, 0.4], (n, 2))
    size = rng.uniform(0.04, 0.12, (n, 3))
    z = size[:, 2] / 2 + (rng.random(n) < 0.1) * 0.1  # a few raised (stacked) objects
    return SceneObjects(tuple(cls), tuple(col), np.c_[xy, z], size, rng.random(n) < 0.95)


def _words_to_objects(phrase: str, objs: SceneObjects) -> list[int]:
    """Independent reading of a target phrase: which objects it names."""
    cls, color = _read_phrase(phrase)
    return [
        i
        for i in range(len(objs.cls))
        if objs.cls[i] == cls and (color is None or objs.color[i] == color)
    ]


def _read_phrase(phrase: str) -> tuple[str, str | None]:
    cls = [
        c
        for c in VOCAB.classes
        if any(phrase == w or phrase.endswith(" " + w) for w in VOCAB.class_words(c, "val"))
    ]
    assert len(cls) == 1, (phrase, cls)
    rest = phrase
    for w in sorted(VOCAB.class_words(cls[0], "val"), key=len, reverse=True):
        if rest == w or rest.endswith(" " + w):
            rest = rest[: len(rest) - len(w)].strip()
            break
    color = None
    if rest:
        color = [k for k in VOCAB.colors if rest in VOCAB.color_words(k, "val")]
        assert len(color) == 1, (phrase, rest)
        color = color[0]
    return cls[0], color


def _rank_key(crit, c, size):
    dist = np.linalg.norm(c, axis=1)
    return {
        "nearest": dist,
        "farthest": -dist,
        "leftmost": -c[:, 1],
        "rightmost": c[:, 1],
        "topmost": -c[:, 2],
        "bottommost": c[:, 2],
        "center": np.linalg.norm(c - c.mean(0), axis=1),
        "largest": -np.prod(size, 1),
        "smallest": np.prod(size, 1),
    }[crit]


def _relation_true(rel, t, r):
    return {
        "left_of": t[1] > r[1],
        "right_of": t[1] < r[1],
        "above": t[2] > r[2],
        "below": t[2] < r[2],
        "on_top_of": t[2] > r[2],
        "in_front_of": np.linalg.norm(t) < np.linalg.norm(r),
        "behind": np.linalg.norm(t) > np.linalg.norm(r),
        "near": True,
    }[rel]


@pytest.mark.parametrize("split", ["train", "val"])
def test_every_generated_query_is_true_for_its_target(split):
    rng = np.random.default_rng(0)
    seen = dict.fromkeys(KINDS, 0)
    for _ in range(150):
        objs = random_scene(rng)
        for kind in (*KINDS, None):
            q = sample_query(objs, VOCAB, split, rng, kind=kind)
            if q is None:
                continue
            seen[q.kind] += 1
            p = parse_query(q.text)
            assert (p.target_phrase, p.qualifier_index) == (q.target_phrase, q.qualifier_index)
            named = [i for i in _words_to_objects(q.target_phrase, objs) if objs.visible[i]]
            if q.kind == "absent":
                assert _words_to_objects(q.target_phrase, objs) == []  # nothing, even hidden
                assert q.primary is None and q.positives == ()
                continue
            assert sorted(q.positives) == named and q.primary in named
            c = objs.center_m
            if q.kind == "qualifier":
                assert len(named) >= 2  # multi-instance only (default)
                key = _rank_key(p.criterion, c[named], objs.size_m[named])
                rank = list(np.argsort(key, kind="stable")).index(named.index(q.primary)) + 1
                assert rank == (p.ordinal or 1), (q.text, rank)
            if q.kind == "relation":
                assert p.relation == q.relation and q.reference is not None
                ref_named = [
                    i for i in _words_to_objects(p.reference_phrase, objs) if objs.visible[i]
                ]
                assert ref_named == [q.reference]
                assert _relation_true(q.relation, c[q.primary], c[q.reference]), q.text
            if q.kind in ("class", "color_class") and kind is not None:
                assert len(named) == 1  # evaluation queries are unambiguous
    assert all(v > 10 for v in seen.values()), seen


def test_training_queries_never_use_held_out_words_combos_or_phrasings():
    rng = np.random.default_rng(1)
    held = set(VOCAB.held_out_words())
    val_only = {
        p.split("{obj}")[-1].strip() or p for ps in VAL_QUALIFIER_PHRASES.values() for p in ps
    } | {p for ps in VAL_RELATION_PHRASES.values() for p in ps if p != "in front of"}
    for _ in range(150):
        objs = random_scene(rng)
        q = sample_query(objs, VOCAB, "train", rng)
        if q is None:
            continue
        words = f" {q.text} "
        assert not any(f" {w} " in words for w in held), q.text
        assert not any(f" {p} " in words for p in val_only), q.text
        cls, color = _read_phrase(q.target_phrase)
        if color is not None:
            assert (color, cls) not in HELD_OUT_COMBOS, q.text


def test_val_split_contains_the_held_out_material():
    rng = np.random.default_rng(2)
    texts = []
    for _ in range(150):
        q = sample_query(random_scene(rng), VOCAB, "val", rng)
        if q is not None:
            texts.append(f" {q.text} ")
    assert any(" cup " in t or " crimson " in t for t in texts)
    assert any(any(f" {w} " in t for w in VOCAB.held_out_words()) for t in texts)
    assert any(" on the left side of " in t or " beside " in t or " atop " in t for t in texts)


def test_bad_kind_is_a_clear_error():
    with pytest.raises(ValueError, match="kind"):
        sample_query(
            random_scene(np.random.default_rng(0)),
            VOCAB,
            "train",
            np.random.default_rng(0),
            kind="nonsense",
        )


def _vocab_file(tmp_path, orange: str) -> str:
    path = tmp_path / "objects.yaml"
    path.write_text(
        "colors:\n"
        "  red: {rgb: [0.8, 0.1, 0.1], synonyms: [crimson, scarlet]}\n"
        f"  orange: {{rgb: [0.9, 0.5, 0.1], {orange}}}\n"
        "classes:\n"
        "  mug: {synonyms: [cup, teacup]}\n"
    )
    return str(path)


def test_held_out_words_default_to_the_first_synonym_or_follow_held_out(tmp_path):
    vocab = load_vocabulary(_vocab_file(tmp_path, "synonyms: [tangerine, apricot], held_out: []"))
    assert vocab.held_out_words() == ("crimson", "cup")
    # a word held out nowhere is a training word; the first-synonym rule still applies elsewhere
    assert vocab.color_words("orange", "train") == ("orange", "tangerine", "apricot")
    assert vocab.color_words("red", "train") == ("red", "scarlet")
    vocab = load_vocabulary(
        _vocab_file(tmp_path, "synonyms: [tangerine, apricot], held_out: [apricot]")
    )
    assert vocab.held_out_words() == ("apricot", "crimson", "cup")
    assert vocab.color_words("orange", "train") == ("orange", "tangerine")
    assert vocab.color_words("orange", "val") == ("orange", "tangerine", "apricot")


def test_held_out_words_must_be_synonyms(tmp_path):
    with pytest.raises(ValueError, match="amber"):
        load_vocabulary(_vocab_file(tmp_path, "synonyms: [tangerine], held_out: [amber]"))


def test_shipped_vocabulary_holds_out_no_orange_or_green_word():
    # amber and lime were removed as ambiguous (scenes/objects.yaml); the rest hold out one word
    held = set(VOCAB.held_out_words())
    assert not held & {"amber", "lime", "tangerine", "emerald", "olive"}
    assert {"crimson", "navy", "golden", "violet", "ivory", "dark"} <= held


def test_objects_no_trained_word_names_are_never_named():
    """A shifted world's distractors (a stapler, a phone) stand in the scene; no query of any
    kind names them, and the ones that name a trained object still come."""
    rng = np.random.default_rng(5)
    cls = ("stapler", "mug", "phone", "mug", "bowl", "stapler")
    col = ("red", "red", "black", "blue", "white", "green")
    xy = rng.uniform(-0.3, 0.3, (len(cls), 2))
    objs = SceneObjects(cls, col, np.c_[xy, np.full(len(cls), 0.05)], np.full((len(cls), 3), 0.06),
                        np.ones(len(cls), bool))  # fmt: skip
    named = 0
    for seed in range(200):
        for kind in (None, *KINDS):
            q = sample_query(objs, VOCAB, "train", np.random.default_rng(seed), kind=kind)
            if q is None:
                continue
            assert "stapler" not in q.text and "phone" not in q.text
            assert not {cls[i] for i in q.positives} & {"stapler", "phone"}
            named += bool(q.positives)
    assert named > 300
