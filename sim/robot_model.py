"""The UR10e arm and its parallel gripper as dm_control MJCF models.

The model files live in ``scenes/robots/`` (package data). ``build_arm`` loads the arm and, by
default, attaches the gripper at the flange site. The name constants are the names in the
compiled *world* model after the world attaches the arm RootElement to its arena
(dm_control prefixes attached models: ``ur10e/...`` and ``ur10e/gripper/...``).

Frames: the arm's model origin is the DH base frame (= project world frame when the world
attaches the arm at its origin); ``FLANGE_SITE`` is DH frame 6; ``TCP_SITE`` is 0.160 m along
flange +z. Joint angles equal the DH joint angles (no offsets) [rad].
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

import scenes
from manipulation import kinematics

if TYPE_CHECKING:  # heavy imports stay inside the functions that need them
    import mujoco
    from dm_control import mjcf

ARM_MODEL_NAME = "ur10e"
GRIPPER_MODEL_NAME = "gripper"
_ARM_PREFIX = f"{ARM_MODEL_NAME}/"
_GRIPPER_PREFIX = f"{_ARM_PREFIX}{GRIPPER_MODEL_NAME}/"

# Names inside the stand-alone files (no prefix).
ARM_JOINTS_LOCAL = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
ARM_ACTUATORS_LOCAL = ("shoulder_pan", "shoulder_lift", "elbow", "wrist_1", "wrist_2", "wrist_3")

# Names in the compiled world model.
JOINT_NAMES = tuple(_ARM_PREFIX + n for n in ARM_JOINTS_LOCAL)
ACTUATOR_NAMES = tuple(_ARM_PREFIX + n for n in ARM_ACTUATORS_LOCAL)
FLANGE_SITE = _ARM_PREFIX + "flange"
TCP_SITE = _GRIPPER_PREFIX + "tcp"
GRIPPER_ACTUATOR = _GRIPPER_PREFIX + "fingers"
GRIPPER_JOINTS = (_GRIPPER_PREFIX + "left_finger_joint", _GRIPPER_PREFIX + "right_finger_joint")
GRIPPER_OPENING_TENDON = _GRIPPER_PREFIX + "opening"
WRIST_CAM_MOUNT = _GRIPPER_PREFIX + "wrist_cam_mount"  # a body and a site of this name
PAD_GEOMS = (_GRIPPER_PREFIX + "left_pad", _GRIPPER_PREFIX + "right_pad")


def _frozen(values) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


# The `home` keyframe of ur10e.xml: TCP pointing straight down at about (0.5, 0, 0.4) m,
# fingers closing along world y (computed with closed-form IK; see the arm README).
HOME_Q_RAD = kinematics.HOME_Q_RAD  # one home pose (manipulation.kinematics)

# Published UR10e limits (also written into ur10e.xml as ranges / forceranges).
JOINT_LIMIT_RAD = _frozen(
    [2 * math.pi, 2 * math.pi, math.pi, 2 * math.pi, 2 * math.pi, 2 * math.pi]
)
JOINT_MAX_SPEED_RAD_S = _frozen(np.deg2rad([120.0, 120.0, 180.0, 180.0, 180.0, 180.0]))
JOINT_MAX_TORQUE_NM = _frozen([330.0, 330.0, 150.0, 56.0, 56.0, 56.0])
GRIPPER_STROKE_M = 0.085  # 2F-85 stroke: ctrl range of GRIPPER_ACTUATOR [m]
GRIPPER_FORCE_N = 100.0  # force limit of GRIPPER_ACTUATOR = squeeze per pad [N]
TCP_OFFSET_M = 0.160  # flange -> tcp along flange +z [m]
PALM_CLEARANCE_M = 0.060  # fingertips (tcp) -> palm underside along tcp -z [m]


# Solver settings the servo gains and grasp tests were tuned for. The world sets them on its
# root (dm_control refuses to attach models whose <option>s conflict, so the robot files carry
# none). Measured: elliptic cones with impratio 10 cut grasp creep > 20x against the default
# pyramidal cones (0.06-0.12 mm vs 1.5-3.3 mm over a 10 cm lift and 1 s hold).
SIM_OPTIONS: dict[str, object] = {
    "timestep": 0.002,
    "integrator": "implicitfast",
    "cone": "elliptic",
    "impratio": 10.0,
}


class RobotFiles(NamedTuple):
    """Paths of the robot model files."""

    arm_xml: Path
    gripper_xml: Path
    scene_xml: Path


def robot_files() -> RobotFiles:
    """Paths of ur10e.xml, gripper.xml and the viewing scene.xml (inside the package data)."""

    root = Path(scenes.__file__).resolve().parent / "robots"
    return RobotFiles(
        arm_xml=root / "ur10e" / "ur10e.xml",
        gripper_xml=root / "gripper" / "gripper.xml",
        scene_xml=root / "ur10e" / "scene.xml",
    )


def set_sim_options(root: mjcf.RootElement) -> None:
    """Write ``SIM_OPTIONS`` into a dm_control RootElement's <option> (the world's root)."""
    for name, value in SIM_OPTIONS.items():
        setattr(root.option, name, value)


def robot_geom_ids(model: mujoco.MjModel) -> np.ndarray:
    """Sorted ids of every arm and gripper geom in a compiled world (mujoco.MjModel).

    For contact checks such as "the robot never touches the table".
    """
    root = model.body_rootid[model.body(_ARM_PREFIX + "base").id]
    return np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)


def build_gripper() -> mjcf.RootElement:
    """The gripper as a dm_control ``mjcf.RootElement`` (model name "gripper")."""
    from dm_control import mjcf

    return mjcf.from_path(str(robot_files().gripper_xml))


def build_arm(with_gripper: bool = True, keep_home_key: bool = False) -> mjcf.RootElement:
    """The UR10e as a dm_control ``mjcf.RootElement`` (model name "ur10e").

    with_gripper: attach the gripper with its base frame on the flange site.
    keep_home_key: keep the file's ``home`` keyframe (extended with open fingers when the
        gripper is attached). Off by default: dm_control copies an attached model's keyframe
        verbatim into the world, where other jointed bodies (free objects) shift the qpos
        layout and the copy would be silently wrong. Worlds set home with ``apply_home``.
    Attach the result to a world with ``arena.attach(arm)`` (origin = DH base frame).
    """
    from dm_control import mjcf

    files = robot_files()
    arm = mjcf.from_path(str(files.arm_xml))
    if with_gripper:
        flange = arm.find("site", "flange")
        if flange is None:  # the file is ours; a missing flange means it was edited wrongly
            raise RuntimeError(f"{files.arm_xml} has no site 'flange'")
        flange.attach(build_gripper())
        if keep_home_key:
            _extend_home_key(arm)
    if not keep_home_key:
        for key in list(arm.keyframe.key):
            key.remove()
    return arm


def home_qpos_by_joint(with_gripper: bool = True) -> dict[str, float]:
    """Home joint positions keyed by compiled-world joint name [rad, m (fingers)]."""
    q = dict(zip(JOINT_NAMES, (float(v) for v in HOME_Q_RAD), strict=True))
    if with_gripper:
        q.update({name: GRIPPER_STROKE_M / 2.0 for name in GRIPPER_JOINTS})
    return q


def apply_home(model: mujoco.MjModel, data: mujoco.MjData, with_gripper: bool = True) -> None:
    """Set the robot joints and actuator targets of a compiled world to home (mujoco model/data).

    Only robot entries change; call ``mujoco.mj_forward`` afterwards for derived quantities.
    """
    for name, value in home_qpos_by_joint(with_gripper).items():
        data.qpos[model.joint(name).qposadr[0]] = value
        data.qvel[model.joint(name).dofadr[0]] = 0.0
    for name, value in zip(ACTUATOR_NAMES, HOME_Q_RAD, strict=True):
        data.ctrl[model.actuator(name).id] = value
    if with_gripper:
        data.ctrl[model.actuator(GRIPPER_ACTUATOR).id] = GRIPPER_STROKE_M


def _extend_home_key(arm: mjcf.RootElement) -> None:
    """Append open-finger qpos and ctrl to the arm's `home` keyframe (gripper attached)."""
    key = arm.find("key", "home")
    if key is None:
        return
    half_open = GRIPPER_STROKE_M / 2.0
    key.qpos = np.concatenate([np.asarray(key.qpos, float), [half_open, half_open]])
    key.ctrl = np.concatenate([np.asarray(key.ctrl, float), [GRIPPER_STROKE_M]])


def build_viewing_scene() -> mjcf.RootElement:
    """Floor, light and the arm with gripper at home: the content of ``scene.xml``."""
    from dm_control import mjcf

    scene = mjcf.RootElement(model="ur10e_scene")
    set_sim_options(scene)
    scene.visual.headlight.diffuse = (0.6, 0.6, 0.6)
    scene.asset.add(
        "texture",
        name="grid",
        type="2d",
        builtin="checker",
        width=512,
        height=512,
        rgb1=(0.2, 0.3, 0.4),
        rgb2=(0.1, 0.2, 0.3),
    )
    scene.asset.add("material", name="grid", texture="grid", texrepeat=(8, 8), reflectance=0.1)
    scene.worldbody.add("light", pos=(0, 0, 2.5), dir=(0, 0, -1), directional=True)
    scene.worldbody.add("geom", name="floor", type="plane", size=(2, 2, 0.05), material="grid")
    scene.attach(build_arm(with_gripper=True, keep_home_key=True))
    return scene


def write_viewing_scene(path: Path | None = None) -> Path:
    """Regenerate ``scene.xml`` (a flattened copy; the sources are ur10e.xml and gripper.xml)."""
    path = robot_files().scene_xml if path is None else Path(path)
    header = (
        "<!-- GENERATED by `python -m sim.robot_model --write-scene` from ur10e.xml and\n"
        "     ../gripper/gripper.xml: do not edit; tests fail when it is stale. -->\n"
    )
    path.write_text(header + build_viewing_scene().to_xml_string())
    return path


def main(argv: list[str] | None = None) -> int:
    """``python -m sim.robot_model --write-scene``: regenerate the viewing scene."""
    import argparse

    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--write-scene", action="store_true", help="rewrite scene.xml")
    args = parser.parse_args(argv)
    if args.write_scene:
        print(f"wrote {write_viewing_scene()}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
