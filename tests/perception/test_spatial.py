"""Spatial parser (every vocabulary phrase, every relation synonym, paraphrases, errors) and
object-aware selection (each criterion and relation on hand-built candidate sets)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from perception.spatial.parser import (
    AbsurdQueryError,
    EmptyQueryError,
    QueryTooLongError,
    parse_query,
)
from perception.spatial.selection import (
    Candidates,
    SelectionError,
    SpatialConvention,
    select,
    select_by_criterion,
    select_by_relation,
)
from perception.spatial.vocabulary import (
    CRITERIA,
    QUALIFIER_INDEX,
    QUALIFIERS,
    RELATION_SYNONYMS,
    RELATIONS,
)

EXPECTED_INDEX = {
    "nearest": 1,
    "farthest": 2,
    "leftmost": 3,
    "rightmost": 4,
    "topmost": 5,
    "bottommost": 6,
    "center": 7,
    "mid_depth": 7,
    "largest": 1,
    "smallest": 2,
}


def test_vocabulary_sizes_match_the_paper():
    assert len(QUALIFIERS) == 48
    assert {c for c, _ in QUALIFIERS.values()} == set(CRITERIA)
    assert QUALIFIER_INDEX == EXPECTED_INDEX and max(QUALIFIER_INDEX.values()) == 7
    assert len(RELATIONS) == 8 and set(RELATION_SYNONYMS) == set(RELATIONS)


@pytest.mark.parametrize("phrase", sorted(QUALIFIERS))
def test_every_qualifier_phrase_parses(phrase):
    criterion, ordinal = QUALIFIERS[phrase]
    for text in (f"the {phrase} mug", f"{phrase} red mug"):
        q = parse_query(text)
        assert q.qualifier == phrase, text
        assert q.criterion == criterion and q.ordinal == ordinal
        assert q.qualifier_index == EXPECTED_INDEX[criterion]
        assert q.target_phrase in ("mug", "red mug") and q.relation is None


def _natural(syn: str) -> str:
    """Put the articles back: 'to left of' -> 'to the left of', 'in back of' -> 'in the back of'."""
    for side in ("left", "right", "back"):
        syn = syn.replace(f"to {side}", f"to the {side}").replace(f"on {side}", f"on the {side}")
        syn = syn.replace(f"in {side}", f"in the {side}")
    return syn


@pytest.mark.parametrize(
    "relation,synonym", [(r, s) for r, syns in RELATION_SYNONYMS.items() for s in syns]
)
def test_every_relation_synonym_parses(relation, synonym):
    for text in (f"the red mug {_natural(synonym)} the bowl", f"red mug {synonym} bowl"):
        q = parse_query(text)
        assert (q.relation, q.target_phrase, q.reference_phrase) == (relation, "red mug", "bowl"), (
            text
        )
        assert q.qualifier is None


PARAPHRASES = [
    # text, target, qualifier, criterion, ordinal, relation, reference, reference qualifier
    ("the second cup from the right", "cup", "second from right", "rightmost", 2, None, None, None),
    ("The cup second from the left.", "cup", "second from left", "leftmost", 2, None, None, None),
    ("the bottle behind the bowl", "bottle", None, None, None, "behind", "bowl", None),
    ("the red mug left of the bowl", "red mug", None, None, None, "left_of", "bowl", None),
    (
        "red mug to the right of the large box",
        "red mug",
        None,
        None,
        None,
        "right_of",
        "large box",
        None,
    ),
    ("the mug on the left", "mug", "left", "leftmost", 1, None, None, None),
    ("the bowl in the middle", "bowl", "middle", "center", None, None, None, None),
    ("the can on top of the box", "can", None, None, None, "on_top_of", "box", None),
    ("the cup on the plate", "cup", None, None, None, "on_top_of", "plate", None),
    ("mug next to the largest bowl", "mug", None, None, None, "near", "bowl", "largest"),
    ("the nearest blue cube", "blue cube", "nearest", "nearest", 1, None, None, None),
    ("a second-nearest mug", "mug", "second nearest", "nearest", 2, None, None, None),
    ("the mid-depth bottle", "bottle", "mid-depth", "mid_depth", None, None, None, None),
    ("the mug close to the plate", "mug", None, None, None, "near", "plate", None),
    (
        "the leftmost mug in front of the bowl",
        "mug",
        "leftmost",
        "leftmost",
        1,
        "in_front_of",
        "bowl",
        None,
    ),
]


@pytest.mark.parametrize("row", PARAPHRASES, ids=[r[0] for r in PARAPHRASES])
def test_paraphrases(row):
    text, target, qual, crit, ordinal, rel, ref, ref_qual = row
    q = parse_query(text)
    assert (q.target_phrase, q.qualifier, q.criterion, q.ordinal) == (target, qual, crit, ordinal)
    assert (q.relation, q.reference_phrase, q.reference_qualifier) == (rel, ref, ref_qual)


@pytest.mark.parametrize(
    "text,error",
    [
        ("", EmptyQueryError),
        ("   \n", EmptyQueryError),
        (None, AbsurdQueryError),
        (42, AbsurdQueryError),
        (["mug"], AbsurdQueryError),
        ("the", AbsurdQueryError),
        ("!!! ???", AbsurdQueryError),
        ("123", AbsurdQueryError),
        ("nearest", AbsurdQueryError),
        ("the second from the left", AbsurdQueryError),
        ("top left mug", AbsurdQueryError),
        ("mug left of the nearest", AbsurdQueryError),
        ("mug " * 30, QueryTooLongError),
        ("m" * 201, QueryTooLongError),
    ],
)
def test_bad_queries_raise_typed_errors(text, error):
    with pytest.raises(error):
        parse_query(text)
    assert issubclass(error, ValueError)


# ---------------------------------------------------------------- selection (robot frame)
A, B, C = [0.5, 0.3, 0.05], [0.7, 0.0, 0.05], [0.4, -0.2, 0.05]  # |.|: 0.585, 0.702, 0.450
ABC = Candidates(np.array([A, B, C]), sizes=np.array([100.0, 400.0, 250.0]))


@pytest.mark.parametrize(
    "criterion,ordinal,index",
    [
        ("nearest", 1, 2),
        ("nearest", 2, 0),
        ("farthest", 1, 1),
        ("farthest", 2, 0),
        ("leftmost", 1, 0),
        ("leftmost", 2, 1),
        ("rightmost", 1, 2),
        ("rightmost", 2, 1),
        ("center", None, 1),
        ("mid_depth", None, 0),
        ("largest", 1, 1),
        ("largest", 2, 2),
        ("smallest", 1, 0),
    ],
)
def test_selection_by_criterion_robot_frame(criterion, ordinal, index):
    sel = select_by_criterion(ABC, criterion, ordinal)
    assert sel.index == index and not sel.ambiguous


def test_vertical_criteria_use_z_and_values_are_reported():
    c = Candidates(np.array([[0.5, 0, 0.05], [0.5, 0.2, 0.30], [0.5, -0.2, 0.15]]))
    assert select_by_criterion(c, "topmost").index == 1
    assert select_by_criterion(c, "bottommost").index == 0
    sel = select_by_criterion(c, "topmost", 2)
    assert sel.index == 2 and sel.value == pytest.approx(0.15)
    assert select_by_criterion(ABC, "nearest").value == pytest.approx(np.linalg.norm(C))


def test_sizes_from_extents_and_missing_sizes():
    c = ABC._replace(sizes=None, extents_m=np.array([[0.1, 0.1, 0.1], [0.05] * 3, [0.2, 0.1, 0.1]]))
    assert select_by_criterion(c, "largest").index == 2
    with pytest.raises(SelectionError, match="size"):
        select_by_criterion(Candidates(ABC.centroids_m), "smallest")


def test_ties_are_flagged_ambiguous_and_impossible_ordinals_give_none():
    close = Candidates(np.array([[0.5, 0.200, 0.05], [0.6, 0.195, 0.05], [0.5, -0.3, 0.05]]))
    assert select_by_criterion(close, "leftmost").ambiguous
    assert not select_by_criterion(close, "rightmost").ambiguous
    assert select_by_criterion(Candidates(np.array([A, B])), "mid_depth").ambiguous
    one = Candidates(np.array([A]))
    sel = select_by_criterion(one, "leftmost", 2)
    assert sel.index is None and "only 1" in sel.reason
    assert select_by_criterion(Candidates(np.zeros((0, 3))), "nearest").index is None
    with pytest.raises(SelectionError, match="criterion"):
        select_by_criterion(ABC, "prettiest")
    with pytest.raises(SelectionError, match="centroids_m"):
        select_by_criterion(Candidates(np.zeros((3, 2))), "nearest")


def test_camera_convention_is_view_dependent():
    # camera at x = 1.2 m looking back along -x (OpenCV: z_cam = -x_w, x_cam = y_w, y_cam = -z_w)
    T_cam_world = np.eye(4)
    T_cam_world[:3, :3] = [[0, 1, 0], [0, 0, -1], [-1, 0, 0]]
    T_cam_world[:3, 3] = [0, 0, 1.2]
    cam = SpatialConvention(frame="camera")
    q_left, q_near = parse_query("the leftmost mug"), parse_query("the nearest mug")
    assert select(q_left, ABC).index == 0  # robot: max y
    assert select(q_left, ABC, convention=cam, T_cam_world=T_cam_world).index == 2  # min x_cam
    assert select(q_near, ABC, convention=cam, T_cam_world=T_cam_world).index == 1  # B nearest
    with pytest.raises(ValueError, match="frame"):
        SpatialConvention(frame="image")


# ---------------------------------------------------------------- relations
MUGS = Candidates(np.array([[0.5, 0.25, 0.05], [0.5, -0.25, 0.05]]))
BOWL = Candidates(np.array([[0.5, 0.0, 0.05]]))


@pytest.mark.parametrize(
    "relation,targets,index",
    [
        ("left_of", MUGS, 0),
        ("right_of", MUGS, 1),
        ("in_front_of", Candidates(np.array([[0.8, 0, 0.05], [0.3, 0, 0.05]])), 1),
        ("behind", Candidates(np.array([[0.8, 0, 0.05], [0.3, 0, 0.05]])), 0),
        ("above", Candidates(np.array([[0.5, 0.1, 0.01], [0.5, 0.1, 0.30]])), 1),
        ("below", Candidates(np.array([[0.5, 0.1, 0.01], [0.5, 0.1, 0.30]])), 0),
        ("near", Candidates(np.array([[0.5, 0.4, 0.05], [0.6, 0.05, 0.05]])), 1),
    ],
)
def test_relations_robot_frame(relation, targets, index):
    sel = select_by_relation(targets, BOWL, relation)
    assert sel.index == index and sel.reference_index == 0 and not sel.ambiguous


def test_on_top_of_needs_height_and_overlap():
    box = Candidates(np.array([[0.5, 0.0, 0.05]]), extents_m=np.array([[0.1, 0.1, 0.1]]))
    mugs = Candidates(
        np.array([[0.5, 0.3, 0.13], [0.52, 0.01, 0.13], [0.5, 0.0, 0.05]]),
        extents_m=np.array([[0.08, 0.08, 0.06]] * 3),
    )
    assert select_by_relation(mugs, box, "on_top_of").index == 1
    no_ext = select_by_relation(
        mugs._replace(extents_m=None), box._replace(extents_m=None), "on_top_of"
    )
    assert no_ext.index == 1
    beside = Candidates(mugs.centroids_m[[0, 2]])
    assert select_by_relation(beside, box, "on_top_of").index is None


def test_relation_reference_choice_and_ambiguity():
    refs = Candidates(np.array([[0.5, 0.0, 0.05], [0.5, 0.6, 0.05]]), scores=np.array([0.2, 0.9]))
    targets = Candidates(np.array([[0.5, 0.3, 0.05], [0.5, 0.9, 0.05]]))
    assert select_by_relation(targets, refs, "left_of").index == 1  # w.r.t. reference 1
    sel = select_by_relation(targets, refs._replace(scores=None), "left_of")
    assert sel.index == 0 and sel.reference_index == 0  # closest satisfying pair overall
    twin = Candidates(np.array([[0.5, 0.2, 0.05], [0.5, -0.2, 0.05]]))
    assert select_by_relation(twin, BOWL, "near").ambiguous
    with pytest.raises(SelectionError, match="relation"):
        select_by_relation(twin, BOWL, "inside")


def test_select_applies_reference_qualifier():
    bowls = Candidates(np.array([[0.5, 0.0, 0.05], [0.5, 0.6, 0.05]]), sizes=np.array([50, 500]))
    mugs = Candidates(np.array([[0.5, 0.3, 0.05], [0.5, 0.9, 0.05]]))
    q = parse_query("the mug left of the largest bowl")
    sel = select(q, mugs, bowls)
    assert sel.index == 1
    with pytest.raises(SelectionError, match="reference"):
        select(parse_query("mug left of bowl"), mugs)
    plain = select(parse_query("the mug"), mugs)
    assert plain.ambiguous and plain.index == 0
    assert select(parse_query("the mug"), mugs._replace(scores=np.array([0.1, 0.8]))).index == 1


@settings(max_examples=60, deadline=None)
@given(
    pts=st.lists(
        st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False) for _ in range(3)]),
        min_size=2,
        max_size=7,
        unique=True,
    ),
    criterion=st.sampled_from(["nearest", "farthest", "leftmost", "rightmost", "topmost"]),
    seed=st.integers(0, 2**16),
)
def test_selection_picks_the_same_object_whatever_the_candidate_order(pts, criterion, seed):
    c = np.array(pts)
    key = {
        "nearest": np.linalg.norm(c, axis=1),
        "farthest": np.linalg.norm(c, axis=1),
        "leftmost": c[:, 1],
        "rightmost": c[:, 1],
        "topmost": c[:, 2],
    }[criterion]
    if np.min(np.diff(np.sort(key))) < 1e-9:
        return  # exact ties have no order-independent answer (they are flagged ambiguous)
    perm = np.random.default_rng(seed).permutation(len(c))
    a = select_by_criterion(Candidates(c), criterion)
    b = select_by_criterion(Candidates(c[perm]), criterion)
    assert perm[b.index] == a.index and a.value == b.value


def test_the_reference_itself_read_by_the_target_phrase_is_never_its_target():
    # a 5 cm block is the reference; the target phrase ("sphere") also half-detected it, 3 mm
    # off: that candidate is the block itself, so the real sphere 10 cm away is "near" it
    block = Candidates(np.array([[0.54, 0.02, 0.026]]), extents_m=np.array([[0.05, 0.05, 0.05]]))
    spheres = Candidates(
        np.array([[0.542, 0.018, 0.026], [0.51, 0.12, 0.033]]),
        extents_m=np.array([[0.05, 0.05, 0.05], [0.065, 0.065, 0.065]]),
    )
    assert select_by_relation(spheres, block, "near").index == 1
    # without extents only an exact repeat (< 1 mm) is the same object
    bare = select_by_relation(
        spheres._replace(extents_m=None), block._replace(extents_m=None), "near"
    )
    assert bare.index == 0
    # two distinct objects standing side by side are still paired
    cube = Candidates(np.array([[0.60, 0.02, 0.026]]), extents_m=np.array([[0.05, 0.05, 0.05]]))
    assert select_by_relation(cube, block, "near").index == 0
