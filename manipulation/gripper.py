"""Parallel-jaw gripper constants (a Robotiq 2F-85-like gripper on the UR10e flange).

Frames: the gripper base coincides with the flange; the TCP (fingertip centre) sits
``GRIPPER_TCP_OFFSET_M`` along flange +z (the approach direction); the fingers close along
TCP/flange +y.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

GRIPPER_TCP_OFFSET_M = 0.160
GRIPPER_STROKE_M = 0.085


class GripperSpecError(ValueError):
    """A GripperSpec field was out of range."""


class BodyBox(NamedTuple):
    """A part of the gripper body above the fingers, as a plan-view box in the TCP frame: x_m,
    y_m (low, high) [m] along TCP x and TCP y (closing), and its underside's height above the
    TCP [m]. A neighbour taller than that inside the box meets it on the way down."""

    x_m: tuple[float, float]
    y_m: tuple[float, float]
    above_tcp_m: float


# The sim's gripper model (scenes/robots/gripper/gripper.xml, TCP 160 mm below the flange): the
# palm, the housing over it, and the wrist camera's housing beside it on the +x side. A real
# cell's bracket differs: give its boxes to GripperSpec.
DEFAULT_BODY_BOXES = (
    BodyBox((-0.022, 0.022), (-0.055, 0.055), 0.060),  # palm
    BodyBox((-0.030, 0.030), (-0.045, 0.045), 0.080),  # housing
    BodyBox((0.040, 0.064), (-0.018, 0.018), 0.085),  # wrist_cam_housing
)


@dataclass(frozen=True)
class GripperSpec:
    """Geometry and limits of the parallel gripper.

    stroke_m: maximum opening between the finger pads [m].
    tcp_offset_m: flange -> fingertip-centre distance along flange +z [m].
    pad_length_m: pad extent along the approach (tcp z) direction [m]; the pads' lower edge is
        the TCP, so a grasp holds the object over the ``pad_length_m`` above the TCP.
    pad_width_m: pad extent across the closing direction (tcp x) [m].
    finger_thickness_m: finger extent along the closing direction (tcp y) outside the pad [m].
    max_grip_force_n: the gripper's maximum continuous grip force [N].
    max_speed_m_s: maximum finger opening speed [m/s].
    body_boxes: the body above the fingers (``BodyBox``), for the overhead clearance check.
    """

    stroke_m: float = GRIPPER_STROKE_M
    tcp_offset_m: float = GRIPPER_TCP_OFFSET_M
    pad_length_m: float = 0.038
    pad_width_m: float = 0.022
    finger_thickness_m: float = 0.012
    max_grip_force_n: float = 235.0
    max_speed_m_s: float = 0.15
    body_boxes: tuple[BodyBox, ...] = DEFAULT_BODY_BOXES

    def __post_init__(self) -> None:
        for name in (
            "stroke_m",
            "tcp_offset_m",
            "pad_length_m",
            "pad_width_m",
            "finger_thickness_m",
            "max_grip_force_n",
            "max_speed_m_s",
        ):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0.0):
                raise GripperSpecError(f"GripperSpec.{name} must be finite and > 0, got {value}")
        for b in self.body_boxes:
            if not (b.x_m[0] < b.x_m[1] and b.y_m[0] < b.y_m[1] and b.above_tcp_m > 0.0):
                raise GripperSpecError(f"GripperSpec.body_boxes: {b} needs low < high, above > 0")
        if self.stroke_m > 0.3:
            raise GripperSpecError(f"GripperSpec.stroke_m={self.stroke_m} m is implausibly large")

    @property
    def T_flange_tcp(self) -> np.ndarray:
        """(4, 4) flange -> TCP transform: a pure translation along flange +z [m]."""
        return T_flange_tcp_from_offset(self.tcp_offset_m)

    def clamp_opening(self, opening_m: float) -> float:
        """Opening clipped to [0, stroke] [m]."""
        return float(min(max(opening_m, 0.0), self.stroke_m))


def T_flange_tcp_from_offset(offset_m: float) -> np.ndarray:
    """(4, 4) pure translation of ``offset_m`` [m] along flange +z."""
    T = np.eye(4)
    T[2, 3] = offset_m
    return T


DEFAULT_GRIPPER = GripperSpec()
