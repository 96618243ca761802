"""Capture rigs of an episode: the scene's fixed cameras, or the wrist camera moved by the arm.

Wrist rig: the robot moves the gripper camera through ``WRIST_VIEWPOINTS`` with the real
robot's scan (``manipulation.wrist_scan``: the joint path checked before the first move) and
renders one view at each. The view poses come from forward kinematics of the measured joints
and the mount calibration (``fk_flange(q) @ World.T_flange_cam``), not from the renderer's
ground truth.
"""

from __future__ import annotations

import numpy as np

from manipulation.calibration import HandEyeCalibration
from manipulation.look_again import camera_joints, scan_joints
from manipulation.robot_body import with_body_keep_out
from manipulation.safety import SafetyViolation
from manipulation.wrist_scan import ScanError, wrist_scan
from perception.capture import Capture
from sim.world import SimCapture
from sim.world_camera import WorldCamera

RIGS = ("fixed", "wrist")
# (camera position, look-at point) in the base frame [m]: around and above the pickable area
WRIST_VIEWPOINTS: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = (
    ((0.30, 0.00, 0.62), (0.68, 0.00, 0.0)),
    ((0.58, 0.42, 0.55), (0.66, 0.02, 0.0)),
    ((0.58, -0.42, 0.55), (0.66, -0.02, 0.0)),
    ((0.66, 0.00, 0.70), (0.66, 0.00, 0.0)),
)
WRIST_SPEED_RAD_S = 1.0
WRIST_ACCEL_RAD_S2 = 1.4


class RigError(RuntimeError):
    """A rig viewpoint cannot be reached or was refused by the safety envelope."""


def capture_fixed(world):
    """SimCapture of the scene's fixed cameras (renderer poses = the rig's calibration), each
    view's keep-out the arm's body at its measured joints (world frame = base frame)."""
    sc = world.capture_with_masks(world.fixed_camera_names)
    if not world.has_robot:
        return sc
    q = world.arm_q()
    return sc._replace(capture=with_body_keep_out(sc.capture, [q] * len(sc.capture.views)))


def reachable_viewpoints(world, viewpoints, q_start: np.ndarray, camera: str = "wrist"):
    """The viewpoints the wrist camera can reach (IK from the previous one), in order."""
    return [vp for vp, _ in scan_joints(viewpoints, q_start, world.T_flange_cam(camera))]


def _wrist_q(world, p_cam, target, q_now: np.ndarray, T_flange_cam: np.ndarray):
    """Joints (6,) that put the wrist camera at p_cam looking at target (None: unreachable)."""
    return camera_joints(p_cam, target, q_now, T_flange_cam)


def capture_wrist(world, backend, viewpoints=WRIST_VIEWPOINTS, camera: str = "wrist",
                  first_index: int = 0):  # fmt: skip
    """Move the wrist camera through ``viewpoints`` and capture a view at each (SimCapture):
    ``manipulation.wrist_scan.wrist_scan``, the real robot's scan, with the World's camera
    behind the camera seam and the mount calibration as its eye-in-hand file. The views are
    named ``<camera>_<k>`` from k = first_index (a second round continues the numbering).

    Raises RigError when a viewpoint is unreachable or the sequence is unsafe: the whole joint
    path is checked before the first move, so then nothing moves.
    """
    T_fc = world.T_flange_cam(camera)  # the mount calibration (constant)
    q = np.asarray(backend.get_state().q_rad, float)
    poses = []
    for k, (p, target) in enumerate(viewpoints):
        q = _wrist_q(world, p, target, q, T_fc)
        if q is None:
            raise RigError(f"wrist viewpoint {k} at {list(p)} m is out of reach")
        poses.append(q)
    cam = WorldCamera(world, camera)
    cal = HandEyeCalibration("eye_in_hand", camera, T_flange_cam=T_fc)
    try:
        with cam:
            cap = wrist_scan(backend, poses, cam, cal, first_index, safety=backend.safety,
                             speed_rad_s=WRIST_SPEED_RAD_S, accel_rad_s2=WRIST_ACCEL_RAD_S2,
                             settle_s=0.0)  # fmt: skip
    except SafetyViolation as e:
        raise RigError(f"wrist viewpoints refused: {e}") from e
    except ScanError as e:
        raise RigError(f"wrist scan: {e}") from e
    meta = {
        **cap.meta,
        "scene": world.config.name,
        "seed": world.seed,
        "instance_ids": {str(i): n for i, n in world.id_to_name.items()},
        "objects": [s.to_json() for s in world.object_states()],
    }
    masks = {v.name: m for v, m in zip(cap.views, cam.masks, strict=True)}
    return SimCapture(Capture(cap.views, "world", meta), masks, dict(world.id_to_name))
