"""Grasps in clutter: stacked objects are gripped at their own height, a loaded box is refused
before anything moves, and neighbours below the fingertips do not block."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from manipulation.clearance import finger_clearance_m, overhead_obstacle
from manipulation.grasp import GraspError, top_down_tcp
from manipulation.kinematics import HOME_Q_RAD
from manipulation.pick import plan_grasp
from manipulation.pick_config import PickConfig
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


def test_the_fingers_open_as_wide_as_the_neighbours_allow():
    # with open_wide (off by default), a perceived width of 30 mm (a mask that missed half
    # the cube) opens to the stroke on a free table and to what a neighbour leaves beside it
    c = np.array([0.65, 0.0, 0.03])
    cfg = PickConfig(open_wide=True)
    free = plan_grasp(c, HOME_Q_RAD, extent_m=(0.06, 0.03, 0.06),
                      principal_axis_xy=np.array([1.0, 0.0]), config=cfg)  # fmt: skip
    assert free.opening_m == pytest.approx(cfg.gripper.stroke_m)
    assert free.slack_m == pytest.approx(cfg.gripper.stroke_m - 0.05)
    y = free.T_base_grasp[:2, 1]  # the closing direction
    wall = np.array([[*(c[:2] + 0.06 * y), 0.1]])
    near = plan_grasp(c, HOME_Q_RAD, extent_m=(0.06, 0.03, 0.06),
                      principal_axis_xy=np.array([1.0, 0.0]), obstacles_xy_m=wall,
                      config=cfg)  # fmt: skip
    assert 0.05 < near.opening_m < cfg.gripper.stroke_m
    clear = finger_clearance_m(near.T_base_grasp, near.opening_m, wall, cfg.gripper)
    assert clear >= cfg.min_finger_clearance_m
    wider = finger_clearance_m(near.T_base_grasp, near.opening_m + 0.0025, wall, cfg.gripper)
    assert wider < cfg.min_finger_clearance_m  # the widest that keeps the clearance
    narrow = plan_grasp(c, HOME_Q_RAD, extent_m=(0.06, 0.03, 0.06),
                        principal_axis_xy=np.array([1.0, 0.0]), obstacles_xy_m=wall,
                        config=replace(cfg, open_wide=False))  # fmt: skip
    assert narrow.opening_m == pytest.approx(0.05) and narrow.slack_m == 0.0


def test_a_ball_in_a_plate_is_gripped_with_the_fingertips_over_the_rim():
    # the plate's rim (15-20 mm high, 50 mm from the ball's centre) stands where the fingers
    # come down when the pads centre on the ball: the grasp rises until the fingertips pass
    # over the rim, the pads still spanning the ball's middle
    c = np.array([0.7, 0.05, 0.036])
    t = np.linspace(0, 2 * np.pi, 180, endpoint=False)
    rim = np.column_stack([c[0] + 0.05 * np.cos(t), c[1] + 0.05 * np.sin(t),
                           np.full_like(t, 0.018)])  # fmt: skip
    ext = (0.056, 0.056, 0.071)
    cfg = PickConfig()
    low = plan_grasp(c, HOME_Q_RAD, extent_m=ext, principal_axis_xy=np.array([1.0, 0.0]),
                     class_hint="ball")  # fmt: skip
    plan = plan_grasp(c, HOME_Q_RAD, extent_m=ext, principal_axis_xy=np.array([1.0, 0.0]),
                      class_hint="ball", obstacles_xy_m=rim)  # fmt: skip
    z_low, z = low.T_base_grasp[2, 3], plan.T_base_grasp[2, 3]
    assert finger_clearance_m(low.T_base_grasp, low.opening_m, rim, cfg.gripper) < 0.008
    assert z_low < z <= 0.5 * ext[2] + 1e-9  # raised, the fingertips not above the middle
    assert finger_clearance_m(plan.T_base_grasp, plan.opening_m, rim, cfg.gripper) >= 0.008
