"""The place planner without a robot: spots, refusals and the commands after a lift."""

import numpy as np
import pytest

from manipulation.ik import ik_nearest
from manipulation.kinematics import home_q_rad
from manipulation.motion import GripperMove, JointMove, LinearMove
from manipulation.pick import plan_grasp
from manipulation.pick_config import PickConfig
from manipulation.place import PlaceError, PlaceRequest, place_commands, plan_place

CFG = PickConfig()
CUBE_C = np.array([0.50, 0.20, 0.025])
CUBE_E = np.array([0.05, 0.05, 0.05])
BOWL_C, BOWL_E = np.array([0.70, -0.10, 0.03]), np.array([0.132, 0.132, 0.06])


def _grasp():
    q0 = home_q_rad()
    return plan_grasp(
        CUBE_C, q0, extent_m=tuple(CUBE_E), principal_axis_xy=np.array([1.0, 0]), class_hint="cube"
    ), q0


def _req(relation, ref_c=BOWL_C, ref_e=BOWL_E, obj_e=CUBE_E, obstacles=None, surface=None,
         ref_class="bowl"):  # fmt: skip
    return PlaceRequest(relation, ref_c, ref_e, ref_class, obj_e, 0.0, 0.0, obstacles, surface)


def _plan(req):
    g, q0 = _grasp()
    q_lift = ik_nearest(g.T_base_lift, q0, CFG.gripper.T_flange_tcp, CFG.safety.limits)
    return plan_place(req, g, CUBE_C, q_lift, CFG), g, q_lift


def test_inside_a_bowl_releases_above_its_rim_at_its_centre():
    plan, g, q_lift = _plan(_req("inside"))
    assert plan.relation == "inside"
    np.testing.assert_allclose(plan.spot_m[:2], BOWL_C[:2])
    assert plan.spot_m[2] == pytest.approx(0.06 + 0.02)  # rim + clearance
    # the TCP keeps its height above the object's bottom from the grasp
    hold = g.T_base_grasp[2, 3] - 0.0
    assert plan.T_base_release[2, 3] == pytest.approx(plan.spot_m[2] + hold)
    np.testing.assert_allclose(plan.T_base_release[:3, :3], g.T_base_grasp[:3, :3])  # upright
    stages = [s for s, _ in place_commands(plan, g, q_lift, CFG)]
    assert stages[-4:] == ["carry", "lower", "release", "retreat"]
    cmds = dict(place_commands(plan, g, q_lift, CFG))
    assert isinstance(cmds["carry"], JointMove) and isinstance(cmds["lower"], LinearMove)
    assert isinstance(cmds["release"], GripperMove)
    assert cmds["release"].opening_m == g.opening_m - g.slack_m  # not into the pick's slack


@pytest.mark.parametrize(("relation", "axis", "sign"),
                         [("left_of", 1, 1), ("right_of", 1, -1), ("in_front_of", 0, -1),
                          ("behind", 0, 1)])  # fmt: skip
def test_beside_spots_follow_the_robot_convention(relation, axis, sign):
    plan, _, _ = _plan(_req(relation))
    gap = 0.5 * np.hypot(0.132, 0.132) + 0.5 * np.hypot(0.05, 0.05) + 0.04
    assert sign * (plan.spot_m[axis] - BOWL_C[axis]) == pytest.approx(gap)
    assert plan.spot_m[1 - axis] == pytest.approx(BOWL_C[1 - axis])
    assert plan.spot_m[2] == pytest.approx(0.006)  # on the table, a few mm up


def test_near_takes_the_first_free_side():
    left = BOWL_C[:2] + [0.0, 0.5 * np.hypot(0.132, 0.132) + 0.5 * np.hypot(0.05, 0.05) + 0.04]
    taken = np.array([[left[0], left[1], 0.05]])
    plan, _, _ = _plan(_req("near", obstacles=taken))
    assert plan.relation == "right_of"
    with pytest.raises(PlaceError) as e:  # an explicit side that is taken is refused
        _plan(_req("left_of", obstacles=taken))
    assert e.value.reason == "place_occupied"


def test_refusals_before_anything_moves():
    with pytest.raises(PlaceError) as e:
        _plan(_req("inside", obj_e=np.array([0.12, 0.07, 0.06])))  # a box into a bowl
    assert e.value.reason == "does_not_fit"
    with pytest.raises(PlaceError) as e:
        _plan(
            _req("on_top_of", ref_e=np.array([0.05, 0.05, 0.05]), obj_e=np.array([0.2, 0.2, 0.0]))
        )
    assert e.value.reason == "does_not_fit"
    ball_in_bowl = np.array([[0.70, -0.10, 0.075]])  # rises above the rim: something is in it
    with pytest.raises(PlaceError) as e:
        _plan(_req("inside", obstacles=ball_in_bowl))
    assert e.value.reason == "place_occupied"
    low = np.array([[0.70, -0.10, 0.05]])  # the bowl's own wall is lower than its rim + 1 cm
    assert _plan(_req("inside", obstacles=low))[0].relation == "inside"
    table = ((-0.28, -0.68), (1.08, 0.68))
    with pytest.raises(PlaceError) as e:  # the spot's footprint leaves the table top
        _plan(_req("left_of", ref_c=np.array([0.6, 0.55, 0.03]), surface=table))
    assert e.value.reason == "place_unreachable"
    with pytest.raises(PlaceError) as e:  # beyond the arm's reach
        _plan(_req("behind", ref_c=np.array([1.5, 0.0, 0.03])))
    assert e.value.reason == "place_unreachable"


def _bowl_points(with_ball: bool) -> np.ndarray:
    rng = np.random.default_rng(0)
    a = rng.uniform(0, 2 * np.pi, 600)
    r_bottom = rng.uniform(0, 0.045, 300)
    bottom = np.column_stack([r_bottom * np.cos(a[:300]), r_bottom * np.sin(a[:300]),
                              np.full(300, 0.008)])  # fmt: skip
    h = rng.uniform(0.008, 0.06, 300)
    rw = 0.048 + (0.066 - 0.048) * h / 0.06
    wall = np.column_stack([rw * np.cos(a[300:]), rw * np.sin(a[300:]), h])
    pts = [bottom, wall]
    if with_ball:  # a ball in the bowl, merged into its instance: it hides the bottom
        u = rng.normal(size=(400, 3))
        u = 0.033 * u / np.linalg.norm(u, axis=1, keepdims=True) + [0, 0, 0.041]
        pts = [wall, u[u[:, 2] > 0.03]]
    return np.concatenate(pts) + [0.70, -0.10, 0.0]


def test_a_load_merged_into_the_reference_is_seen():
    free = _req("inside")._replace(ref_points_m=_bowl_points(False))
    assert _plan(free)[0].relation == "inside"
    with pytest.raises(PlaceError) as e:
        _plan(_req("inside")._replace(ref_points_m=_bowl_points(True)))
    assert e.value.reason == "place_occupied"
