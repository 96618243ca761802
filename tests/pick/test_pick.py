"""pick() end to end on the sim (a cube, a plate by its rim), refusals, and rim-grasp planning."""

import math

import numpy as np
import pytest

from manipulation.grasp import GraspError
from manipulation.pick import PickConfig, pick, plan_grasp
from manipulation.rim_grasp import RimGraspConfig, plan_rim_grasp, rim_from_points, rim_top_m
from sim.backend import SimBackend

Q_HOME = np.array([2.7858, -1.9337, 2.0687, -1.7058, -1.5708, 1.2150])


def _gt_inputs(world, name):
    st = world.object_state(name)
    return st, dict(
        extent_m=tuple(st.size_m), principal_axis_xy=st.T_world_obj[:2, 0], class_hint=st.cls
    )


def test_sim_pick_cube_end_to_end(cube_world):
    w = cube_world
    b = SimBackend(w)
    b.connect()
    st, kw = _gt_inputs(w, "cube_0")
    res = pick(st.center_world, b, **kw)
    assert res.success and res.stage == "done" and res.reason is None, res.message
    assert res.object_detected and res.gripper_opening_m == pytest.approx(0.05, abs=0.004)
    # the fingers closed where the cube is: TCP over its centre when the approach ended
    assert np.linalg.norm(res.T_base_tcp_at_grasp[:2, 3] - st.center_world[:2]) < 0.003
    stages = {"plan", "check", "open", "pregrasp", "descend", "approach", "close", "lift"}
    assert set(res.timings_s) >= stages
    # the joint swing ended above every object (transit height), then straight down
    z = np.array([s.T_base_tcp[2, 3] for s in b.trace if s.command == "joint"])
    assert z.min() >= 0.30 - 0.003
    assert not any(s.table_contact for s in b.trace)
    # ground truth: lifted >= 5 cm and held for half a second more
    assert w.is_lifted("cube_0") and w.check_lift_held("cube_0", hold_s=0.5)
    assert not w.warnings()


def test_pick_refusals_move_nothing(cube_world):
    w = cube_world
    b = SimBackend(w)
    b.connect()
    t0, q0 = w.time_s, w.arm_q()
    wide = pick(np.array([0.6, 0.05, 0.025]), b, extent_m=(0.12, 0.10, 0.05), class_hint="box")
    assert not wide.success and wide.reason == "too_wide" and wide.stage == "plan"
    assert "0.1000" in wide.message  # names the width
    far = pick(np.array([1.6, 0.0, 0.025]), b, extent_m=(0.05, 0.05, 0.05))
    assert far.reason == "unreachable"
    bad = pick(np.array([0.6, np.nan, 0.025]), b)
    assert bad.reason == "bad_input"
    bad = pick(np.array([0.6, 0.05, 0.025]), b, obstacles_xy_m=np.zeros((3, 4)))
    assert bad.reason == "bad_input" and "obstacles_xy_m" in bad.message
    no_rim = pick(np.array([0.6, 0.0, 0.01]), b, class_hint="plate")
    assert no_rim.reason == "bad_input" and "rim" in no_rim.message
    assert w.time_s == t0 and np.array_equal(w.arm_q(), q0)
    b.disconnect()
    assert pick(np.array([0.6, 0.05, 0.025]), b).reason == "not_connected"


def test_pick_on_air_reports_grasp_failed(cube_world):
    w = cube_world
    b = SimBackend(w)
    b.connect()
    res = pick(np.array([0.55, -0.25, 0.025]), b, extent_m=(0.05, 0.05, 0.05))
    assert not res.success and res.reason == "grasp_failed" and res.stage == "close"
    assert res.gripper_opening_m < 0.003 and not res.object_detected
    assert b.get_state().gripper_opening_m > 0.04  # retreated with the fingers open


@pytest.mark.slow
def test_sim_pick_plate_by_rim():
    from sim.scene import ObjectSpec

    from .conftest import make_world

    w = make_world(ObjectSpec("plate_0", "plate", "white", (0.62, -0.10), 0.0, 1.05))
    try:
        b = SimBackend(w)
        b.connect()
        st, kw = _gt_inputs(w, "plate_0")
        res = pick(st.center_world, b, **kw)
        assert res.success and res.plan.source == "rim", res.message
        assert w.is_lifted("plate_0") and w.check_lift_held("plate_0", hold_s=0.5)
    finally:
        w.close()


def test_rim_plan_geometry():
    c = np.array([0.7, 0.2, 0.03])
    plan = plan_rim_grasp(c, 0.066, 0.06, q_current_rad=Q_HOME)
    p = plan.T_base_grasp[:3, 3]
    radial = (p[:2] - c[:2]) / np.linalg.norm(p[:2] - c[:2])
    # on the side of the rim facing the robot base, closing along the radius
    assert radial @ (-c[:2] / np.linalg.norm(c[:2])) == pytest.approx(1.0, abs=1e-9)
    assert abs(plan.T_base_grasp[:2, 1] @ radial) == pytest.approx(1.0, abs=1e-9)
    # the fingers straddle the wall: outer pad outside the rim, inner pad inside the wall
    r = np.linalg.norm(p[:2] - c[:2])
    assert r + plan.opening_m / 2 > 0.066 and r - plan.opening_m / 2 < 0.066 - 0.006
    assert plan.opening_m < 0.085 and 0.012 <= p[2] < 0.06 - 0.008
    assert plan.source == "rim" and plan.q_grasp_rad is not None


def test_rim_plan_refusals_and_fallbacks():
    c = np.array([0.7, 0.0, 0.01])
    with pytest.raises(GraspError) as e:
        plan_rim_grasp(c, 0.1, 0.015)  # 3 mm of wall above the lowest TCP
    assert e.value.reason == "too_flat"
    with pytest.raises(GraspError) as e:
        plan_rim_grasp(c, 0.2, 0.05, rim=RimGraspConfig(wall_m=0.06))
    assert e.value.reason == "too_wide"
    with pytest.raises(GraspError) as e:
        plan_rim_grasp(c, 0.02, 0.05)
    assert e.value.reason == "too_small"
    with pytest.raises(GraspError) as e:
        plan_rim_grasp(np.array([1.8, 0.0, 0.03]), 0.1, 0.05, q_current_rad=Q_HOME)
    assert e.value.reason == "unreachable"


def _vessel_points(rng, c, r_out, height, solid_top):
    """Points of a vessel's outer wall, plus a filled top disc (a solid object) or a ring."""
    a = rng.uniform(0, 2 * math.pi, 600)
    z = rng.uniform(0, height, 600)
    wall = np.column_stack([c[0] + r_out * np.cos(a), c[1] + r_out * np.sin(a), z])
    rr = r_out * np.sqrt(rng.uniform(0 if solid_top else 0.85, 1, 300))
    b = rng.uniform(0, 2 * math.pi, 300)
    top = np.column_stack([c[0] + rr * np.cos(b), c[1] + rr * np.sin(b), np.full(300, height)])
    return np.vstack([wall, top])


def test_thin_rim_from_points_and_wide_refusal():
    rng = np.random.default_rng(3)
    c = np.array([0.65, -0.1, 0.02])
    ring = _vessel_points(rng, c, 0.09, 0.03, solid_top=False)
    found = rim_from_points(ring, c)
    assert found is not None and found[0] == pytest.approx(0.09, abs=0.002)
    assert rim_from_points(_vessel_points(rng, c, 0.09, 0.03, solid_top=True), c) is None
    # no class hint: a wide ring-topped object gets a rim grasp, a wide solid one a refusal
    plan = plan_grasp(c, Q_HOME, object_points_m=ring)
    assert plan.source == "rim"
    with pytest.raises(GraspError) as e:
        plan_grasp(c, Q_HOME, object_points_m=_vessel_points(rng, c, 0.09, 0.03, True))
    assert e.value.reason == "too_wide" and "not a thin rim" in str(e.value)
    with pytest.raises(ValueError):
        PickConfig(approach_speed_m_s=0.0)


def _bowl_seen_from_above(rng, c, r_out, height, n=1200):
    """A bowl's points as cameras above it see them: the inner wall, the rim (the outer 7% of
    the radius, at the top) and the upper outer wall."""
    k = n // 3
    a = rng.uniform(0, 2 * math.pi, 3 * k)
    r = np.concatenate([rng.uniform(0.6, 0.92, k), rng.uniform(0.93, 1.0, k), np.ones(k)])
    z = np.concatenate([rng.uniform(0.3, 1.0, k), np.ones(k), rng.uniform(0.6, 1.0, k)])
    return np.column_stack([c[0] + r * r_out * np.cos(a), c[1] + r * r_out * np.sin(a), z * height])


def test_rim_from_points_reads_a_noisy_rim_and_ignores_stray_points():
    rng = np.random.default_rng(5)
    c = np.array([0.6, 0.1, 0.03])
    bowl = _bowl_seen_from_above(rng, c, 0.065, 0.05)
    R, H = rim_from_points(bowl, c)
    assert R == pytest.approx(0.065, abs=0.001) and H == pytest.approx(0.05, abs=0.001)
    # a clump of a neighbour's points 9-10 cm out (one view's mask), and a thin tail of noise
    # out to 4 cm beyond the rim: the vessel ends where its points thin out
    a = rng.uniform(0, 0.3, 10)
    clump = np.column_stack([c[0] + 0.095 * np.cos(a), c[1] + 0.095 * np.sin(a),
                             rng.uniform(0.02, 0.04, 10)])  # fmt: skip
    b = rng.uniform(0, 2 * math.pi, 15)
    rt = rng.uniform(0.075, 0.105, 15)
    tail = np.column_stack(
        [c[0] + rt * np.cos(b), c[1] + rt * np.sin(b), rng.uniform(0.01, 0.03, 15)]
    )
    found = rim_from_points(np.vstack([bowl, clump, tail]), c)
    assert found is not None and found[0] == pytest.approx(0.065, abs=0.002)
    assert found[1] == pytest.approx(0.05, abs=0.001)
    # depth noise (sd 3 mm) lifts the highest point by about a centimetre, not the rim's top
    noisy = bowl + np.column_stack([np.zeros((len(bowl), 2)), rng.normal(0, 0.003, len(bowl))])
    assert noisy[:, 2].max() > 0.058
    R, H = rim_from_points(noisy, c)
    assert R == pytest.approx(0.065, abs=0.001) and H == pytest.approx(0.05, abs=0.004)
    assert rim_top_m(np.array([0.02, 0.03]), np.array([0.01, 0.02]), 0.065) == 0.03  # no band


def test_a_box_with_something_resting_on_it_is_refused_before_anything_moves():
    c = np.array([0.6, 0.1, 0.03])
    shape = dict(extent_m=(0.12, 0.068, 0.06), principal_axis_xy=np.array([1.0, 0.0]))
    on_top = np.column_stack([np.full((60, 2), [0.6, 0.1]), np.full(60, 0.1)])
    with pytest.raises(GraspError) as e:
        plan_grasp(c, Q_HOME, class_hint="box", resting_points_m=on_top, **shape)
    assert e.value.reason == "blocked" and "rests on the box" in str(e.value)
    assert plan_grasp(c, Q_HOME, class_hint="box", resting_points_m=on_top[:10], **shape)
    mug = plan_grasp(c, Q_HOME, class_hint="mug", resting_points_m=on_top, **shape)
    assert mug  # not a load class: nothing is refused for it
    with pytest.raises(ValueError):
        PickConfig(min_resting_points=0)


def test_finger_clearance_turns_round_grasps_away_from_neighbours():
    from manipulation.clearance import finger_clearance_m, outline_points_xy
    from manipulation.grasp import top_down_tcp

    T = top_down_tcp(np.array([0.6, 0.0, 0.02]), 0.0)  # fingers close along base x
    # a point 5 mm beyond the +x finger's outer face (opening/2 + finger thickness)
    edge = 0.5 * 0.08 + 0.012
    assert finger_clearance_m(T, 0.08, np.array([[0.6 + edge + 0.005, 0.0]])) == pytest.approx(
        0.005, abs=1e-9
    )
    assert finger_clearance_m(T, 0.08, None) == math.inf
    c = np.array([0.6, 0.0, 0.033])
    kw = dict(extent_m=(0.066, 0.066, 0.066), principal_axis_xy=np.array([1.0, 0.0]))
    free = plan_grasp(c, Q_HOME, class_hint="ball", **kw)
    y_free = free.T_base_grasp[:2, 1]
    # a can 2.4 cm from the ball, right where a finger would come down (open to 85 mm)
    can = outline_points_xy(c[:2] + 0.09 * y_free, np.array([1.0, 0.0]), 0.066, 0.066, True)
    assert finger_clearance_m(free.T_base_grasp, free.opening_m, can) < 0.008
    turned = plan_grasp(c, Q_HOME, class_hint="ball", obstacles_xy_m=can, **kw)
    assert finger_clearance_m(turned.T_base_grasp, turned.opening_m, can) >= 0.008
    np.testing.assert_allclose(turned.T_base_grasp[:3, 3], free.T_base_grasp[:3, 3])
    # a box cannot be turned: its yaw is fixed by its narrow side
    box = plan_grasp(c, Q_HOME, class_hint="box", obstacles_xy_m=can, extent_m=(0.12, 0.066, 0.06),
                     principal_axis_xy=np.array([1.0, 0.0]))  # fmt: skip
    assert abs(box.T_base_grasp[1, 1]) == pytest.approx(1.0)


def test_body_grasp_palm_clearance_and_square_sides():
    from manipulation.grasp import plan_top_down_grasp

    tall = plan_top_down_grasp(np.array([0.6, 0.1, 0.115]), extent_m=(0.064, 0.064, 0.23),
                               q_current_rad=Q_HOME)  # fmt: skip
    assert tall.T_base_grasp[2, 3] >= 0.23 - 0.054 - 1e-12  # palm stays above the bottle top
    for yaw_obj in np.deg2rad([0.0, 20.0, 34.0, 45.0, 80.0]):
        axis = np.array([math.cos(yaw_obj), math.sin(yaw_obj)])
        cube = plan_top_down_grasp(np.array([0.6, 0.1, 0.031]), extent_m=(0.062, 0.062, 0.062),
                                   principal_axis_xy=axis, q_current_rad=Q_HOME)  # fmt: skip
        closing = cube.T_base_grasp[:2, 1]
        # across a face (along the axis or perpendicular to it), never along a diagonal
        assert min(abs(closing @ axis), abs(closing @ [-axis[1], axis[0]])) < 1e-9


def test_gripper_command_from_a_slightly_negative_measured_opening(monkeypatch):
    """Pads pressed together can read an opening just below 0 (seen in a bench episode, where it
    raised 'opening_m=-0.0025 outside [0, 0.085]'); re-commanding the gripper must still work."""
    from sim.backend import SimBackend
    from sim.world import World

    with World(None, seed=0) as world, SimBackend(world) as be:
        measured = world.gripper_opening_m
        readings = iter([-0.0025])
        monkeypatch.setattr(world, "gripper_opening_m", lambda: next(readings, None) or measured())
        be.set_gripper(0.04)  # ramps from the clamped 0.0, not from -2.5 mm
        assert abs(measured() - 0.04) < 0.003


def test_an_object_that_slips_out_after_the_lift_is_reported_dropped(cube_world):
    import dataclasses

    class Slippery(SimBackend):  # the gripper reports nothing held once the arm has lifted
        lifted = False

        def move_linear(self, T_base_tcp, speed_m_s, accel_m_s2):
            up = T_base_tcp[2, 3] > self.get_state().T_base_tcp[2, 3] + 0.05
            super().move_linear(T_base_tcp, speed_m_s, accel_m_s2)
            self.lifted = self.lifted or up

        def get_state(self):
            s = super().get_state()
            return dataclasses.replace(s, gripper_object_detected=False) if self.lifted else s

    b = Slippery(cube_world)
    b.connect()
    res = pick(np.array([0.60, 0.05, 0.025]), b, extent_m=(0.05, 0.05, 0.05))
    assert not res.success and res.reason == "dropped" and res.stage == "verify"
    assert "slipped out" in res.message
