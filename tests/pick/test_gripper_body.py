"""The gripper body above the fingers (palm, housing, the wrist camera beside them) in the
overhead clearance check, and the grasp turned by pi that moves the camera off a neighbour."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from manipulation.clearance import overhead_obstacle
from manipulation.grasp import top_down_tcp, turned_grasp
from manipulation.gripper import DEFAULT_BODY_BOXES, BodyBox, GripperSpec, GripperSpecError
from manipulation.kinematics import HOME_Q_RAD, fk
from manipulation.pick import plan_grasp

GRIPPER_XML = Path(__file__).parents[2] / "scenes" / "robots" / "gripper" / "gripper.xml"


def test_the_body_boxes_are_the_gripper_models_geoms():
    model = mujoco.MjModel.from_xml_path(str(GRIPPER_XML))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tcp_z = data.site("tcp").xpos[2]
    for box, name in zip(DEFAULT_BODY_BOXES, ("palm", "housing", "wrist_cam_housing"), strict=True):
        g = data.geom(name)
        assert np.allclose(g.xmat.reshape(3, 3), np.eye(3))  # axis-aligned with the TCP
        half = model.geom(name).size
        assert box.x_m == pytest.approx((g.xpos[0] - half[0], g.xpos[0] + half[0]), abs=1e-4)
        assert box.y_m == pytest.approx((g.xpos[1] - half[1], g.xpos[1] + half[1]), abs=1e-4)
        # the approach is gripper +z: a geom's underside is its +z face
        assert box.above_tcp_m == pytest.approx(tcp_z - (g.xpos[2] + half[2]), abs=1e-4)


def test_a_tall_neighbour_under_the_wrist_camera_blocks_only_that_side():
    T = top_down_tcp(np.array([0.6, 0.0, 0.05]), 0.3)
    x_tcp = T[:2, 0]  # the camera stands 52 mm along TCP x
    # 5 mm above the camera housing's underside; the palm (60 mm up) and the housing (80 mm)
    # end 22 and 30 mm out along TCP x, short of it
    top = 0.05 + 0.085 + 0.005
    camera_side = np.array([[*(T[:2, 3] + 0.052 * x_tcp), top]])
    other_side = np.array([[*(T[:2, 3] - 0.052 * x_tcp), top]])
    assert overhead_obstacle(T, camera_side)
    assert not overhead_obstacle(T, other_side)
    lower = camera_side - [0, 0, 0.012]  # under the camera housing's underside
    assert not overhead_obstacle(T, lower)
    palm_only = GripperSpec(body_boxes=DEFAULT_BODY_BOXES[:1])  # a gripper without a camera
    assert not overhead_obstacle(T, camera_side, palm_only)


def test_a_turned_grasp_grips_the_same_way_with_the_camera_opposite():
    plan = plan_grasp(np.array([0.65, 0.05, 0.025]), HOME_Q_RAD, extent_m=(0.05, 0.05, 0.05))
    t = turned_grasp(plan, HOME_Q_RAD)
    assert t is not None
    assert np.allclose(t.T_base_grasp[:3, 3], plan.T_base_grasp[:3, 3])
    assert np.allclose(t.T_base_grasp[:3, 2], plan.T_base_grasp[:3, 2])  # still top-down
    assert np.allclose(t.T_base_grasp[:2, 0], -plan.T_base_grasp[:2, 0])
    assert abs(math.remainder(t.yaw_rad - plan.yaw_rad - math.pi, 2 * math.pi)) < 1e-9
    assert t.opening_m == plan.opening_m
    for q, T in ((t.q_pregrasp_rad, t.T_base_pregrasp), (t.q_grasp_rad, t.T_base_grasp)):
        assert np.allclose(fk(q, GripperSpec().T_flange_tcp), T, atol=1e-6)


def test_the_planner_turns_the_camera_away_from_a_tall_neighbour():
    c = np.array([0.65, 0.05, 0.025])
    free = plan_grasp(c, HOME_Q_RAD, extent_m=(0.05, 0.05, 0.05), class_hint="cube")
    cam = free.T_base_grasp[:2, 0]
    # a tall can (r 15 mm, 160 mm high) 75 mm out on the camera's side: clear of the fingers,
    # the palm and the housing, under the camera
    a = np.linspace(0, 2 * np.pi, 24, endpoint=False)
    ring = c[:2] + 0.075 * cam + 0.015 * np.stack([np.cos(a), np.sin(a)], axis=1)
    can = np.column_stack([ring, np.full(len(ring), 0.16)])
    assert overhead_obstacle(free.T_base_grasp, can)
    plan = plan_grasp(c, HOME_Q_RAD, extent_m=(0.05, 0.05, 0.05), class_hint="cube",
                      obstacles_xy_m=can)  # fmt: skip
    assert not overhead_obstacle(plan.T_base_grasp, can)
    assert np.allclose(plan.T_base_grasp[:3, 3], free.T_base_grasp[:3, 3])
    assert float(plan.T_base_grasp[:2, 0] @ cam) < 0.0


def test_bad_body_boxes_are_refused():
    with pytest.raises(GripperSpecError, match="body_boxes"):
        GripperSpec(body_boxes=(BodyBox((0.02, -0.02), (-0.01, 0.01), 0.06),))
