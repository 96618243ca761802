"""Wrist-camera scans: move through joint poses (safety-checked), photograph, pose every view.

Each view's pose is ``T_base_cam = fk_flange(q_measured) @ T_flange_cam`` with the joints the
robot reports after the move (not the commanded ones), so the capture's frame is the robot base
frame ("base"). The eye-in-hand calibration supplies ``T_flange_cam``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from manipulation.backends.base import RobotBackend
from manipulation.calibration import HandEyeCalibration
from manipulation.kinematics import fk_flange
from manipulation.motion import JointMove, tcp_limited_joint_caps
from manipulation.robot_body import body_capsules
from manipulation.safety import SafetyConfig, check_plan
from perception.cameras.base import Camera, CameraError, Frame
from perception.capture import Capture, View


class ScanError(RuntimeError):
    """A scan could not be carried out (bad input, wrong calibration, camera failure)."""


class Shot(NamedTuple):
    """One stop of a robot-driven capture: q_rad (6,) the joints measured after the move
    [rad], T_base_flange (4, 4) their DH forward kinematics, frame the camera's frame."""

    q_rad: np.ndarray
    T_base_flange: np.ndarray
    frame: Frame


def collect_shots(
    backend: RobotBackend,
    q_poses_rad: Sequence[np.ndarray],
    camera: Camera,
    *,
    safety: SafetyConfig | None = None,
    speed_rad_s: float = 0.5,
    accel_rad_s2: float = 1.0,
    settle_s: float = 0.3,
    sleep: Callable[[float], None] = time.sleep,
) -> list[Shot]:
    """Visit every pose in q_poses_rad (N, 6) [rad]; one camera frame at each.

    The whole sequence of joint moves (caps lowered per move so the TCP keeps the envelope's
    speed caps) is validated against ``safety`` from the current joints before the first move:
    nothing moves if any pose or the path to it breaks a rule (``SafetyViolation``).
    settle_s: wait after each move before the shot [s] (vibration, camera latency).
    Used for wrist scans and for hand-eye calibration shots (either mode).
    """
    Q = np.asarray(q_poses_rad, dtype=float)
    if Q.ndim != 2 or Q.shape[1] != 6 or len(Q) == 0 or not np.all(np.isfinite(Q)):
        raise ScanError(f"q_poses_rad must be a finite (N >= 1, 6) array [rad], got {Q.shape}")
    if not (math.isfinite(settle_s) and 0.0 <= settle_s <= 10.0):
        raise ScanError(f"settle_s={settle_s} must be in [0, 10] s")
    safety = SafetyConfig() if safety is None else safety
    q_now = np.asarray(backend.get_state().q_rad, dtype=float)
    moves, q_prev = [], q_now
    for q in Q:
        v, a = tcp_limited_joint_caps(
            q_prev,
            q,
            speed_rad_s,
            accel_rad_s2,
            safety.T_flange_tcp,
            safety.max_tcp_speed_m_s,
            safety.max_tcp_accel_m_s2,
        )
        moves.append(JointMove(q, v, a))
        q_prev = q
    check_plan(moves, q_now, safety)  # the full sequence, before anything moves
    shots = []
    for i, move in enumerate(moves):
        backend.move_joints(np.asarray(move.q_goal_rad), move.speed_rad_s, move.accel_rad_s2)
        if settle_s > 0:
            sleep(settle_s)
        q = np.asarray(backend.get_state().q_rad, dtype=float)
        try:
            frame = camera.read()
        except CameraError as e:
            raise ScanError(f"shot {i}: {e}") from e
        shots.append(Shot(q, fk_flange(q), frame))
    return shots


def wrist_scan(
    backend: RobotBackend,
    q_poses_rad: Sequence[np.ndarray],
    camera: Camera,
    calibration: HandEyeCalibration,
    first_index: int = 0,
    **kw,
) -> Capture:
    """A capture from the wrist camera at every pose of q_poses_rad (see ``collect_shots`` for
    the safety check and the keyword options), each view posed in the base frame. The one scan
    of the real robot (``robot --scan``) and of the sim's wrist rig (a World camera).

    Views are named ``<camera>_<i>`` from i = first_index (a further round continues the
    numbering); ``meta["q_rad"]`` lists the measured joints of each, and each view's keep-out
    is the arm's body at them (manipulation.robot_body).
    """
    if calibration.mode != "eye_in_hand":
        raise ScanError(
            f"calibration of {calibration.camera!r} is {calibration.mode}; a wrist scan needs "
            "an eye_in_hand calibration (T_flange_cam)"
        )
    if calibration.camera != camera.name:
        raise ScanError(
            f"calibration is for camera {calibration.camera!r}, the scan uses {camera.name!r}"
        )
    shots = collect_shots(backend, q_poses_rad, camera, **kw)
    views = [
        View(
            f"{camera.name}_{first_index + i}",
            s.frame.rgb,
            s.frame.depth_m,
            camera.K,
            calibration.T_base_cam_at(s.T_base_flange),
            body_capsules(s.q_rad),  # what of the arm and gripper the view may see
        )
        for i, s in enumerate(shots)
    ]
    meta = {
        "source": "wrist_scan",
        "rig": "wrist",  # the Localizer's presence threshold calibrated for a moving camera
        "q_rad": [s.q_rad.tolist() for s in shots],
        "camera": camera.name,
    }
    return Capture(tuple(views), "base", meta)
