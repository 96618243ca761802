"""The real-camera calibration command: recorded shots, and robot-driven shots (confirmed)."""

import argparse
import io
import json
import math

import numpy as np

from manipulation import robot_session
from manipulation.calibration import HandEyeCalibration
from manipulation.calibration_shots import save_shots
from manipulation.charuco import (
    BoardNotFoundError,
    CharucoBoardSpec,
    detect_board,
    render_board_view,
)
from manipulation.cli import calibrate as calibrate_cli
from manipulation.kinematics import fk_flange, home_q_rad
from manipulation.transforms import invert_T, make_T, pose_error, rot_x, rot_z

K = np.array([[600.0, 0.0, 319.5], [0.0, 600.0, 239.5], [0.0, 0.0, 1.0]])
SPEC = CharucoBoardSpec()
X = make_T((rot_z(0.1) @ rot_x(0.03))[:3, :3], [0.052, 0.0, 0.075])  # true T_flange_cam


def _board_under_home_camera() -> np.ndarray:
    """T_base_board: the board centred under the camera at home, printed side up."""
    sx, sy = SPEC.size_m
    c = (fk_flange(home_q_rad()) @ X)[:3, 3]
    R = rot_x(math.pi)[:3, :3]
    return make_T(R, np.array([c[0], c[1], 0.0]) - R @ np.array([sx / 2, sy / 2, 0.0]))


Z = _board_under_home_camera()


def shots(n, seed=0):
    """Joint poses near home (wrists tilted) whose camera sees the board, and the images."""
    rng = np.random.default_rng(seed)
    qs, imgs = [], []
    while len(qs) < n:
        q = home_q_rad() + rng.uniform(-1, 1, 6) * np.array([0.15, 0.1, 0.1, 0.35, 0.35, 0.8])
        T_cam_board = invert_T(fk_flange(q) @ X) @ Z
        img = render_board_view(SPEC, K, T_cam_board, (640, 480))
        try:
            if len(detect_board(img, SPEC).ids) < 0.6 * SPEC.n_corners:
                continue
        except BoardNotFoundError:
            continue
        qs.append(q)
        imgs.append(np.repeat(img[..., None], 3, 2))
    return qs, imgs


def _args(tmp_path, *extra):
    p = argparse.ArgumentParser()
    calibrate_cli.add_arguments(p)
    return p.parse_args(
        ["--mode", "eye_in_hand", "--camera", "wrist", "--out", str(tmp_path / "cal.json"), *extra]
    )


def test_recorded_shots_give_the_mount(tmp_path, capsys):
    qs, imgs = shots(8)
    save_shots(tmp_path / "shots", imgs, qs)
    (tmp_path / "k.json").write_text(json.dumps({"K": K.tolist(), "image_size": [640, 480]}))
    rc = calibrate_cli.run(
        _args(
            tmp_path,
            "--shots",
            str(tmp_path / "shots"),
            "--intrinsics",
            str(tmp_path / "k.json"),
            "--print-board",
            str(tmp_path / "b.png"),
        )
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "<- chosen" in out and (tmp_path / "b.png").exists()
    cal = HandEyeCalibration.load(tmp_path / "cal.json")
    dt, dr = pose_error(cal.T_flange_cam, X)
    assert dt < 1e-3 and math.degrees(dr) < 0.1 and cal.camera == "wrist"


def test_shots_errors(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert (
        calibrate_cli.run(_args(tmp_path, "--shots", str(tmp_path / "empty"), "--solve-intrinsics"))
        == 2
    )
    assert "no shots.json" in capsys.readouterr().out
    assert calibrate_cli.run(_args(tmp_path, "--shots", "x", "--host", "h")) == 2
    assert "exactly one of" in capsys.readouterr().out
    monkey_stdin = io.StringIO("yes\n")  # not a terminal
    import sys

    old, sys.stdin = sys.stdin, monkey_stdin
    try:
        assert calibrate_cli.run(_args(tmp_path, "--host", "h", "--execute")) == 2
    finally:
        sys.stdin = old
    assert "REFUSED" in capsys.readouterr().out


def test_robot_driven_shots_are_confirmed_recorded_and_solved(tmp_path, monkeypatch, capsys):
    import cv2

    from manipulation.backends.base import RobotBackend, RobotState

    qs, imgs = shots(6, seed=1)
    seq = tmp_path / "seq"
    seq.mkdir()
    for i, im in enumerate(imgs):
        cv2.imwrite(str(seq / f"f_{i:03d}.png"), im)
    (tmp_path / "poses.json").write_text(json.dumps([q.tolist() for q in qs]))

    class ExactBackend(RobotBackend):
        def __init__(self):
            self.q, self.moves = home_q_rad(), 0

        def connect(self):
            pass

        def disconnect(self):
            pass

        @property
        def is_connected(self):
            return True

        def get_state(self):
            from manipulation.kinematics import fk

            return RobotState(self.q.copy(), np.zeros(6), fk(self.q), 0.085)

        def move_joints(self, q_rad, speed_rad_s, accel_rad_s2):
            self.q, self.moves = np.array(q_rad), self.moves + 1

        def move_linear(self, *a):
            raise AssertionError

        def set_gripper(self, *a, **k):
            return False

        def stop(self):
            pass

    backend = ExactBackend()
    monkeypatch.setattr(calibrate_cli, "connect", lambda host: backend)
    monkeypatch.setattr(calibrate_cli, "interactive", lambda stdin=None: True)
    monkeypatch.setattr(robot_session, "interactive", lambda stdin=None: True)  # confirm()
    monkeypatch.setattr("builtins.input", lambda prompt: "yes")
    monkeypatch.setattr("time.sleep", lambda s: None)
    rc = calibrate_cli.run(
        _args(
            tmp_path,
            "--host",
            "h",
            "--poses",
            str(tmp_path / "poses.json"),
            "--source",
            str(seq / "f_%03d.png"),
            "--shots-out",
            str(tmp_path / "rec"),
            "--solve-intrinsics",
            "--execute",
        )
    )
    out = capsys.readouterr().out
    assert rc == 0, out
    assert backend.moves == 6 and len(list((tmp_path / "rec").glob("shot_*.png"))) == 6
    cal = HandEyeCalibration.load(tmp_path / "cal.json")
    assert pose_error(cal.T_flange_cam, X)[0] < 3e-3  # K solved from 6 views only
