"""Every safety rule, config validation, whole-plan validation, and a 10k property sweep."""

import math

import numpy as np
import pytest

from manipulation.backends.base import RobotBackend, RobotState
from manipulation.grasp import top_down_tcp
from manipulation.ik import ik, ik_nearest
from manipulation.kinematics import fk, link_heights_m
from manipulation.motion import GripperMove, JointMove, JointTrajectory, LinearMove
from manipulation.safety import (
    SafetyConfig,
    SafetyConfigError,
    SafetyViolation,
    check_joint_target,
    check_plan,
    check_pose_target,
    check_speeds,
    check_trajectory,
    execute_checked,
)
from manipulation.transforms import quat_to_matrix

ur10e = pytest.importorskip("ur_analytic_ik").ur10e
CFG = SafetyConfig()
T_FT = CFG.T_flange_tcp
Q_READY = ik_nearest(
    top_down_tcp(np.array([0.6, 0.0, 0.40]), 0.0),
    np.array([2.8, -1.9, 2.0, -1.7, -1.57, 1.2]),
    T_FT,
)


def _rule(fn, *args):
    with pytest.raises(SafetyViolation) as e:
        fn(*args)
    assert e.value.rule in str(e.value)
    return e.value


def test_ready_pose_inside():
    check_joint_target(Q_READY, CFG)
    check_pose_target(fk(Q_READY, T_FT), CFG)


def test_pose_rules():
    v = _rule(check_pose_target, top_down_tcp(np.array([1.3, 0.0, 0.3]), 0.0), CFG)
    assert (v.rule, v.value, v.limit) == ("workspace", pytest.approx(1.3), 1.1)
    v = _rule(check_pose_target, top_down_tcp(np.array([0.5, 0.0, 1.5]), 0.0), CFG)
    assert v.rule == "workspace" and v.limit == 1.2
    v = _rule(check_pose_target, top_down_tcp(np.array([0.05, 0.1, 0.3]), 0.0), CFG)
    assert v.rule == "base_keepout" and v.value == pytest.approx(math.hypot(0.05, 0.1))
    v = _rule(check_pose_target, top_down_tcp(np.array([0.6, 0.0, 0.003]), 0.0), CFG)
    assert v.rule == "fingertip_height" and v.value == pytest.approx(0.003)
    # tilted about TCP x: TCP at 30 mm, but one pad centre dips to 30 - 42.5 sin(60 deg) mm
    T = top_down_tcp(np.array([0.6, 0.0, 0.03]), 0.0)
    c, s = math.cos(math.radians(60)), math.sin(math.radians(60))
    T[:3, :3] = T[:3, :3] @ np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    v = _rule(check_pose_target, T, CFG)
    assert v.rule == "fingertip_height"
    assert v.value == pytest.approx(0.03 - 0.0425 * s)
    assert _rule(check_pose_target, np.eye(3), CFG).rule == "malformed"


def test_joint_rules():
    q = Q_READY.copy()
    q[2] = 3.5
    v = _rule(check_joint_target, q, CFG)
    assert (v.rule, v.value, v.limit) == ("joint_limit", 3.5, pytest.approx(math.pi))
    assert _rule(check_joint_target, np.full(6, np.nan), CFG).rule == "malformed"
    q = Q_READY.copy()
    q[1] += 0.8  # shoulder down: TCP dives below the table
    assert _rule(check_joint_target, q, CFG).rule in ("fingertip_height", "workspace")


def test_an_elbow_under_the_table_is_refused_while_the_tcp_is_fine():
    """The elbow-down IK branch of a low grasp: the TCP pose passes every TCP rule, the elbow
    is 0.28 m under the table top; the link rule refuses the joint target and any trajectory
    through it, and a config without the rule (-1 m) lets it through."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])
    T[:3, 3] = [0.4, 0.0, 0.015]
    check_pose_target(T, CFG)
    sols = [s.q_rad for s in ik(T, CFG.T_flange_tcp)]
    down = min(sols, key=lambda q: link_heights_m(q).min())
    assert link_heights_m(down).min() < -0.2
    v = _rule(check_joint_target, down, CFG)
    assert v.rule == "link_height" and v.value == pytest.approx(link_heights_m(down).min())
    turn = _traj(down, down + [0, 0, 0, 0, 0, 0.05], 100.0)  # the wrist turns, the TCP stays
    assert _rule(check_trajectory, turn, CFG).rule == "link_height"
    check_joint_target(down, SafetyConfig(min_link_height_m=-1.0))
    with pytest.raises(SafetyConfigError, match="min_link_height_m"):
        SafetyConfig(min_link_height_m=0.8)


def test_speed_rules():
    assert _rule(check_speeds, "linear", 0.3, 0.5, CFG).rule == "tcp_speed"
    assert _rule(check_speeds, "linear", 0.2, 2.0, CFG).rule == "tcp_accel"
    assert _rule(check_speeds, "joint", 1.2, 1.0, CFG).rule == "joint_speed"
    assert _rule(check_speeds, "joint", 1.0, 2.0, CFG).rule == "joint_accel"
    assert _rule(check_speeds, "joint", -1.0, 1.0, CFG).rule == "malformed"
    check_speeds("linear", 0.25, 1.0, CFG)  # exactly at the caps passes


def _traj(q0, q1, duration_s, n=200):
    s = np.linspace(0, 1, n)
    smooth = s * s * (3 - 2 * s)
    return JointTrajectory(np.linspace(0, duration_s, n), q0 + smooth[:, None] * (q1 - q0))


def test_trajectory_rules():
    q1 = Q_READY + np.array([0.3, 0, 0, 0, 0, 0])
    check_trajectory(_traj(Q_READY, q1, 6.0), CFG)
    assert (
        _rule(check_trajectory, _traj(Q_READY, Q_READY + [0, 0, 0, 0, 0, 2.0], 2.0), CFG).rule
        == "joint_speed"
    )
    wrist = Q_READY + [0, 0, 0, 0, 0, 0.5]  # wrist 3 turns the TCP in place: no TCP motion
    assert _rule(check_trajectory, _traj(Q_READY, wrist, 1.0), CFG).rule == "joint_accel"
    # base turn 0.6 rad in 1.8 s: joints within caps, TCP (0.6 m out) at 0.3 m/s peak
    base = Q_READY + [0.6, 0, 0, 0, 0, 0]
    assert _rule(check_trajectory, _traj(Q_READY, base, 1.8), CFG).rule == "tcp_speed"
    # a short quick base nudge: TCP accel 0.6 m * 0.75 rad/s^2 over a 0.3 m/s^2 cap
    nudge = _traj(Q_READY, Q_READY + [0.02, 0, 0, 0, 0, 0], 0.4)
    assert _rule(check_trajectory, nudge, SafetyConfig(max_tcp_accel_m_s2=0.3)).rule == (
        "tcp_accel"
    )
    bad = Q_READY.copy()
    bad[2] = 3.2
    assert _rule(check_trajectory, _traj(Q_READY, bad, 100.0), CFG).rule == "joint_limit"


def test_config_validation():
    with pytest.raises(SafetyConfigError, match="workspace"):
        SafetyConfig(workspace_min_m=(0, 0, 0), workspace_max_m=(1, -1, 1))
    with pytest.raises(SafetyConfigError, match="max_tcp_speed_m_s"):
        SafetyConfig(max_tcp_speed_m_s=4.0)
    with pytest.raises(SafetyConfigError, match="joint_max_speed"):
        SafetyConfig(joint_max_speed_rad_s=(5.0,) * 6)
    with pytest.raises(SafetyConfigError, match="joint_limits"):
        SafetyConfig(joint_limits_rad=(1.0, -1.0) * 6)
    assert SafetyConfig().limits.shape == (6, 2)


class _RecordingBackend(RobotBackend):
    def __init__(self, q):
        self.q, self.calls = np.asarray(q, float), []

    def connect(self):
        pass

    def disconnect(self):
        pass

    @property
    def is_connected(self):
        return True

    def get_state(self):
        return RobotState(self.q, np.zeros(6), fk(self.q, T_FT), 0.085)

    def move_joints(self, q_rad, speed_rad_s, accel_rad_s2):
        self.calls.append("joints")
        self.q = q_rad

    def move_linear(self, T_base_tcp, speed_m_s, accel_m_s2):
        self.calls.append("linear")
        self.q = ik_nearest(T_base_tcp, self.q, T_FT)

    def set_gripper(self, opening_m, speed_m_s=0.1, force_n=60.0):
        self.calls.append("gripper")
        return False

    def stop(self):
        pass


def test_whole_plan_validated_before_any_motion():
    T_down = top_down_tcp(np.array([0.6, 0.0, 0.30]), 0.0)
    good = [GripperMove(0.08), LinearMove(T_down, 0.1, 0.5), GripperMove(0.0)]
    backend = _RecordingBackend(Q_READY)
    execute_checked(backend, good, CFG)
    assert backend.calls == ["gripper", "linear", "gripper"]
    # the last command is bad: nothing at all is sent
    for bad_last, rule in (
        (LinearMove(top_down_tcp(np.array([0.6, 0.0, 0.002]), 0.0), 0.1, 0.5), "fingertip_height"),
        (LinearMove(T_down, 0.5, 0.5), "tcp_speed"),
        (JointMove(Q_READY + [0, 0, 4.0, 0, 0, 0], 0.5, 0.5), "joint_limit"),
        (GripperMove(0.2), "malformed"),
    ):
        backend = _RecordingBackend(Q_READY)
        with pytest.raises(SafetyViolation) as e:
            execute_checked(backend, good + [bad_last], CFG)
        assert e.value.rule == rule
        assert backend.calls == []
    # a fast joint move sweeps the TCP over the cap although each endpoint is fine
    far = ik_nearest(top_down_tcp(np.array([0.5, 0.5, 0.3]), 0.0), Q_READY, T_FT)
    assert _rule(check_plan, [JointMove(far, 1.0, 1.4)], Q_READY, CFG).rule == "tcp_speed"


def _inside_pose(T, cfg):
    """Independent predicate: explicit fingertip points, per-axis box tests."""
    p = T[:3, 3]
    lo, hi = cfg.workspace_min_m, cfg.workspace_max_m
    if any(p[i] < lo[i] or p[i] > hi[i] for i in range(3)):
        return False
    if math.sqrt(p[0] ** 2 + p[1] ** 2) < cfg.base_keepout_radius_m:
        return False
    tips = [p, p + 0.5 * cfg.stroke_m * T[:3, 1], p - 0.5 * cfg.stroke_m * T[:3, 1]]
    return min(t[2] for t in tips) >= cfg.min_fingertip_height_m


def _accepted(fn, x):
    try:
        fn(x, CFG)
        return True
    except SafetyViolation:
        return False


def test_property_pose_targets_10k():
    rng = np.random.default_rng(11)
    inside = outside = 0
    for _ in range(10_000):
        T = np.eye(4)
        T[:3, :3] = quat_to_matrix(rng.normal(size=4))
        T[:3, 3] = rng.uniform([-1.4, -1.4, -0.1], [1.4, 1.4, 1.4])
        expect = _inside_pose(T, CFG)
        assert _accepted(check_pose_target, T) == expect, T
        inside += expect
        outside += not expect
    assert inside > 1000 and outside > 1000


def test_property_joint_targets_10k():
    rng = np.random.default_rng(12)
    lim = CFG.limits
    inside = outside = 0
    for _ in range(10_000):
        q = rng.uniform(1.1 * lim[:, 0], 1.1 * lim[:, 1])
        if rng.random() < 0.5:  # half the samples inside the limits to exercise the TCP rules
            q = np.clip(q, lim[:, 0], lim[:, 1])
        in_limits = bool(np.all((q >= lim[:, 0]) & (q <= lim[:, 1])))
        expect = (
            in_limits
            and _inside_pose(ur10e.forward_kinematics_with_tcp(*q, T_FT), CFG)
            and link_heights_m(q).min() >= CFG.min_link_height_m
        )
        assert _accepted(check_joint_target, q) == expect, q
        inside += expect
        outside += not expect
    assert inside > 500 and outside > 1000
