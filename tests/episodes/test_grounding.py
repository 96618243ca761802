"""Ground-truth grounding (the oracle and the expected object of ad-hoc commands)."""

import numpy as np
import pytest

from perception.language.parse import NotUnderstood
from sim.episodes.grounding import chosen_object, ground, understand_command
from sim.world import ObjectState


def _state(name, cls, color, xy, half=0.03, h=0.06):
    c = np.array([xy[0], xy[1], h / 2])
    e = np.array([half, half, h / 2])
    T = np.eye(4)
    T[:2, 3] = xy
    return ObjectState(
        name,
        cls,
        color,
        0,
        T[:3, 3].copy(),
        np.array([1.0, 0, 0, 0]),
        T,
        c,
        c - e,
        c + e,
        2 * e,
        h / 2,
    )


STATES = (
    _state("mug_a", "mug", "red", (0.6, 0.2)),
    _state("mug_b", "mug", "red", (0.6, -0.2)),
    _state("bowl_0", "bowl", "white", (0.75, 0.0), half=0.06),
)
VISIBLE = {s.name for s in STATES}


@pytest.mark.parametrize(
    "phrase, cls, color",
    [
        ("red mug", "mug", "red"),
        ("crimson coffee cup", "mug", "red"),
        ("sky blue dice", "cube", "blue"),
        ("leftmost object", None, None),
    ],
)
def test_the_ground_truth_reads_every_synonym(phrase, cls, color):
    t = understand_command(phrase).target
    assert (t.head, t.colour) == (cls, color)


def test_the_ground_truth_refuses_words_outside_the_vocabulary():
    with pytest.raises(NotUnderstood) as e:
        understand_command("trombone")
    assert e.value.code == "unknown_words" and e.value.words == ("trombone",)


@pytest.mark.parametrize(
    "query, status, name",
    [
        ("red mug on the left", "found", "mug_a"),
        ("rightmost mug", "found", "mug_b"),
        ("red mug", "ambiguous", None),
        ("bowl", "found", "bowl_0"),
        ("mug right of the bowl", "found", "mug_b"),
        ("green mug", "not_found", None),
        ("leftmost object", "found", "mug_a"),
    ],
)
def test_ground(query, status, name):
    g = ground(understand_command(query), STATES, VISIBLE)
    assert (g.status, g.name) == (status, name), g.reason


def test_hidden_objects_do_not_count():
    g = ground(understand_command("bowl"), STATES, VISIBLE - {"bowl_0"})
    assert g.status == "not_found"


def test_chosen_object_by_grown_box():
    assert chosen_object([0.6, 0.2, 0.03], STATES) == "mug_a"
    assert chosen_object([0.6, 0.2 + 0.03 + 0.015, 0.03], STATES) == "mug_a"  # inside the margin
    assert chosen_object([0.6, 0.0, 0.03], STATES) is None
    assert chosen_object(None, STATES) is None
