"""UR10e FK/Jacobian, closed-form IK round trips, solution selection, cross-check."""

import math

import numpy as np
import pytest

from manipulation.gripper import DEFAULT_GRIPPER, GripperSpec, GripperSpecError
from manipulation.ik import IKError, ik, ik_flange, ik_nearest, nearest_solution, select_nearest
from manipulation.kinematics import (
    HOME_Q_RAD,
    JOINT_LIMITS_RAD,
    MIN_LINK_HEIGHT_M,
    KinematicsError,
    fk,
    fk_flange,
    jacobian,
    link_heights_m,
    within_limits,
)
from manipulation.transforms import (
    PoseError,
    T_to_pose_vector,
    check_transform,
    interpolate_pose,
    matrix_to_rotvec,
    pose_vector_to_T,
    rot_x,
    rotation_angle_rad,
    rotvec_to_matrix,
)

ur10e = pytest.importorskip("ur_analytic_ik").ur10e
T_FT = DEFAULT_GRIPPER.T_flange_tcp


def _rand_q(rng, n):
    return rng.uniform(JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1], size=(n, 6))


def _ang_diff(a, b):
    return np.abs(np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b)))))


def test_rotvec_and_pose_vector_round_trip():
    rng = np.random.default_rng(1)
    for _ in range(200):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0, math.pi)
        r = axis * angle
        R = rotvec_to_matrix(r)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.allclose(rotvec_to_matrix(matrix_to_rotvec(R)), R, atol=1e-9)
        pose = np.concatenate([rng.uniform(-1, 1, 3), r])
        T = pose_vector_to_T(pose)
        assert np.allclose(pose_vector_to_T(T_to_pose_vector(T)), T, atol=1e-9)
    # near pi the axis is still recovered (sign free)
    R = rotvec_to_matrix(np.array([0.0, 0.0, math.pi - 1e-9]))
    assert np.allclose(rotvec_to_matrix(matrix_to_rotvec(R)), R, atol=1e-8)
    with pytest.raises(PoseError):
        pose_vector_to_T(np.zeros(5))
    with pytest.raises(PoseError, match="rotation"):
        check_transform(np.diag([1.0, 1.0, -1.0, 1.0]))


def test_interpolate_pose_endpoints_and_midpoint():
    Ta = pose_vector_to_T(np.array([0.1, 0.2, 0.3, 0.0, 0.0, 0.0]))
    Tb = pose_vector_to_T(np.array([0.5, 0.2, 0.3, 0.0, 0.0, 1.0]))
    assert np.allclose(interpolate_pose(Ta, Tb, 0.0), Ta)
    assert np.allclose(interpolate_pose(Ta, Tb, 1.0), Tb)
    Tm = interpolate_pose(Ta, Tb, 0.5)
    assert np.allclose(Tm[:3, 3], [0.3, 0.2, 0.3])
    assert rotation_angle_rad(Ta[:3, :3], Tm[:3, :3]) == pytest.approx(0.5)


def test_fk_matches_ur_analytic_ik_and_batches():
    rng = np.random.default_rng(2)
    q = _rand_q(rng, 300)
    T = fk_flange(q)
    assert T.shape == (300, 4, 4)
    ref = np.stack([ur10e.forward_kinematics(*qi) for qi in q])
    assert np.abs(T - ref).max() < 1e-12
    T_tcp = fk(q[:5].reshape(5, 1, 6), T_FT)
    assert T_tcp.shape == (5, 1, 4, 4)
    ref_tcp = np.stack([ur10e.forward_kinematics_with_tcp(*qi, T_FT) for qi in q[:5]])
    assert np.abs(T_tcp[:, 0] - ref_tcp).max() < 1e-12
    # the TCP is 0.160 m along the flange z axis
    assert np.allclose(T_tcp[:, 0, :3, 3], T[:5, :3, 3] + 0.160 * T[:5, :3, 2])
    with pytest.raises(KinematicsError):
        fk(np.zeros(5))


def test_jacobian_matches_finite_differences():
    rng = np.random.default_rng(3)
    for q in _rand_q(rng, 20):
        J = jacobian(q, T_FT)
        eps = 1e-6
        for j in range(6):
            dq = np.zeros(6)
            dq[j] = eps
            Tp, Tm = fk(q + dq, T_FT), fk(q - dq, T_FT)
            v = (Tp[:3, 3] - Tm[:3, 3]) / (2 * eps)
            W = (Tp[:3, :3] - Tm[:3, :3]) / (2 * eps) @ fk(q, T_FT)[:3, :3].T
            w = np.array([W[2, 1], W[0, 2], W[1, 0]])
            assert np.allclose(J[:3, j], v, atol=1e-7)
            assert np.allclose(J[3:, j], w, atol=1e-7)


def test_ik_round_trip_and_contains_original():
    rng = np.random.default_rng(4)
    q = _rand_q(rng, 2000)
    T = fk(q, T_FT)
    for i in range(len(q)):
        sols = ik(T[i], T_FT)
        assert 1 <= len(sols) <= 8
        Q = np.stack([s.q_rad for s in sols])
        err = np.linalg.norm(fk(Q, T_FT)[:, :3, 3] - T[i, :3, 3], axis=1)
        assert err.max() <= 1e-9
        assert _ang_diff(Q, q[i]).max(axis=1).min() < 1e-7
        flags = {(s.shoulder, s.wrist, s.elbow) for s in sols}
        assert len(flags) == len(sols)  # one solution per branch
        # selecting from the original's own neighbourhood returns the original exactly (random
        # joints put the elbow anywhere: the table rule off)
        assert np.allclose(select_nearest(sols, q[i], min_link_height_m=None), q[i], atol=1e-7)


def test_ik_cross_check_against_ur_analytic_ik():
    rng = np.random.default_rng(5)
    for q in _rand_q(rng, 300):
        T = fk_flange(q)
        ours = np.stack([s.q_rad for s in ik_flange(T)])
        theirs = ur10e.inverse_kinematics(T)
        assert len(theirs) == len(ours)
        for t in theirs:  # every reference solution is one of ours (mod 2pi)
            assert _ang_diff(ours, t).max(axis=1).min() < 1e-6


def test_unreachable_targets_give_no_solution():
    T = np.eye(4)
    T[:3, 3] = [2.0, 0.0, 0.5]
    assert ik(T, T_FT) == []
    T[:3, 3] = [0.0, 0.0, 3.0]
    assert ik(T) == []
    assert ik_nearest(T, np.zeros(6), T_FT) is None
    # flange on the shoulder axis: the wrist point is closer than d4 to it
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 0.5]
    assert ik_flange(T) == []
    with pytest.raises(IKError):
        ik(np.eye(3))
    bad = np.eye(4)
    bad[0, 3] = np.nan
    with pytest.raises(IKError):
        ik(bad)


def test_select_nearest_uses_2pi_shifts_and_limits():
    q_true = np.array([3.0, -1.0, 1.2, -1.5, -1.5, 3.0])
    sols = ik(fk(q_true, T_FT), T_FT)
    # current near q - 2pi on joints 0 and 5: the shifted copies are chosen (within +-2pi)
    q_cur = q_true + np.array([-2 * math.pi, 0, 0, 0, 0, -2 * math.pi]) + 0.01
    q = select_nearest(sols, q_cur)
    assert np.allclose(q, q_true + [-2 * math.pi, 0, 0, 0, 0, -2 * math.pi], atol=1e-7)
    # +2pi on joint 0 would leave the limits: the unshifted value is kept
    q = select_nearest(sols, q_true + [2 * math.pi, 0, 0, 0, 0, 0])
    assert np.allclose(q, q_true, atol=1e-7)
    # limits forbidding that branch's elbow sign force another solution
    lim = JOINT_LIMITS_RAD.copy()
    lim[2] = [-math.pi, 0.0]
    q2 = select_nearest(sols, q_true, lim)
    assert q2 is not None and q2[2] <= 0.0 and within_limits(q2, lim)
    assert np.allclose(fk(q2, T_FT), fk(q_true, T_FT), atol=1e-9)
    # limits no solution satisfies -> None
    q3s = np.array([s.q_rad[2] for s in sols])
    grid = np.linspace(-3.0, 3.0, 601)
    c = grid[np.argmax(np.abs(grid[:, None] - q3s[None]).min(axis=1))]
    lim[2] = [c - 0.005, c + 0.005]  # an elbow window no solution falls in
    assert select_nearest(sols, q_true, lim) is None
    assert select_nearest([], q_true) is None
    best = nearest_solution(sols, q_true)
    assert best is not None and best.elbow == 1
    with pytest.raises(IKError):
        select_nearest(sols, np.zeros(5))


def test_the_nearest_solution_never_puts_the_arm_through_the_table():
    """From the home pose the joint-space nearest solution for a low grasp at (0.4, 0) m is
    the elbow-down branch (elbow 0.28 m under the table top); the default rule picks the
    elbow-up one, and every chosen solution keeps the elbow and wrists above the table."""
    T = np.eye(4)
    T[:3, :3] = np.diag([1.0, -1.0, -1.0])  # tool pointing down
    T[:3, 3] = [0.4, 0.0, 0.015]
    sols = ik(T, T_FT)
    raw = select_nearest(sols, HOME_Q_RAD, min_link_height_m=None)
    assert link_heights_m(raw).min() < 0.0  # the branch the rule is for
    q = ik_nearest(T, HOME_Q_RAD, T_FT)
    assert q is not None and link_heights_m(q).min() >= MIN_LINK_HEIGHT_M
    assert np.allclose(fk(q, T_FT), T, atol=1e-9)
    rng = np.random.default_rng(9)
    for p in rng.uniform([0.35, -0.45, 0.0], [0.95, 0.45, 0.3], (50, 3)):
        T[:3, 3] = p
        q = ik_nearest(T, HOME_Q_RAD, T_FT)
        assert q is None or link_heights_m(q).min() >= MIN_LINK_HEIGHT_M


def test_wrist_singularity_uses_hint():
    q = np.array([0.5, -1.2, 1.4, -0.7, 0.0, 0.9])  # q5 = 0: only q4 + q6 matters
    T = fk(q, T_FT)
    for hint in (0.0, 0.9, -2.0):
        sols = ik(T, T_FT, q6_hint_rad=hint)
        assert sols
        Q = np.stack([s.q_rad for s in sols])
        assert np.abs(fk(Q, T_FT) - T).max() < 1e-9
    q_near = ik_nearest(T, q, T_FT)
    assert np.allclose(q_near, q, atol=1e-7)


def test_gripper_spec():
    assert DEFAULT_GRIPPER.stroke_m == 0.085
    assert np.allclose(DEFAULT_GRIPPER.T_flange_tcp[:3, 3], [0, 0, 0.160])
    assert DEFAULT_GRIPPER.clamp_opening(0.2) == 0.085
    with pytest.raises(GripperSpecError, match="stroke_m"):
        GripperSpec(stroke_m=-0.01)
    assert rot_x(0.3).shape == (3, 3)
