"""Objects resting on or in others (``on``): placement, settling, stability, refusals."""

from __future__ import annotations

import numpy as np
import pytest

from sim.scene import ObjectSpec, SceneError
from sim.scene_yaml import load_scene
from sim.world import World

STACK = (
    ObjectSpec("plate_0", "plate", "white", (0.60, 0.15)),
    ObjectSpec("ball_0", "ball", "red", (0.62, 0.15), 0.0, 0.9, on="plate_0"),
    ObjectSpec("box_0", "box", "green", (0.70, -0.10), 30.0),
    ObjectSpec("cube_0", "cube", "blue", (0.70, -0.10), 10.0, 0.8, on="box_0"),
    ObjectSpec("bowl_0", "bowl", "yellow", (0.50, -0.20)),
    ObjectSpec("ball_1", "ball", "green", (0.50, -0.20), 0.0, 0.9, on="bowl_0"),
    ObjectSpec("can_0", "can", "blue", (0.77, 0.15)),  # touching the plate's footprint circle
)


def test_stacked_objects_settle_on_their_support_and_stay_still():
    with World(load_scene(None).with_objects(STACK)) as w:
        st = {s.name: s for s in w.object_states()}
        # the ball rests on the plate's floor (7 mm), the cube on the box's top (60 mm)
        assert st["ball_0"].aabb_min_world[2] == pytest.approx(0.007, abs=0.002)
        assert st["cube_0"].aabb_min_world[2] == pytest.approx(0.060, abs=0.002)
        assert st["ball_1"].aabb_min_world[2] == pytest.approx(0.008, abs=0.002)
        before = {n: s.center_world.copy() for n, s in st.items()}
        w.step(int(round(1.0 / w.model.opt.timestep)))
        drift = {n: float(np.linalg.norm(w.object_state(n).center_world - p))
                 for n, p in before.items()}  # fmt: skip
        assert max(drift.values()) < 0.001, drift
        assert not w.warnings()


@pytest.mark.parametrize(
    ("obj", "match"),
    [
        (
            ObjectSpec("b", "ball", "red", (0.6, 0.15), on="nothing"),
            r"objects\[1\]\.on.*not another",
        ),
        (ObjectSpec("b", "ball", "red", (0.6, 0.15), on="mug_0"), r"rest only on"),
        (
            ObjectSpec("b", "ball", "red", (0.66, 0.15), on="plate_0"),
            r"objects\[1\]\.xy.*does not fit",
        ),
    ],
)
def test_bad_stacks_are_refused_with_the_field(obj, match):
    support = ObjectSpec("plate_0", "plate", "white", (0.60, 0.15))
    mug = ObjectSpec("mug_0", "mug", "red", (0.60, -0.15))
    objs = (support, obj, mug) if "mug" not in match else (mug, obj, support)
    if "rest only" in match:
        objs = (mug, ObjectSpec("b", "ball", "red", (0.6, -0.15), on="mug_0"))
    with pytest.raises(SceneError, match=match):
        load_scene(None).with_objects(objs)


def test_touching_is_allowed_and_overlap_refused():
    cfg = load_scene(None)
    a = ObjectSpec("a", "can", "red", (0.60, 0.0))
    two_radii = 2 * 0.033  # cans of radius 33 mm
    cfg.with_objects((a, ObjectSpec("b", "can", "red", (0.60 + two_radii, 0.0))))  # touching
    with pytest.raises(SceneError, match="overlaps"):
        cfg.with_objects((a, ObjectSpec("b", "can", "red", (0.60 + two_radii - 0.004, 0.0))))


def test_the_cluttered_scene_file_loads_settles_and_holds_still():
    from importlib import resources

    path = str(resources.files("scenes") / "tabletop_cluttered.yaml")
    cfg = load_scene(path)  # `on:` is read as a key even though YAML 1.1 calls it true
    assert {o.name: o.on for o in cfg.objects if o.on} == {
        "apple_0": "plate_0", "cube_0": "box_0", "ball_0": "bowl_0"}  # fmt: skip
    assert cfg.sensor is not None and cfg.sensor.calibration.rot_deg == 0.3
    with World(cfg) as w:
        before = {s.name: s.center_world.copy() for s in w.object_states()}
        w.step(int(round(1.0 / w.model.opt.timestep)))
        drift = max(float(np.linalg.norm(w.object_state(n).center_world - p))
                    for n, p in before.items())  # fmt: skip
        assert drift < 0.001
