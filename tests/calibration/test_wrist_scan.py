"""Wrist-camera scans: safety-checked moves, and every view posed in the robot base frame."""

import numpy as np
import pytest

from manipulation.backends.base import RobotBackend, RobotState
from manipulation.calibration import HandEyeCalibration
from manipulation.gripper import T_flange_tcp_from_offset
from manipulation.ik import ik_nearest
from manipulation.kinematics import fk, fk_flange, home_q_rad
from manipulation.robot_body import body_capsules
from manipulation.safety import SafetyViolation
from manipulation.transforms import make_T, rot_z
from manipulation.wrist_scan import ScanError, wrist_scan
from perception.cameras.base import Camera, Frame

X = make_T(rot_z(0.05)[:3, :3], [0.05, 0.0, 0.075])


class RecordingBackend(RobotBackend):
    """Reaches every joint goal exactly, with a small fixed encoder offset (measured != sent)."""

    def __init__(self, q0):
        self.q, self.moves, self.offset = np.array(q0, float), [], np.full(6, 1e-4)

    def connect(self):
        pass

    def disconnect(self):
        pass

    @property
    def is_connected(self):
        return True

    def get_state(self):
        return RobotState(self.q.copy(), np.zeros(6), np.eye(4), 0.085)

    def move_joints(self, q_rad, speed_rad_s, accel_rad_s2):
        self.moves.append((np.array(q_rad), speed_rad_s))
        self.q = np.array(q_rad) + self.offset

    def move_linear(self, T_base_tcp, speed_m_s, accel_m_s2):
        raise AssertionError("a scan makes joint moves only")

    def set_gripper(self, opening_m, speed_m_s=0.1, force_n=60.0):
        return False

    def stop(self):
        pass


class CountingCamera(Camera):
    def __init__(self, name="wrist"):
        super().__init__(name)
        self.reads = 0

    @property
    def K(self):
        return np.array([[100.0, 0, 31.5], [0, 100.0, 23.5], [0, 0, 1]])

    def connect(self):
        pass

    def read(self):
        self.reads += 1
        return Frame(np.full((48, 64, 3), self.reads, np.uint8))


def _poses():
    q0 = home_q_rad()
    return [
        q0 + d for d in (np.array([0.1, 0, 0, 0, 0, 0]), np.array([0, 0.05, -0.05, 0.1, 0, 0.2]))
    ]


def test_scan_poses_views_with_measured_joints():
    backend, cam = RecordingBackend(home_q_rad()), CountingCamera()
    cal = HandEyeCalibration("eye_in_hand", "wrist", T_flange_cam=X)
    cap = wrist_scan(backend, _poses(), cam, cal, settle_s=0.0)
    assert cap.frame == "base" and cap.names == ["wrist_0", "wrist_1"]
    assert len(backend.moves) == 2 and cam.reads == 2
    for v, q in zip(cap.views, cap.meta["q_rad"], strict=True):
        np.testing.assert_allclose(v.T_world_cam, fk_flange(np.array(q)) @ X)
        assert v.keep_out == body_capsules(np.array(q))  # the arm as it stood for this view
    np.testing.assert_allclose(cap.meta["q_rad"][0], _poses()[0] + 1e-4)
    assert cap.meta["rig"] == "wrist"  # the Localizer's moving-camera presence threshold


def test_unsafe_scan_moves_nothing():
    backend, cam = RecordingBackend(home_q_rad()), CountingCamera()
    cal = HandEyeCalibration("eye_in_hand", "wrist", T_flange_cam=X)
    T = fk(home_q_rad(), T_flange_tcp_from_offset(0.16))
    T[2, 3] = -0.01  # fingertips under the table top
    low = ik_nearest(T, home_q_rad(), T_flange_tcp_from_offset(0.16))
    with pytest.raises(SafetyViolation, match="joint target: TCP z = -0.0100"):
        wrist_scan(backend, [_poses()[0], low], cam, cal, settle_s=0.0)
    assert backend.moves == [] and cam.reads == 0


def test_scan_input_errors():
    backend, cam = RecordingBackend(home_q_rad()), CountingCamera()
    fixed = HandEyeCalibration("eye_to_hand", "wrist", T_base_cam=np.eye(4))
    with pytest.raises(ScanError, match="needs an eye_in_hand"):
        wrist_scan(backend, _poses(), cam, fixed)
    other = HandEyeCalibration("eye_in_hand", "left_wrist", T_flange_cam=X)
    with pytest.raises(ScanError, match="'left_wrist'"):
        wrist_scan(backend, _poses(), cam, other)
    cal = HandEyeCalibration("eye_in_hand", "wrist", T_flange_cam=X)
    with pytest.raises(ScanError, match=r"\(N >= 1, 6\)"):
        wrist_scan(backend, np.zeros((2, 5)), cam, cal)


def test_scan_on_the_sim_backend_matches_the_rendered_wrist_camera():
    """Base frame = world: a scan on SimBackend, posed with the model's true mount, gives the
    pose the world reports for its wrist camera."""
    from sim.backend import SimBackend
    from sim.scene_yaml import load_scene
    from sim.world import World

    world = World(load_scene(None).with_objects(()))
    try:
        cal = HandEyeCalibration("eye_in_hand", "wrist", T_flange_cam=world.T_flange_cam("wrist"))

        class WorldWristCamera(CountingCamera):
            def read(self):
                return Frame(world.render(["wrist"])[0].rgb)

        with SimBackend(world) as backend:
            cap = wrist_scan(backend, _poses()[:1], WorldWristCamera(), cal, settle_s=0.0)
        rendered = world.render(["wrist"])[0]
        np.testing.assert_allclose(cap[0].T_world_cam, rendered.T_world_cam, atol=2e-4)
        assert not world.warnings()
    finally:
        world.close()
