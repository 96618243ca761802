"""The arm's body as keep-out capsules (manipulation.robot_body): they hold the sim arm's
collision geoms at any joints, the cameras' robot pixels fall inside them and the objects'
do not, and the captures of both rigs and of recorded joints carry them."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from manipulation.kinematics import fk_flange, home_q_rad, joint_frames
from manipulation.robot_body import UR10E_BODY, body_capsules, with_body_keep_out
from manipulation.robot_io import apply_calibrations
from perception.capture import Capture, View
from perception.keep_out import KEEP_OUT_MARGIN_M, capsule_distance, inside_keep_out
from sim.episodes.rig import capture_fixed
from sim.world import World


def _surface(model, data, g: int, n: int = 24) -> np.ndarray:
    """Points on geom g's surface (cylinder, capsule or box) in the world frame (M, 3) [m]."""
    t, s = int(model.geom_type[g]), model.geom_size[g]
    if t == mujoco.mjtGeom.mjGEOM_BOX:
        u = np.stack(np.meshgrid(*[np.linspace(-1, 1, 5)] * 3), -1).reshape(-1, 3)
        loc = u[np.abs(u).max(1) == 1] * s
    elif t in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        th = np.linspace(0, 2 * np.pi, n, endpoint=False)
        ring = np.stack([np.cos(th), np.sin(th), 0 * th], 1) * s[0]
        loc = np.concatenate([ring + [0, 0, z] for z in np.linspace(-s[1], s[1], 5)])
        if t == mujoco.mjtGeom.mjGEOM_CAPSULE:
            loc = np.concatenate([loc, [[0, 0, s[1] + s[0]], [0, 0, -s[1] - s[0]]]])
        else:  # the flat ends' centres
            loc = np.concatenate([loc, [[0, 0, s[1]], [0, 0, -s[1]]]])
    else:
        raise AssertionError(f"geom {g}: type {t} not sampled")
    return loc @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]


@pytest.fixture(scope="module")
def world():
    with World(seed=3) as w:
        yield w


def test_the_capsules_hold_the_arm_models_geoms_at_any_joints(world):
    m, d = world.model, world.data
    rng = np.random.default_rng(0)
    robot = np.flatnonzero(world.robot_geom_mask)
    assert len(robot) >= 15  # every link and the gripper
    worst = 0.0
    for trial in range(12):
        q = home_q_rad() + (rng.uniform(-1.5, 1.5, 6) if trial else 0.0)
        d.qpos[world._arm_qpos] = q
        mujoco.mj_kinematics(m, d)
        caps = body_capsules(q)
        worst = max(worst, max(capsule_distance(_surface(m, d, g), caps).max() for g in robot))
    # a cylinder's rim lies a few mm outside its capsule: well inside the keep-out margin
    assert worst <= 0.5 * KEEP_OUT_MARGIN_M
    world.reset(seed=3)


def test_the_base_stays_and_the_gripper_follows_the_flange():
    q = home_q_rad()
    q2 = q + np.array([0.4, -0.2, 0.3, 0.1, -0.5, 0.7])
    a, b = body_capsules(q), body_capsules(q2)
    assert a[0] == b[0]  # the base does not move with the joints
    i = next(k for k, c in enumerate(UR10E_BODY) if c.frame == 6)
    F = joint_frames(q2)[6]
    assert np.allclose(b[i].a_m, F[:3, :3] @ np.array(UR10E_BODY[i].a_m) + F[:3, 3])
    assert np.allclose(F, fk_flange(q2))
    T = np.eye(4)
    T[:3, 3] = (1.0, 2.0, 0.0)  # a base moved in the sim's world
    assert np.allclose(body_capsules(q, T_frame_base=T)[0].a_m, np.add(a[0].a_m, (1.0, 2.0, 0.0)))


def test_a_fixed_cameras_robot_pixels_are_kept_out_and_its_objects_are_not(world):
    sc = capture_fixed(world)
    views = world.render(world.fixed_camera_names)
    n_robot = n_object_in = 0
    for v, rv in zip(sc.capture.views, views, strict=True):
        assert v.keep_out == body_capsules(world.arm_q())
        ok = np.isfinite(v.depth_m) & (v.depth_m > 0)
        pts = _points(v)
        robot = world.robot_geom_mask[rv.geom_id] & (rv.geom_id >= 0) & ok
        objects = (world.instance_mask(rv) > 0) & ok
        hit = inside_keep_out(pts, v.keep_out, KEEP_OUT_MARGIN_M)
        n_robot += robot.sum()
        assert hit[robot].mean() >= 0.99 if robot.any() else True
        n_object_in += int((hit & objects).sum())
    assert n_robot > 100  # the cameras do see the arm and its base
    assert n_object_in == 0


def _points(v: View) -> np.ndarray:
    h, w = v.depth_m.shape
    r, c = np.mgrid[0:h, 0:w]
    z = np.where(np.isfinite(v.depth_m), v.depth_m, 0.0)
    xyz = np.stack([(c - v.K[0, 2]) / v.K[0, 0] * z, (r - v.K[1, 2]) / v.K[1, 1] * z, z], -1)
    return xyz @ v.T_world_cam[:3, :3].T + v.T_world_cam[:3, 3]


def test_recorded_joints_give_a_view_the_body_in_the_base_frame_only():
    rgb = np.zeros((8, 8, 3), np.uint8)
    q = home_q_rad()
    cap = Capture((View("a", rgb), View("b", rgb)), "base", {"q_rad": [q.tolist()]})
    out = apply_calibrations(cap, {})
    assert out.views[0].keep_out == body_capsules(q) and out.views[1].keep_out == ()
    cam_frame = Capture(cap.views, "cam:a", dict(cap.meta))  # capsules would land wrong there
    assert all(v.keep_out == () for v in apply_calibrations(cam_frame, {}).views)
    kept = with_body_keep_out(cap, [None, q])
    assert kept.views[0].keep_out == () and kept.views[1].keep_out == body_capsules(q)
    with pytest.raises(ValueError, match="joint vectors"):
        with_body_keep_out(cap, [q])
