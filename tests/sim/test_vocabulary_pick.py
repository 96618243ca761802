"""Every class of the vocabulary can be picked top-down with its grasp hint and the gripper."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from sim import robot_model as rm
from sim.objects import load_vocabulary
from sim.scene import ObjectSpec
from sim.scene_yaml import load_scene
from sim.world import World

ur_analytic_ik = pytest.importorskip("ur_analytic_ik")
VOCAB = load_vocabulary()


def _ik_down(p_tcp: np.ndarray, yaw_rad: float, seed_q: np.ndarray) -> np.ndarray:
    """Joint angles (6,) [rad] with the TCP at p_tcp pointing down, closest to seed_q."""
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]]) @ np.diag([-1.0, 1.0, -1.0])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p_tcp - rm.TCP_OFFSET_M * R[:, 2]
    sols = ur_analytic_ik.ur10e.inverse_kinematics_closest(T, *seed_q)
    assert sols, f"no IK for {p_tcp}"
    return np.asarray(sols[0], float)


def _move(w: World, q0, q1, dur_s: float, opening_m: float) -> None:
    n = int(round(dur_s / w.model.opt.timestep))
    for i in range(n):
        s = 0.5 - 0.5 * np.cos(np.pi * (i + 1) / n)
        w.set_arm_targets(q0 + (q1 - q0) * s)
        w.set_gripper(opening_m)
        w.step(1)


# every class a command may name (base and novel): distractors are never picked
CASES = [(c, s) for c in VOCAB.of_kind("base", "novel") for s in VOCAB.classes[c].size_range]


@pytest.mark.parametrize("cls,size", CASES, ids=[f"{c}-{s}" for c, s in CASES])
def test_class_is_lifted_and_held_with_its_grasp_hint(cls, size):
    """At both ends of the class's size range; the hint scales with size."""
    g = VOCAB.classes[cls].grasp
    xy = np.array([0.62, 0.10])
    if g["mode"] == "rim":  # pinch the wall on the +x side, fingers closing along x
        p, yaw = np.r_[xy + [g["radius_m"] * size, 0.0], g["height_m"] * size], np.pi / 2
    else:  # fingers close along world y; the mug's handle points along +x
        p, yaw = np.r_[xy, g["height_m"] * size], 0.0
    obj = ObjectSpec("obj", cls, "red", tuple(xy), 0.0, size)
    cfg = dataclasses.replace(load_scene(), objects=(obj,))
    with World(cfg) as w:
        q_home = w.arm_q()
        q_above = _ik_down(p + [0, 0, 0.12], yaw, q_home)
        q_grasp = _ik_down(p, yaw, q_above)
        q_lift = _ik_down(p + [0, 0, 0.10], yaw, q_grasp)
        _move(w, q_home, q_above, 1.5, rm.GRIPPER_STROKE_M)
        _move(w, q_above, q_grasp, 1.0, rm.GRIPPER_STROKE_M)
        _move(w, q_grasp, q_grasp, 0.8, 0.0)
        assert not w.table_contact()
        assert not w.is_lifted("obj")
        _move(w, q_grasp, q_lift, 1.0, 0.0)
        assert w.check_lift_held("obj", min_rise_m=0.05, hold_s=1.0)
        assert (
            w.gripper_opening_m() > 0.8 * g["width_m"] * size
        )  # closed on the object, not past it
        assert w.warnings() == {}
