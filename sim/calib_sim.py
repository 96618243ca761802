"""Hand-eye calibration validated in sim: a rendered ChArUco board, a solve, the true mount.

- eye_in_hand: the board lies on the table; the scene's wrist camera photographs it from N
  robot poses; the solve must recover the camera mount ``T_flange_cam`` of the MuJoCo model.
- eye_to_hand: the board is bolted to the flange (beyond the fingertips, facing out); a fixed
  camera photographs it from N robot poses; the solve must recover ``T_base_cam``.

The scene is ``sim.calib_scene`` (not ``sim.world``). Poses are sampled around the board and
kept only if reachable, inside the safety envelope and showing >= 80% of the board. Robot poses
fed to the solver are the DH forward kinematics of the joints, as a real controller reports
them. ``triangulang calib-sim`` prints the errors of every method and of the chosen one.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np

from manipulation.calibration import (
    HandEyeCalibration,
    calibration_from_solution,
    solve_hand_eye,
)
from manipulation.charuco import detect_board, estimate_board_pose
from manipulation.ik import ik_flange, nearest_solution
from manipulation.kinematics import fk_flange
from manipulation.safety import SafetyConfig, SafetyViolation, check_joint_target
from manipulation.transforms import invert_T, make_T, pose_error, rot_x, rot_z
from sim.calib_scene import CalibScene, CalibSimConfig, CalibSimError
from sim.cameras import look_at_rotation


def _reachable_q(T_base_flange: np.ndarray, q_ref: np.ndarray, safety: SafetyConfig):
    sol = nearest_solution(ik_flange(T_base_flange, float(q_ref[5])), q_ref, safety.limits)
    if sol is None:
        return None
    try:
        check_joint_target(sol.q_rad, safety)
    except SafetyViolation:
        return None
    return sol.q_rad


def _board_seen(scene: CalibScene, q: np.ndarray, min_fraction: float) -> bool:
    """The board is detected with >= min_fraction of its corners (not cut off or occluded)."""
    from manipulation.charuco import BoardNotFoundError

    scene.set_q(q)
    rgb, _ = scene.render()
    need = max(6, int(math.ceil(min_fraction * scene.cfg.board.n_corners)))
    try:
        detect_board(rgb, scene.cfg.board, min_corners=need)
    except BoardNotFoundError:
        return False
    return True


def sample_poses(
    scene: CalibScene, rng: np.random.Generator, n: int, min_fraction: float = 0.8
) -> list[np.ndarray]:
    """n reachable, safe joint poses whose calibration camera sees >= min_fraction of the board
    corners (rejection sampling around the board; poses are aimed with a rounded wrist mount,
    the CAD-level knowledge a user has, not the exact answer)."""
    from sim import robot_model as rm

    cfg, safety, out = scene.cfg, SafetyConfig(), []
    home = np.asarray(rm.HOME_Q_RAD, float)
    scene.set_q(home)
    T_fc_nominal = invert_T(scene.T_world_flange_site()) @ scene.T_world_cam()
    if scene.mode == "eye_in_hand":
        T_fc_nominal = np.round(T_fc_nominal, 3)  # CAD-level knowledge, not the exact answer
    sx, sy = cfg.board.size_m
    centre = (scene.T_fixed_board @ np.array([sx / 2, sy / 2, 0.0, 1.0]))[:3]
    for _ in range(50 * n):
        if len(out) == n:
            break
        if scene.mode == "eye_in_hand":
            tilt = math.radians(rng.uniform(0.3, 1.0) * cfg.max_tilt_deg)
            az = rng.uniform(-math.pi, math.pi)
            d = rng.uniform(*cfg.shot_dist_m)
            eye = centre + d * np.array(
                [math.sin(tilt) * math.cos(az), math.sin(tilt) * math.sin(az), math.cos(tilt)]
            )
            look = centre + rng.normal(0.0, 0.02, 3) * [1, 1, 0]
            R = look_at_rotation(eye, look) @ rot_z(rng.uniform(-0.6, 0.6))[:3, :3]
            T_base_flange = make_T(R, eye) @ invert_T(T_fc_nominal)
        else:
            c = np.asarray(cfg.fixed_cam_look_m) + rng.uniform(-1, 1, 3) * cfg.board_region_m
            z = np.asarray(cfg.fixed_cam_pos_m) - c  # flange +z towards the camera
            z /= np.linalg.norm(z)
            tilt = rot_x(rng.uniform(-0.45, 0.45))[:3, :3] @ _rot_y3(rng.uniform(-0.45, 0.45))
            R = look_at_rotation(np.zeros(3), z) @ tilt @ rot_z(rng.uniform(-0.8, 0.8))[:3, :3]
            T_base_flange = make_T(R, c - cfg.board_on_flange_m * R[:, 2])
        q = _reachable_q(T_base_flange, home, safety)
        if q is not None and _board_seen(scene, q, min_fraction):
            out.append(q)
    if len(out) < n:
        raise CalibSimError(
            f"{scene.mode}: found only {len(out)} of {n} reachable, safe poses from which the "
            f"{scene.camera!r} camera sees >= {min_fraction:.0%} of the board at "
            f"{cfg.width}x{cfg.height} (too low a resolution?)"
        )
    return out


def _rot_y3(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


class ModeReport(NamedTuple):
    """One validated solve: errors of the chosen method vs the true mount [mm], [deg];
    per_method: {method: (trans_err_mm, rot_err_deg)}; fk_site_mm: max |DH FK - MuJoCo flange
    site| over the shots [mm]; seconds: render + solve wall time [s]."""

    mode: str
    calibration: HandEyeCalibration
    trans_err_mm: float
    rot_err_deg: float
    per_method: dict[str, tuple[float, float]]
    n_shots: int
    fk_site_mm: float
    seconds: float


def run_mode(mode: str, cfg: CalibSimConfig | None = None) -> ModeReport:
    """Render cfg.n_poses shots, solve, compare with the truth of the model."""
    cfg = CalibSimConfig() if cfg is None else cfg
    t0 = time.perf_counter()
    scene = CalibScene(mode, cfg)
    try:
        qs = sample_poses(scene, np.random.default_rng(cfg.seed), cfg.n_poses)
        images, flanges, truths, fk_err = [], [], [], 0.0
        K = None
        noise = np.random.default_rng(cfg.seed + 1)
        for q in qs:
            scene.set_q(q)
            rgb, K = scene.render()
            if cfg.pixel_noise > 0:
                rgb = (rgb + noise.normal(0.0, cfg.pixel_noise, rgb.shape)).clip(0, 255)
                rgb = rgb.astype(np.uint8)
            images.append(rgb)
            fk_err = max(
                fk_err,
                float(np.linalg.norm(fk_flange(q)[:3, 3] - scene.T_world_flange_site()[:3, 3])),
            )
            T = fk_flange(q + noise.normal(0.0, math.radians(cfg.joint_noise_deg), 6))
            flanges.append(T)
            truths.append(scene.true_mount())
        dets = [detect_board(im, cfg.board, name=f"shot {i}") for i, im in enumerate(images)]
        poses = [estimate_board_pose(d, K, None, cfg.board).T_cam_board for d in dets]
        sol = solve_hand_eye(mode, flanges, poses, detections=dets, K=K)
        cal = calibration_from_solution(
            sol,
            mode,
            scene.camera,
            len(dets),
            K=K,
            image_size=(cfg.width, cfg.height),
            board=cfg.board,
            meta={"source": "sim.calib_sim", "seed": cfg.seed},
        )
    finally:
        scene.close()
    truth = truths[0]
    dt, dr = pose_error(sol.X, truth)
    per = {}
    for name, (_, x) in sol.per_method.items():
        e = pose_error(x, truth)
        per[name] = (e[0] * 1000.0, math.degrees(e[1]))
    return ModeReport(
        mode,
        cal,
        dt * 1000.0,
        math.degrees(dr),
        per,
        cal.n_views,
        fk_err * 1000.0,
        time.perf_counter() - t0,
    )
