"""Grasps in clutter: stacked objects are gripped at their own height, a loaded box is refused
before anything moves, and neighbours below the fingertips do not block."""

from __future__ import annotations

import numpy as np
import pytest

from manipulation.clearance import finger_clearance_m, overhead_obstacle
from manipulation.grasp import GraspError, top_down_tcp
from manipulation.kinematics import HOME_Q_RAD
from manipulation.pick import plan_grasp
from sim.ground_truth import obstacle_outlines
from sim.scene import ObjectSpec
from sim.scene_yaml import load_scene
from sim.world import World

BOX = ObjectSpec("box_0", "box", "green", (0.70, -0.10), 0.0)
CUBE_ON_BOX = ObjectSpec("cube_0", "cube", "blue", (0.70, -0.10), 0.0, 0.8, on="box_0")


def states(*objs):
    with World(load_scene(None).with_objects(objs)) as w:
        return {s.name: s for s in w.object_states()}


def test_a_stacked_cube_is_gripped_on_the_box_not_through_it():
    st = states(BOX, CUBE_ON_BOX)
    cube = st["cube_0"]
    plan = plan_grasp(cube.center_world, HOME_Q_RAD, extent_m=tuple(cube.size_m),
                      obstacles_xy_m=obstacle_outlines(st.values(), "cube_0"))  # fmt: skip
    z = plan.T_base_grasp[2, 3]
    assert st["box_0"].aabb_max_world[2] + 0.004 < z < cube.aabb_max_world[2]
    assert plan.object_height_m == pytest.approx(cube.size_m[2], abs=1e-3)


def test_a_loaded_box_is_refused_as_blocked():
    st = states(BOX, CUBE_ON_BOX)
    box = st["box_0"]
    with pytest.raises(GraspError, match="blocked") as e:
        plan_grasp(box.center_world, HOME_Q_RAD, extent_m=tuple(box.size_m),
                   obstacles_xy_m=obstacle_outlines(st.values(), "box_0"))  # fmt: skip
    assert e.value.reason == "blocked"
    # the same box alone is planned
    alone = states(BOX)["box_0"]
    plan_grasp(alone.center_world, HOME_Q_RAD, extent_m=tuple(alone.size_m),
               obstacles_xy_m=obstacle_outlines([], "box_0"))  # fmt: skip


def test_low_obstacles_are_passed_over_and_tall_ones_block():
    T = top_down_tcp(np.array([0.6, 0.0, 0.05]), 0.0)  # closing along base x
    beside = np.array([[0.6 + 0.0, 0.045, 0.0]])  # at a finger (opening 0.06)
    finger_x = 0.6 + 0.03 + 0.006
    pts_low = np.array([[finger_x, 0.0, 0.02]])  # a plate rim under the fingertips
    pts_tall = np.array([[finger_x, 0.0, 0.12]])
    assert finger_clearance_m(T, 0.06, pts_low) == np.inf
    assert finger_clearance_m(T, 0.06, pts_tall) < 0.002
    assert finger_clearance_m(T, 0.06, pts_tall[:, :2]) < 0.002  # (M, 2): every point counts
    assert not overhead_obstacle(T, beside + [0, 0, 0.05])
    assert overhead_obstacle(T, np.array([[0.6, 0.01, 0.2]]))  # over the object, above the palm
    assert not overhead_obstacle(T, np.array([[0.6, 0.01, 0.2]])[:, :2])
