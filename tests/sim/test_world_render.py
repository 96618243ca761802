"""The World: compiles and steps cleanly, exact rendered geometry, determinism, robot helpers."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from perception.capture import Capture
from sim.bench_sim import ball_projection_errors, object_surface_errors, probe_scene
from sim.cameras import unproject
from sim.scene import default_scene_path
from sim.scene_yaml import load_scene
from sim.world import World

SCENES = [p for p in sorted(default_scene_path().parent.glob("*.yaml")) if p.name != "objects.yaml"]
RANDOM = default_scene_path().with_name("tabletop_random.yaml")


@pytest.fixture(scope="module")
def world():
    w = World()
    yield w
    w.close()


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_scene_compiles_and_steps_1s_without_warnings(path):
    with World(path, seed=11) as w:
        assert w.warnings() == {}
        w.step(int(1.0 / w.model.opt.timestep))
        assert w.warnings() == {}, f"{path.name}: MuJoCo warnings {w.warnings()}"
        assert np.all(np.isfinite(w.data.qpos))
        for s in w.object_states():  # nothing fell over, sank or flew off in 1 s
            assert abs(s.center_world[2] - s.rest_center_z_m) < 2e-3, s.name
            assert s.aabb_min_world[2] > -1e-3


def test_unprojected_mask_pixels_lie_on_the_object_surface(world):
    checked = 0
    for v in world.render():
        for name, (mean, _mx, n) in object_surface_errors(world, v, min_px=20).items():
            assert mean < 1e-3, f"{v.name}/{name}: mean surface distance {mean * 1e3:.2f} mm"
            checked += n
    assert checked > 2000


def test_masks_lie_inside_the_ground_truth_boxes(world):
    states = {s.name: s for s in world.object_states()}
    for v in world.render():
        mask = world.instance_mask(v)
        for oid, name in world.id_to_name.items():
            vv, uu = np.nonzero(mask == oid)
            if len(uu) == 0:
                continue
            p = unproject(v.K, v.T_world_cam, np.stack([uu, vv], 1), v.depth_m[vv, uu])
            s = states[name]
            assert np.all(p >= s.aabb_min_world - 2e-3) and np.all(p <= s.aabb_max_world + 2e-3)


def test_projected_centres_land_where_the_renderer_drew_them():
    with World(probe_scene()) as w:
        errs = ball_projection_errors(w, w.render(width=256, height=256))
    assert len(errs) >= 12
    assert max(errs) < 0.5, errs


def test_same_seed_bit_identical_and_reset_restores():
    with World(RANDOM, seed=5) as a, World(RANDOM, seed=5) as b:
        va, vb = a.render(), b.render()
        for x, y in zip(va, vb, strict=True):
            assert np.array_equal(x.rgb, y.rgb) and np.array_equal(x.depth_m, y.depth_m)
            assert np.array_equal(x.geom_id, y.geom_id)
        a.step(300)
        a.reset()
        for x, y in zip(a.render(), va, strict=True):
            assert np.array_equal(x.rgb, y.rgb)
        objs = a.objects
        a.reset(seed=6)  # another seed draws another scene
        assert a.objects != objs


def test_capture_and_masks(world):
    sc = world.capture_with_masks()
    cap = sc.capture
    assert isinstance(cap, Capture) and cap.has_depth and cap.has_poses and cap.has_intrinsics
    assert cap.names == world.camera_names
    assert set(cap.meta["instance_ids"].values()) == {o.name for o in world.objects}
    for v in cap:
        m = sc.masks[v.name]
        assert m.shape == v.rgb.shape[:2]
        assert set(np.unique(m)) <= {0, *sc.id_to_name}
    seen = set().union(*(set(np.unique(m)) for m in sc.masks.values())) - {0}
    assert seen == set(sc.id_to_name)  # every object is visible in some view


def test_render_pose_reproduces_a_rig_camera(world):
    v = world.render(["left"])[0]
    spec = world.config.camera("left")
    w = world.render_pose("copy", v.T_world_cam, spec.fovy_deg, spec.width, spec.height)
    assert np.array_equal(v.rgb, w.rgb) and np.array_equal(v.depth_m, w.depth_m)


def test_robot_home_and_helpers(world):
    from sim import robot_model as rm

    world.reset()
    assert np.allclose(world.arm_q(), rm.HOME_Q_RAD, atol=2e-3)
    assert world.gripper_opening_m() == pytest.approx(rm.GRIPPER_STROKE_M, abs=1e-3)
    assert not world.table_contact()
    name = world.objects[0].name
    assert world.object_height(name) == pytest.approx(world.object_state(name).rest_center_z_m)
    assert not world.is_lifted(name)
    with pytest.raises(ValueError, match="q_rad"):
        world.set_arm_targets(np.zeros(5))
    with pytest.raises(ValueError, match="opening_m"):
        world.set_gripper(0.2)
    # the wrist camera looks along the approach direction (tcp z)
    wrist = world.render(["wrist"])[0]
    assert np.allclose(wrist.T_world_cam[:3, 2], world.T_world_tcp()[:3, 2], atol=1e-6)
    T_fc = world.T_flange_cam("wrist")
    assert np.allclose(world.T_world_flange() @ T_fc, wrist.T_world_cam, atol=1e-9)
    world.set_arm_targets(rm.HOME_Q_RAD + 0.2)
    world.step(200)
    assert np.allclose(world.T_flange_cam("wrist"), T_fc, atol=1e-9)  # rigidly mounted
    world.reset()


def test_table_contact_when_the_arm_is_driven_down():
    with World() as w:
        q = w.arm_q()
        q[1] += 1.4  # shoulder lift swings the arm down onto the table
        w.set_arm_targets(q)
        hit = False
        for _ in range(150):
            w.step(10)
            hit = hit or w.table_contact()
        assert hit


def test_object_lifted_only_when_held():
    cfg = dataclasses.replace(load_scene(), robot=False)
    with World(cfg) as w:
        name = w.objects[2].name
        a = w._obj_qpos[name]
        w.data.qpos[a + 2] += 0.10
        import mujoco

        mujoco.mj_forward(w.model, w.data)
        assert w.is_lifted(name)  # no robot: height alone decides
        assert not w.check_lift_held(name, hold_s=0.5)  # it falls back down


def test_rendering_does_not_perturb_the_dynamics():
    from sim import robot_model as rm

    def run(render: bool) -> np.ndarray:
        with World() as w:
            w.set_arm_targets(rm.HOME_Q_RAD + 0.1)
            for _ in range(5):
                w.step(40)
                if render:
                    w.render(["front", "wrist"])
            return w.data.qpos.copy()

    assert np.array_equal(run(False), run(True))
