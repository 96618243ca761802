"""The robot seam: one ABC that the MuJoCo sim and the real UR10e (ur_rtde) both implement.

Frames and units: every pose is ``T_base_tcp`` (4x4, base from TCP) in metres; joints in
radians. Backends execute only; validation against the safety envelope happens in
``manipulation.safety`` before a command reaches a backend, and backends check it again.
"""

from __future__ import annotations

import abc
import contextlib
from dataclasses import dataclass

import numpy as np


class BackendError(RuntimeError):
    """A backend could not carry out a command (not connected, fault, lost connection)."""


class NotConnectedError(BackendError):
    pass


@dataclass(frozen=True)
class RobotState:
    """A snapshot of the robot.

    q_rad: (6,) joint positions [rad]; qd_rad_s: (6,) joint velocities [rad/s].
    T_base_tcp: (4, 4) TCP pose in the base frame [m].
    gripper_opening_m: distance between the finger pads [m].
    gripper_object_detected: the gripper stalled on something while closing.
    """

    q_rad: np.ndarray
    qd_rad_s: np.ndarray
    T_base_tcp: np.ndarray
    gripper_opening_m: float
    gripper_object_detected: bool = False
    protective_stop: bool = False
    emergency_stop: bool = False


class RobotBackend(abc.ABC):
    """A UR10e with a parallel gripper. Moves are blocking and return when settled or raise."""

    name: str = "backend"

    @abc.abstractmethod
    def connect(self) -> None: ...

    @abc.abstractmethod
    def disconnect(self) -> None: ...

    @property
    @abc.abstractmethod
    def is_connected(self) -> bool: ...

    @abc.abstractmethod
    def get_state(self) -> RobotState: ...

    def get_arm_state(self) -> RobotState:
        """The state for a monitor on another thread while a move runs: a backend whose
        get_state talks to the gripper (a socket the move also uses) reports the gripper's
        last known values instead."""
        return self.get_state()

    @abc.abstractmethod
    def move_joints(self, q_rad: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> None:
        """Joint-space move to ``q_rad`` (6,) with peak joint speed/acceleration caps."""

    @abc.abstractmethod
    def move_linear(self, T_base_tcp: np.ndarray, speed_m_s: float, accel_m_s2: float) -> None:
        """Straight-line TCP move to ``T_base_tcp`` (4, 4)."""

    @abc.abstractmethod
    def set_gripper(self, opening_m: float, speed_m_s: float = 0.1, force_n: float = 60.0) -> bool:
        """Drive the fingers to ``opening_m``; returns True if an object stopped them."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Decelerate and halt any motion now."""

    def idle(self) -> contextlib.AbstractContextManager:
        """A stretch in which the arm holds still (perception, planning, a prompt): a backend
        with a communication watchdog relaxes it meanwhile, so a busy process is not taken
        for a dead one; every move inside is guarded as strictly as outside. Default: no-op."""
        return contextlib.nullcontext(self)

    def __enter__(self) -> RobotBackend:
        self.connect()
        return self

    def __exit__(self, *exc: object) -> None:
        try:
            if self.is_connected:
                self.stop()
        finally:
            self.disconnect()
