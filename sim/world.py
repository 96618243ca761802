"""The MuJoCo tabletop world: compose arena + robot + objects, reset, step, ground truth, render.

World frame = robot base frame (x forward, y left, z up; table top z = 0) [m]. Rendered views use
the OpenCV camera convention (see sim/cameras.py). Instance masks: 0 = background (table, robot,
floor), i + 1 = the i-th object of ``World.objects`` (``id_to_name``).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from perception.capture import Capture, View
from sim import robot_model as rm
from sim.appearance import FINISH_MATERIAL
from sim.arena import base_model
from sim.cameras import RenderedView, RendererPool, T_world_cam_from_mj
from sim.ground_truth import ObjectState, read_object_state
from sim.objects import (
    add_object_to_spec,
    geoms_aabb,
    load_vocabulary,
    object_geoms,
)
from sim.scene import SceneConfig, resolve_objects, start_heights
from sim.scene_yaml import load_scene
from sim.sensor import sense

SETTLE_S = 0.2  # objects are placed on the table exactly; this lets contacts come to rest
SETTLE_STACKED_S = 0.6  # an object dropped 1 mm onto another needs longer to come to rest


class SimCapture(NamedTuple):
    """A capture plus per-view instance masks (H, W) int32 and the id -> object name table."""

    capture: Capture
    masks: dict[str, np.ndarray]
    id_to_name: dict[int, str]


class World:
    """A built scene. ``model``/``data`` are the raw mujoco structs (``mujoco.MjModel/MjData``).

    scene: a SceneConfig, a scene file path, or None for the default scene.
    seed: draws the sampled objects (overrides the file's sample.seed); None keeps the file's.
    """

    def __init__(self, scene: SceneConfig | str | Path | None = None, seed: int | None = None):
        cfg = scene if isinstance(scene, SceneConfig) else load_scene(scene)
        self._template = cfg
        self._build(resolve_objects(cfg, seed), seed)

    # ---- construction --------------------------------------------------------------------
    def _build(self, cfg: SceneConfig, seed: int | None) -> None:
        import mujoco

        self.config, self.seed = cfg, seed
        self._vocab = load_vocabulary()
        base = base_model(dataclasses.replace(cfg, objects=(), sample=None))
        spec = mujoco.MjSpec.from_string(base.xml, assets=base.assets)
        for finish, (specular, shininess, reflectance) in FINISH_MATERIAL.items():
            spec.add_material(
                name=f"finish_{finish}", specular=specular, shininess=shininess,
                reflectance=reflectance,
            )  # fmt: skip
        self._start_z = start_heights(cfg.objects, self._vocab)
        for o in cfg.objects:
            cls = self._vocab.classes[o.cls]
            rgb = o.rgb if o.rgb is not None else self._vocab.colors[o.color]
            add_object_to_spec(
                spec.worldbody, o.name, cls, rgb, o.size, o.xy, o.yaw_deg,
                self._start_z[o.name], f"finish_{o.finish}", o.shape, o.pattern,
            )  # fmt: skip
        self.model: mujoco.MjModel = spec.compile()
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        m = self.model
        self.has_robot = base.robot_base is not None
        self.objects = cfg.objects
        self._obj_geoms = {o.name: object_geoms(o, self._vocab) for o in cfg.objects}
        self._obj_body = {
            o.name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, o.name) for o in cfg.objects
        }
        self._obj_qpos = {}
        for o in cfg.objects:
            jid = m.body_jntadr[self._obj_body[o.name]]
            self._obj_qpos[o.name] = int(m.jnt_qposadr[jid])
        self._obj_geom_ids = {
            o.name: np.flatnonzero(m.geom_bodyid == self._obj_body[o.name]) for o in cfg.objects
        }
        self.id_to_name = {i + 1: o.name for i, o in enumerate(cfg.objects)}
        self._geom_to_instance = np.zeros(m.ngeom + 1, np.int32)  # index geom_id + 1
        self._geom_glossy = np.zeros(m.ngeom + 1, bool)
        for i, o in enumerate(cfg.objects):
            self._geom_to_instance[self._obj_geom_ids[o.name] + 1] = i + 1
            self._geom_glossy[self._obj_geom_ids[o.name] + 1] = o.finish == "glossy"
        self.table_geom_ids = np.array(
            [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table_top")], int
        )
        self._table_geom_mask = np.zeros(m.ngeom, bool)
        self._table_geom_mask[self.table_geom_ids] = True
        cam_id = lambda n: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, n)  # noqa: E731
        self._cams = {
            c.name: (cam_id(base.cameras[c.name]), c) for c in cfg.cameras if c.name in base.cameras
        }
        self._aux_cam = cam_id(base.aux_camera)
        self._robot_setup(base.robot_base)
        self._renderers: RendererPool | None = None  # GL context made on the first render
        self._rest_z: dict[str, float] = {}
        self._captures = 0
        self.reset()

    def _robot_setup(self, base_body: str | None) -> None:
        import mujoco

        m = self.model
        is_robot = np.zeros(m.ngeom, bool)
        is_gripper = np.zeros(m.ngeom, bool)
        if self.has_robot:
            self._rm = rm
            base = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, base_body)
            gbase = mujoco.mj_name2id(
                m, mujoco.mjtObj.mjOBJ_BODY, rm.GRIPPER_ACTUATOR.rsplit("/", 1)[0] + "/gripper_base"
            )
            for g in range(m.ngeom):
                b = int(m.geom_bodyid[g])
                is_robot[g] = m.body_rootid[b] == m.body_rootid[base]
                while b > 0 and b != gbase:
                    b = int(m.body_parentid[b])
                is_gripper[g] = b == gbase and gbase >= 0
            jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in rm.JOINT_NAMES]
            self._arm_qpos = np.array([m.jnt_qposadr[j] for j in jids])
            self._arm_act = np.array(
                [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, n) for n in rm.ACTUATOR_NAMES]
            )
            self._grip_act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, rm.GRIPPER_ACTUATOR)
            fj = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in rm.GRIPPER_JOINTS]
            self._finger_qpos = np.array([m.jnt_qposadr[j] for j in fj])
            self._tcp_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, rm.TCP_SITE)
            self._flange_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, rm.FLANGE_SITE)
        self.robot_geom_mask, self.gripper_geom_mask = is_robot, is_gripper

    # ---- simulation ----------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Objects back to their scene poses, arm at ``home``, gripper open, contacts settled.

        A seed on a scene with sampled objects draws a new set (model and data are rebuilt:
        read ``world.model`` again afterwards). Same seed, same state, bit for bit.
        """
        import mujoco

        if seed is not None and self._template.sample is not None and seed != self.seed:
            self.close()
            self._build(resolve_objects(self._template, seed), seed)
            return
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for o in self.objects:
            a = self._obj_qpos[o.name]
            yaw = math.radians(o.yaw_deg)
            z = self._start_z[o.name]
            d.qpos[a : a + 7] = [o.xy[0], o.xy[1], z, math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
        if self.has_robot:
            self._rm.apply_home(m, d)  # arm at home, gripper open
        mujoco.mj_forward(m, d)
        settle = SETTLE_STACKED_S if any(o.on for o in self.objects) else SETTLE_S
        self.step(int(round(settle / m.opt.timestep)))
        d.time = 0.0
        mujoco.mj_forward(m, d)
        self._rest_z = {o.name: float(self._center_world(o.name)[2]) for o in self.objects}

    def step(self, n: int = 1) -> None:
        """Advance n physics steps of ``model.opt.timestep`` [s] each."""
        import mujoco

        if int(n) > 0:
            mujoco.mj_step(self.model, self.data, int(n))

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    def warnings(self) -> dict[str, int]:
        """MuJoCo warnings raised since the last reset: name -> count (empty when clean)."""
        import mujoco

        out = {}
        for i, w in enumerate(self.data.warning):
            if w.number:
                out[mujoco.mjtWarning(i).name] = int(w.number)
        return out

    # ---- robot ---------------------------------------------------------------------------
    def _need_robot(self) -> None:
        if not self.has_robot:
            raise RuntimeError(f"scene {self.config.name!r} has no robot (robot: false)")

    def arm_q(self) -> np.ndarray:
        """Arm joint positions (6,) [rad]."""
        self._need_robot()
        return self.data.qpos[self._arm_qpos].copy()

    def set_arm_targets(self, q_rad: np.ndarray) -> None:
        """Joint-space position targets (6,) [rad] for the arm servos."""
        self._need_robot()
        q = np.asarray(q_rad, float)
        if q.shape != (6,) or not np.all(np.isfinite(q)):
            raise ValueError(f"q_rad must be 6 finite joint angles [rad], got {q}")
        self.data.ctrl[self._arm_act] = q

    def set_gripper(self, opening_m: float) -> None:
        """Commanded opening between the pads [m], in [0, GRIPPER_STROKE_M]."""
        self._need_robot()
        if not 0.0 <= opening_m <= self._rm.GRIPPER_STROKE_M:
            raise ValueError(f"opening_m={opening_m} outside [0, {self._rm.GRIPPER_STROKE_M}]")
        self.data.ctrl[self._grip_act] = opening_m

    def gripper_opening_m(self) -> float:
        self._need_robot()
        return float(self.data.qpos[self._finger_qpos].sum())

    def T_world_site(self, site_id: int) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = self.data.site_xmat[site_id].reshape(3, 3)
        T[:3, 3] = self.data.site_xpos[site_id]
        return T

    def T_world_tcp(self) -> np.ndarray:
        self._need_robot()
        return self.T_world_site(self._tcp_site)

    def T_world_flange(self) -> np.ndarray:
        self._need_robot()
        return self.T_world_site(self._flange_site)

    def T_flange_cam(self, name: str = "wrist") -> np.ndarray:
        """Pose (4, 4) of a gripper-mounted camera in the flange frame (OpenCV camera frame).

        Constant for a mounted camera, so ``T_world_cam = fk_flange(q) @ T_flange_cam``.
        """

        cid, spec = self._cams[name] if name in self._cams else (None, None)
        if spec is None or spec.mount is None:
            raise KeyError(f"{name!r} is not a mounted camera; cameras: {self.camera_names}")
        T_wc = T_world_cam_from_mj(self.data.cam_xpos[cid], self.data.cam_xmat[cid])
        return np.linalg.inv(self.T_world_flange()) @ T_wc

    def _contact_pairs(self) -> np.ndarray:
        n = self.data.ncon
        return np.asarray(self.data.contact.geom[:n]).reshape(n, 2)

    def table_contact(self) -> bool:
        """True when any robot or gripper geom touches the table top (the base mount excluded).
        Mask lookups only (no np.isin): the backends call this every physics step."""
        pairs = self._contact_pairs()
        if len(pairs) == 0:
            return False
        tab = self._table_geom_mask[pairs]
        rob = self.robot_geom_mask[pairs]
        return bool(np.any((tab[:, 0] & rob[:, 1]) | (tab[:, 1] & rob[:, 0])))

    def object_geom_ids(self, name: str) -> np.ndarray:
        """The MuJoCo geom ids of object ``name``."""
        return np.asarray(self._obj_geom_ids[self._check_name(name)], int)

    def gripper_touches(self, name: str) -> bool:
        """True when a gripper geom is in contact with object ``name``."""
        pairs = self._contact_pairs()
        if len(pairs) == 0:
            return False
        obj = np.isin(pairs, self._obj_geom_ids[name])
        grip = self.gripper_geom_mask[pairs]
        return bool(np.any((obj[:, 0] & grip[:, 1]) | (obj[:, 1] & grip[:, 0])))

    # ---- ground truth --------------------------------------------------------------------
    def _center_world(self, name: str) -> np.ndarray:
        lo, hi = geoms_aabb(self._obj_geoms[name])
        b = self._obj_body[name]
        R = self.data.xmat[b].reshape(3, 3)
        return self.data.xpos[b] + R @ (0.5 * (lo + hi))

    def object_height(self, name: str) -> float:
        """Height of the object's geometric centre above the table top [m]."""
        return float(self._center_world(self._check_name(name))[2])

    def _check_name(self, name: str) -> str:
        if name not in self._obj_body:
            raise KeyError(f"no object {name!r}; objects: {list(self._obj_body)}")
        return name

    def object_state(self, name: str) -> ObjectState:
        self._check_name(name)
        spec = next(o for o in self.objects if o.name == name)
        return read_object_state(
            self.data,
            spec,
            self.objects.index(spec) + 1,
            self._obj_body[name],
            self._obj_geoms[name],
            self._obj_geom_ids[name],
            self._rest_z.get(name, float("nan")),
        )

    def object_states(self) -> tuple[ObjectState, ...]:
        return tuple(self.object_state(o.name) for o in self.objects)

    def is_lifted(self, name: str, min_rise_m: float = 0.05) -> bool:
        """Centre >= min_rise_m [m] above its rest height and held by the gripper."""
        rise = self.object_height(name) - self._rest_z[name]
        return rise >= min_rise_m and (not self.has_robot or self.gripper_touches(name))

    def check_lift_held(self, name: str, min_rise_m: float = 0.05, hold_s: float = 1.0) -> bool:
        """Step for hold_s [s] (controls unchanged); True if ``is_lifted`` held at every 10 ms."""
        every = max(1, int(round(0.01 / self.model.opt.timestep)))
        n = int(round(hold_s / self.model.opt.timestep))
        for k in range(0, n, every):
            self.step(min(every, n - k))
            if not self.is_lifted(name, min_rise_m):
                return False
        return True

    # ---- rendering -----------------------------------------------------------------------
    @property
    def camera_names(self) -> list[str]:
        """Cameras of the rig that exist in this world (a mounted camera needs the robot)."""
        return list(self._cams)

    @property
    def fixed_camera_names(self) -> list[str]:
        return [n for n, (_, s) in self._cams.items() if s.mount is None]

    def camera_pose(self, name: str) -> np.ndarray:
        """T_world_cam (4, 4) of a rig camera at the current qpos (OpenCV convention)."""
        if name not in self._cams:
            raise KeyError(f"no camera {name!r}; cameras: {self.camera_names}")
        self._sync_kinematics()
        cid = self._cams[name][0]
        return T_world_cam_from_mj(self.data.cam_xpos[cid], self.data.cam_xmat[cid])

    def _render_cam(self, name: str, width: int | None, height: int | None) -> RenderedView:
        if name not in self._cams:
            raise KeyError(f"no camera {name!r}; cameras: {self.camera_names}")
        cid, spec = self._cams[name]
        return self._renderer().render(
            self.data, cid, width or spec.width, height or spec.height, spec.fovy_deg, name
        )

    def render(
        self,
        camera_names: list[str] | None = None,
        width: int | None = None,
        height: int | None = None,
    ) -> tuple[RenderedView, ...]:
        """Render the named rig cameras (default: all) at their resolution or width x height.

        Poses and images follow the current qpos (after mj_step, data's kinematics lag one step).
        """
        names = self.camera_names if camera_names is None else list(camera_names)
        self._sync_kinematics()
        return tuple(self._render_cam(n, width, height) for n in names)

    def _renderer(self) -> RendererPool:
        if self._renderers is None:
            self._renderers = RendererPool(self.model)
        return self._renderers

    def _sync_kinematics(self) -> None:
        import mujoco

        # positions only: leaves velocities, forces and warm starts (the dynamics) untouched
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)

    def render_pose(
        self, name: str, T_world_cam: np.ndarray, fovy_deg: float, width: int, height: int
    ) -> RenderedView:
        """Render from an arbitrary OpenCV camera pose (4, 4) through the spare camera."""
        cid = self._aux_cam
        self._sync_kinematics()
        self.model.cam_fovy[cid] = fovy_deg
        # mjv_updateScene reads the pose from data; the next mj_forward restores the model's.
        self.data.cam_xpos[cid] = T_world_cam[:3, 3]
        self.data.cam_xmat[cid] = (T_world_cam[:3, :3] @ np.diag([1.0, -1.0, -1.0])).reshape(9)
        return self._renderer().render(self.data, cid, width, height, fovy_deg, name)

    def instance_mask(self, view: RenderedView) -> np.ndarray:
        """(H, W) int32 instance ids (0 = background) of a rendered view."""
        return self._geom_to_instance[view.geom_id + 1]

    def sensed(self, v: RenderedView, sensor=None) -> View:
        """The view as the scene's sensor model (or ``sensor``, a SensorSpec) reports it (exact
        without one). Noise is drawn anew for every capture; a camera's calibration error is
        drawn once per world."""
        sensor = self.config.sensor if sensor is None else sensor
        if sensor is None:
            return View(v.name, v.rgb, v.depth_m, v.K, v.T_world_cam)
        self._captures += 1
        glossy = self._geom_glossy[v.geom_id + 1]
        rgb, depth, K, T = sense(v.rgb, v.depth_m, v.K, v.T_world_cam, sensor,
                                 self.seed or 0, self._captures, v.name, glossy,
                                 self._is_mounted(v.name))  # fmt: skip
        return View(v.name, rgb, depth, K, T)

    def _is_mounted(self, name: str) -> bool:
        spec = self._cams[name][1] if name in self._cams else None
        return spec is not None and spec.mount is not None

    def to_capture(self, views: tuple[RenderedView, ...]) -> SimCapture:
        cap = Capture(
            tuple(self.sensed(v) for v in views),
            frame="world",
            meta={
                "scene": self.config.name,
                "seed": self.seed,
                "instance_ids": {str(k): v for k, v in self.id_to_name.items()},
                "objects": [s.to_json() for s in self.object_states()],
            },
        )
        return SimCapture(
            cap, {v.name: self.instance_mask(v) for v in views}, dict(self.id_to_name)
        )

    def capture(self, camera_names: list[str] | None = None) -> Capture:
        """A perception Capture of the named cameras (default: all of the rig)."""
        return self.to_capture(self.render(camera_names)).capture

    def capture_with_masks(self, camera_names: list[str] | None = None) -> SimCapture:
        return self.to_capture(self.render(camera_names))

    def close(self) -> None:
        if getattr(self, "_renderers", None) is not None:
            self._renderers.close()
            self._renderers = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
