"""Benchmark commands (sim/episodes/commands.py): hand-written, one right answer each."""

from __future__ import annotations

import numpy as np
import pytest

from perception.training.vocab import (
    TRAIN_QUALIFIER_PHRASES,
    TRAIN_RELATION_PHRASES,
    TRAIN_SECOND_PHRASES,
)
from sim.episodes.commands import FRAMES, QUALIFIERS, RELATIONS, TYPES, draw_command
from sim.episodes.grounding import ground, understand_command, visible_objects
from sim.objects import load_vocabulary
from sim.scene import ObjectSpec
from sim.scene_yaml import load_scene
from sim.world import World

OBJECTS = (
    ObjectSpec("mug_0", "mug", "red", (0.55, 0.25)),
    ObjectSpec("mug_1", "mug", "blue", (0.60, -0.05)),
    ObjectSpec("mug_2", "mug", "red", (0.80, -0.25)),
    ObjectSpec("bowl_0", "bowl", "white", (0.72, 0.08)),
    ObjectSpec("cube_0", "cube", "green", (0.48, -0.28)),
    ObjectSpec("plate_0", "plate", "yellow", (0.80, 0.30)),
)


def test_no_phrasing_is_a_training_phrase():
    train = {p for ps in TRAIN_QUALIFIER_PHRASES.values() for p in ps}
    train |= {p for ps in TRAIN_SECOND_PHRASES.values() for p in ps}
    ours = {t.replace("{o}", "").strip() for ts in QUALIFIERS.values() for t in ts}
    # a bare superlative is the one way to say it: the only words the two share
    assert ours & train <= {"biggest", "smallest", "largest"}
    # the training data has no verb frames at all: its queries are bare object phrases
    assert all("{p}" in f and f.strip() != "{p}" for f in FRAMES)
    rel_train = {p for ps in TRAIN_RELATION_PHRASES.values() for p in ps}
    whole = {t.format(o="X", r="Y", r2="Z") for ts in RELATIONS.values() for t in ts}
    assert not whole & {f"X {p} the Y" for p in rel_train} - {
        "X in front of the Y",
        "X behind the Y",
        "X left of the Y",
        "X right of the Y",
        "X to the left of the Y",
        "X to the right of the Y",
    }  # fmt: skip  (a relation has only so many words; these name it the only way English can)


@pytest.fixture(scope="module")
def scene():
    with World(load_scene(None).with_objects(OBJECTS)) as w:
        sc = w.capture_with_masks(w.fixed_camera_names)
        return w.object_states(), visible_objects(sc.masks, sc.id_to_name)


@pytest.mark.parametrize("ctype", TYPES)
def test_each_type_has_one_right_answer_the_ground_truth_agrees_with(ctype, scene):
    states, vis = scene
    vocab = load_vocabulary()
    seen = set()
    for k in range(12):
        cmd = draw_command(ctype, states, vis, vocab, np.random.default_rng(k))
        assert cmd is not None and cmd.ctype == ctype
        p = understand_command(cmd.text)
        g = ground(p, states, vis)
        seen.add(cmd.text)
        if ctype == "absent":
            assert cmd.expect is None and g.status == "not_found"
            continue
        assert g.status == "found" and g.name == cmd.expect
        if ctype == "plain":
            assert p.target.colour is None and cmd.expect in ("bowl_0", "cube_0", "plate_0")
        if ctype == "colour":
            assert p.target.colour is not None and cmd.expect == "mug_1"  # the one blue mug
        if ctype == "qualifier":
            assert p.target.rank is not None
        if ctype == "relation":
            assert p.relation is not None
    assert len(seen) >= 3 or ctype == "colour"  # varied wording


def test_an_unknown_type_is_refused(scene):
    with pytest.raises(ValueError, match="unknown command type"):
        draw_command("poetic", *scene, load_vocabulary(), np.random.default_rng(0))


def test_a_command_for_a_loaded_box_expects_the_blocked_refusal(fast_config):
    from sim.episodes.generate import carries_load
    from sim.episodes.perception_modes import OracleMode
    from sim.episodes.run import run_episode
    from sim.episodes.spec import EpisodeSpec

    vocab = load_vocabulary()
    objs = (
        ObjectSpec("box_0", "box", "green", (0.70, -0.10)),
        ObjectSpec("cube_0", "cube", "blue", (0.70, -0.10), 0.0, 0.8, on="box_0"),
        ObjectSpec("plate_0", "plate", "white", (0.55, 0.20)),
        ObjectSpec("ball_0", "ball", "red", (0.55, 0.20), 0.0, 0.9, on="plate_0"),
    )
    assert carries_load("box_0", objs, vocab)
    assert not carries_load("plate_0", objs, vocab)  # gripped by the rim
    assert not carries_load("cube_0", objs, vocab)
    spec = EpisodeSpec("loaded", "hand me the box", None, objects=objs, expect_failure="blocked")
    rec = run_episode(spec, OracleMode(), fast_config)
    assert rec["success"] and rec["failure"] == "blocked"
    assert rec["motion"]["trace_samples"] == 0 and rec["motion"]["gripper_closures"] == 0
    on_top = EpisodeSpec("on-top", "hand me the cube on the box", "cube_0", objects=objs)
    assert run_episode(on_top, OracleMode(), fast_config)["success"]
