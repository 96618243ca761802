"""Run the whole emulated controller (loop + RTDE + dashboard + script port) on one host.

    with Emulator(host="127.0.0.2") as emu:
        ...  # point ur_rtde at 127.0.0.2

Ports are fixed by ur_rtde, so each emulator needs its own loopback alias (127.x.y.z).
"""

from __future__ import annotations

import ipaddress
from dataclasses import dataclass

import numpy as np

from sim.emulator.arm import Arm, KinematicArm, MujocoArm
from sim.emulator.controller import DEFAULT_Q_RAD, Controller, ControllerConfig
from sim.emulator.dashboard import DASHBOARD_PORT, DashboardServer
from sim.emulator.gripper import ROBOTIQ_PORT, RobotiqServer
from sim.emulator.rtde import RTDE_PORT, RTDEServer
from sim.emulator.script import SCRIPT_PORT, ScriptServer
from sim.emulator.world_arm import WorldArm


class EmulatorError(RuntimeError):
    pass


@dataclass(frozen=True)
class EmulatorConfig:
    """host: a loopback address other than 127.0.0.1 (ur_rtde's ports are fixed)."""

    host: str = "127.0.0.2"
    rtde_port: int = RTDE_PORT
    dashboard_port: int = DASHBOARD_PORT
    script_port: int = SCRIPT_PORT
    gripper_port: int | None = ROBOTIQ_PORT  # None: no Robotiq URCap server

    def __post_init__(self) -> None:
        try:
            addr = ipaddress.ip_address(self.host)
        except ValueError as err:
            raise EmulatorError(
                f"host must be an IPv4 loopback address, got {self.host!r}"
            ) from err
        if not addr.is_loopback:
            raise EmulatorError(f"host must be a loopback address (127.x.y.z), got {self.host}")


class Emulator:
    """A started/stopped set of threads around one ``Controller``."""

    def __init__(
        self,
        config: EmulatorConfig | None = None,
        arm: Arm | None = None,
        q_rad: np.ndarray = DEFAULT_Q_RAD,
        controller_config: ControllerConfig | None = None,
    ):
        self.config = config or EmulatorConfig()
        self.controller = Controller(arm, q_rad, controller_config)
        h = self.config.host
        self.rtde = RTDEServer(self.controller, h, self.config.rtde_port)
        self.dashboard = DashboardServer(self.controller, h, self.config.dashboard_port)
        self.script = ScriptServer(self.controller, h, self.config.script_port)
        self.gripper = None
        if self.config.gripper_port is not None:
            # An arm that owns real fingers (WorldArm) supplies the gripper's register state.
            make_state = getattr(self.controller.arm, "make_robotiq_state", None)
            state = make_state() if make_state is not None else None
            self.gripper = RobotiqServer(h, self.config.gripper_port, state)
        self.servers = tuple(
            s for s in (self.rtde, self.dashboard, self.script, self.gripper) if s is not None
        )
        self._started = False

    @property
    def host(self) -> str:
        return self.config.host

    def start(self) -> Emulator:
        if self._started:
            return self
        started = []
        try:
            for s in self.servers:
                s.start()
                started.append(s)
        except OSError as err:
            for s in started:
                s.stop()
            raise EmulatorError(str(err)) from err
        self.controller.start()
        self._started = True
        return self

    def stop(self) -> None:
        self.controller.stop()
        for s in self.servers:
            s.stop()
        self._started = False

    def __enter__(self) -> Emulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()


ARM_KINDS = ("kinematic", "mujoco", "world")


def make_arm(kind: str, q_rad: np.ndarray, scene=None, seed: int | None = None) -> Arm:
    """'kinematic' (exact joint integrator), 'mujoco' (the project's MuJoCo UR10e) or 'world'
    (a full sim.world.World of ``scene`` drawn with ``seed``, gripper and objects included)."""

    if kind != "world" and (scene is not None or seed is not None):
        raise EmulatorError(f"scene/seed need arm='world', got arm={kind!r}")
    if kind == "kinematic":
        return KinematicArm(q_rad)
    if kind == "mujoco":
        return MujocoArm.from_robot_model(q_rad)
    if kind == "world":
        return WorldArm.from_scene(scene, seed)
    raise EmulatorError(f"arm must be one of {ARM_KINDS}, got {kind!r}")
