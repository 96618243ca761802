"""UR10e forward kinematics and geometric Jacobian from the official DH model, batched.

Frames: ``base`` is the DH base frame (= world frame of the project, z up); ``flange`` is the
DH frame 6 (tool flange); ``tcp`` is ``flange @ T_flange_tcp``. Units: metres, radians.
Every function accepts joint arrays of shape (..., 6) and returns matching leading dims.
"""

from __future__ import annotations

import math

import numpy as np

JOINT_NAMES = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)

# Official UR10e DH parameters [m, rad].
D1, A2, A3, D4, D5, D6 = 0.1807, -0.6127, -0.57155, 0.17415, 0.11985, 0.11655
DH_A_M = np.array([0.0, A2, A3, 0.0, 0.0, 0.0])
DH_D_M = np.array([D1, 0.0, 0.0, D4, D5, D6])
DH_ALPHA_RAD = np.array([math.pi / 2, 0.0, 0.0, math.pi / 2, -math.pi / 2, 0.0])

# Joint position limits [rad]: +-2pi per the controller; the elbow is kept to +-pi because the
# forearm folds into the upper arm beyond that (the same choice as common UR simulation models).
JOINT_LOWER_RAD = np.array(
    [-2 * math.pi, -2 * math.pi, -math.pi, -2 * math.pi, -2 * math.pi, -2 * math.pi]
)
JOINT_UPPER_RAD = -JOINT_LOWER_RAD
JOINT_LIMITS_RAD = np.stack([JOINT_LOWER_RAD, JOINT_UPPER_RAD], axis=1)  # (6, 2)
# Rated joint speeds [rad/s]: 120 deg/s base and shoulder, 180 deg/s elbow and wrists.
JOINT_MAX_SPEED_RAD_S = np.deg2rad([120.0, 120.0, 180.0, 180.0, 180.0, 180.0])

# Reach of the wrist centre from the shoulder axis: |a2| + |a3| (the elbow fully stretched).
REACH_M = abs(A2) + abs(A3)
# The home pose [rad]: the arm model's ``home`` keyframe (scenes/robots/ur10e/ur10e.xml; a test
# checks they agree), where the sim, the emulator and a real-robot dry run start. Read-only.
HOME_Q_RAD = np.array([2.7858, -1.9337, 2.0687, -1.7058, -1.5708, 1.2150])
HOME_Q_RAD.setflags(write=False)


# The arm's own links above the table (z = 0): the origins of the DH frames of the elbow and
# the three wrist joints (frames 2-5; frame 1 is the shoulder on the base, 6 the flange, which
# the TCP rules cover). 6 cm: about the radius of the UR10e's elbow and wrist housings.
ARM_LINK_FRAMES = (2, 3, 4, 5)
MIN_LINK_HEIGHT_M = 0.06


class KinematicsError(ValueError):
    """Bad joint array or transform passed to kinematics."""


def check_q(q: np.ndarray, name: str = "q_rad") -> np.ndarray:
    """Validate joints (..., 6) [rad] and return them as float64."""
    q = np.asarray(q, dtype=float)
    if q.ndim == 0 or q.shape[-1] != 6:
        raise KinematicsError(f"{name} must have shape (..., 6), got {q.shape}")
    if not np.all(np.isfinite(q)):
        raise KinematicsError(f"{name} has non-finite entries")
    return q


def dh_transforms(q: np.ndarray) -> np.ndarray:
    """Per-joint DH transforms A_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i): (..., 6, 4, 4)."""
    q = check_q(q)
    c, s = np.cos(q), np.sin(q)
    ca, sa = np.cos(DH_ALPHA_RAD), np.sin(DH_ALPHA_RAD)
    A = np.zeros(q.shape + (4, 4))
    A[..., 0, 0] = c
    A[..., 0, 1] = -s * ca
    A[..., 0, 2] = s * sa
    A[..., 0, 3] = DH_A_M * c
    A[..., 1, 0] = s
    A[..., 1, 1] = c * ca
    A[..., 1, 2] = -c * sa
    A[..., 1, 3] = DH_A_M * s
    A[..., 2, 1] = sa
    A[..., 2, 2] = ca
    A[..., 2, 3] = DH_D_M
    A[..., 3, 3] = 1.0
    return A


def joint_frames(q: np.ndarray) -> np.ndarray:
    """Cumulative frames T_base_i for i = 0..6 (frame 0 = base): (..., 7, 4, 4)."""
    A = dh_transforms(q)
    frames = np.empty(A.shape[:-3] + (7, 4, 4))
    frames[..., 0, :, :] = np.eye(4)
    for i in range(6):
        frames[..., i + 1, :, :] = frames[..., i, :, :] @ A[..., i, :, :]
    return frames


def link_heights_m(q: np.ndarray) -> np.ndarray:
    """Heights above the table [m] of the elbow and wrist frames (ARM_LINK_FRAMES) of joints
    q (..., 6) [rad]: (..., 4)."""
    return joint_frames(q)[..., ARM_LINK_FRAMES, 2, 3]


def fk_flange(q: np.ndarray) -> np.ndarray:
    """T_base_flange (..., 4, 4) for joints q (..., 6) [rad]."""
    return joint_frames(q)[..., 6, :, :]


def fk(q: np.ndarray, T_flange_tcp: np.ndarray | None = None) -> np.ndarray:
    """T_base_tcp (..., 4, 4) for joints q (..., 6) [rad]; T_flange_tcp (4, 4), None = flange."""
    T = fk_flange(q)
    if T_flange_tcp is None:
        return T
    return T @ _check_tcp(T_flange_tcp)


def jacobian(q: np.ndarray, T_flange_tcp: np.ndarray | None = None) -> np.ndarray:
    """Geometric Jacobian at the TCP in the base frame: (..., 6, 6).

    Rows 0-2 map joint rates [rad/s] to TCP linear velocity [m/s], rows 3-5 to angular
    velocity [rad/s]; both expressed in the base frame (MuJoCo's mj_jacSite convention).
    """
    frames = joint_frames(q)
    T_tcp = frames[..., 6, :, :]
    if T_flange_tcp is not None:
        T_tcp = T_tcp @ _check_tcp(T_flange_tcp)
    z = frames[..., :6, :3, 2]  # joint i+1 axis is z of frame i: (..., 6, 3)
    o = frames[..., :6, :3, 3]
    p = T_tcp[..., None, :3, 3]
    J = np.empty(z.shape[:-2] + (6, 6))
    J[..., :3, :] = np.swapaxes(np.cross(z, p - o), -1, -2)
    J[..., 3:, :] = np.swapaxes(z, -1, -2)
    return J


def within_limits(q: np.ndarray, limits_rad: np.ndarray = JOINT_LIMITS_RAD) -> np.ndarray:
    """Boolean (...,): every joint inside [lower, upper] (limits (6, 2) [rad])."""
    q = check_q(q)
    return np.all((q >= limits_rad[:, 0]) & (q <= limits_rad[:, 1]), axis=-1)


def _check_tcp(T_flange_tcp: np.ndarray) -> np.ndarray:
    T = np.asarray(T_flange_tcp, dtype=float)
    if T.shape != (4, 4):
        raise KinematicsError(f"T_flange_tcp must have shape (4, 4), got {T.shape}")
    return T


def home_q_rad() -> np.ndarray:
    """A writable copy of HOME_Q_RAD (6,) [rad]."""
    return HOME_Q_RAD.copy()
