"""The MuJoCo scene of the hand-eye validation: the table scene with a textured ChArUco board.

The default table scene without objects (``sim.arena.build_arena``), its wrist camera, a fixed
calibration camera, and the board: on the table (eye_in_hand) or bolted to the flange beyond
the fingertips, facing out (eye_to_hand). Compiled with MjSpec; rendered with
``sim.cameras.RendererPool`` at joint angles set directly (kinematics only: shots are static).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np

from manipulation.charuco import CharucoBoardSpec
from manipulation.hand_eye import MODES
from manipulation.transforms import invert_T, make_T, quat_to_matrix, rot_x, rot_z
from sim import robot_model as rm
from sim.arena import build_arena
from sim.cameras import CameraSpec, RendererPool, T_world_cam_from_mj, mat_to_quat
from sim.objects import load_vocabulary
from sim.scene_yaml import load_scene

FIXED_CAMERA = "calib_fixed"


class CalibSimError(RuntimeError):
    """The validation could not run (no usable poses)."""


_BOARD_THICKNESS_M = 0.002


@dataclass(frozen=True)
class CalibSimConfig:
    """width, height: render size [px]; n_poses: shots per mode; seed: pose sampling.

    board_xy_m / board_yaw_deg: board centre on the table (eye_in_hand) [m], [deg];
    shot_dist_m: wrist camera to board centre [m]; max_tilt_deg: view direction off vertical;
    fixed_cam_pos_m / fixed_cam_look_m: the eye-to-hand camera [m]; fixed_fovy_deg [deg];
    board_on_flange_m: board centre along flange +z (eye_to_hand) [m];
    board_region_m: half extents of the box around fixed_cam_look_m that the board centre
    visits (eye_to_hand) [m]. pixel_noise: std of Gaussian noise added to the images [grey
    levels]; joint_noise_deg: std of the error added to the joints the solver is told [deg]
    (encoder error; the UR10e's repeatability is about 0.05 mm)."""

    board: CharucoBoardSpec = field(default_factory=CharucoBoardSpec)
    width: int = 640
    height: int = 480
    n_poses: int = 12
    seed: int = 0
    board_xy_m: tuple[float, float] = (0.62, 0.05)
    board_yaw_deg: float = 20.0
    shot_dist_m: tuple[float, float] = (0.22, 0.32)
    max_tilt_deg: float = 30.0
    fixed_cam_pos_m: tuple[float, float, float] = (1.30, -0.20, 0.70)
    fixed_cam_look_m: tuple[float, float, float] = (0.75, 0.0, 0.40)
    fixed_fovy_deg: float = 42.0
    board_on_flange_m: float = 0.175
    board_region_m: tuple[float, float, float] = (0.06, 0.12, 0.08)
    pixel_noise: float = 0.0
    joint_noise_deg: float = 0.0

    def __post_init__(self) -> None:
        if not (isinstance(self.n_poses, int) and 3 <= self.n_poses <= 100):
            raise ValueError(f"CalibSimConfig.n_poses={self.n_poses!r}: need an int in [3, 100]")
        for name in ("width", "height"):
            v = getattr(self, name)
            if not (isinstance(v, int) and 64 <= v <= 2048):
                raise ValueError(f"CalibSimConfig.{name}={v!r}: need an int in [64, 2048]")
        if not (0.0 <= self.pixel_noise <= 50.0 and 0.0 <= self.joint_noise_deg <= 1.0):
            raise ValueError(
                "CalibSimConfig: pixel_noise must be in [0, 50], joint_noise_deg "
                f"in [0, 1]; got {self.pixel_noise}, {self.joint_noise_deg}"
            )
        if not 0.0 <= self.max_tilt_deg <= 60.0:
            raise ValueError(f"CalibSimConfig.max_tilt_deg={self.max_tilt_deg}: need [0, 60]")


def _T_geom_board(spec: CharucoBoardSpec) -> np.ndarray:
    """Board frame in the frame of the textured box geom (measured: MuJoCo puts the image's top
    left on the box top face's (-x, +y) corner, image rows along -y)."""
    sx, sy = spec.size_m
    return make_T(rot_x(math.pi), [-sx / 2, sy / 2, _BOARD_THICKNESS_M / 2])


def _mj_pose(T: np.ndarray) -> dict:
    return {"pos": T[:3, 3].tolist(), "quat": mat_to_quat(T[:3, :3]).tolist()}


class CalibScene:
    """The compiled scene of one mode: model, data, renderer and the ground truth."""

    def __init__(self, mode: str, cfg: CalibSimConfig) -> None:
        import cv2
        import mujoco
        from dm_control import mjcf

        if mode not in MODES:
            raise ValueError(f"mode {mode!r}; allowed: {MODES}")
        self.mode, self.cfg = mode, cfg
        base = load_scene(None)
        fixed = CameraSpec(
            FIXED_CAMERA,
            cfg.fixed_cam_pos_m,
            cfg.fixed_fovy_deg,
            cfg.width,
            cfg.height,
            look_at=cfg.fixed_cam_look_m,
        )
        wrist = dataclasses.replace(base.camera("wrist"), width=cfg.width, height=cfg.height)
        scene = dataclasses.replace(base, objects=(), sample=None, cameras=(wrist, fixed))
        built = build_arena(scene, load_vocabulary())
        a = built.arena
        spec = cfg.board
        png = cv2.imencode(".png", spec.image(120))[1].tobytes()
        tex = a.asset.add("texture", name="charuco", type="2d", file=mjcf.Asset(png, ".png"))
        mat = a.asset.add(
            "material",
            name="charuco",
            texture=tex,
            texrepeat=[1, 1],
            texuniform=False,
            specular=0.0,
            shininess=0.0,
        )
        sx, sy = spec.size_m
        geom = dict(
            type="box",
            size=[sx / 2, sy / 2, _BOARD_THICKNESS_M / 2],
            material=mat,
            contype=0,
            conaffinity=0,
            mass=0.001,
        )
        if mode == "eye_in_hand":
            T_world_geom = make_T(
                rot_z(math.radians(cfg.board_yaw_deg)), [*cfg.board_xy_m, _BOARD_THICKNESS_M / 2]
            )
            a.worldbody.add("geom", name="board", **_mj_pose(T_world_geom), **geom)
            self.T_fixed_board = T_world_geom @ _T_geom_board(spec)  # T_base_board
        else:
            # board centre on the flange axis, its face (board -z) along flange +z, turned a
            # little so the mount is not trivially axis-aligned
            R = rot_z(0.3) @ rot_x(math.pi)
            c = np.array([sx / 2, sy / 2, 0.0])
            T_flange_board = make_T(R, np.array([0.0, 0.0, cfg.board_on_flange_m]) - R @ c)
            site = built.robot.find("site", "flange")
            T_parent_site = make_T(
                _site_R(site), np.asarray(site.pos if site.pos is not None else [0, 0, 0], float)
            )
            T_parent_geom = T_parent_site @ T_flange_board @ invert_T(_T_geom_board(spec))
            site.parent.add("geom", name="board", **_mj_pose(T_parent_geom), **geom)
            self.T_fixed_board = T_flange_board  # T_flange_board
        gl = getattr(a.visual, "global")
        gl.offwidth, gl.offheight = max(cfg.width, 640), max(cfg.height, 640)
        self.model = mujoco.MjSpec.from_string(a.to_xml_string(), assets=a.get_assets()).compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        self._cam = {
            n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, built.cameras[n].full_identifier)
            for n in ("wrist", FIXED_CAMERA)
        }

        self._qadr = np.array([m.jnt_qposadr[m.joint(n).id] for n in rm.JOINT_NAMES])
        self._flange = m.site(rm.FLANGE_SITE).id
        rm.apply_home(m, self.data)
        mujoco.mj_forward(m, self.data)
        self._pool = RendererPool(m)
        self._T_wc = T_world_cam_from_mj
        self.camera = "wrist" if mode == "eye_in_hand" else FIXED_CAMERA
        self.fovy_deg = wrist.fovy_deg if mode == "eye_in_hand" else cfg.fixed_fovy_deg

    def set_q(self, q_rad: np.ndarray) -> None:
        import mujoco

        self.data.qpos[self._qadr] = q_rad
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def T_world_flange_site(self) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[self._flange].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[self._flange]
        return T

    def T_world_cam(self) -> np.ndarray:
        cid = self._cam[self.camera]
        return self._T_wc(self.data.cam_xpos[cid], self.data.cam_xmat[cid])

    def true_mount(self) -> np.ndarray:
        """The answer: T_flange_cam (eye_in_hand) or T_base_cam (eye_to_hand) at the current q."""
        if self.mode == "eye_in_hand":
            return invert_T(self.T_world_flange_site()) @ self.T_world_cam()
        return self.T_world_cam()

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """(rgb (H, W, 3) uint8, K (3, 3)) of the calibration camera at the current q."""
        v = self._pool.render(
            self.data,
            self._cam[self.camera],
            self.cfg.width,
            self.cfg.height,
            self.fovy_deg,
            self.camera,
            depth=False,
        )
        return v.rgb, v.K

    def close(self) -> None:
        self._pool.close()


def _site_R(site) -> np.ndarray:
    if site.quat is not None:
        return quat_to_matrix(np.asarray(site.quat, float))
    if site.euler is not None or site.axisangle is not None or site.xyaxes is not None:
        raise ValueError("flange site orientation must be given as quat (or none)")
    return np.eye(3)
