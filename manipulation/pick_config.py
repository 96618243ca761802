"""PickConfig: the speeds, heights and grasp choices of a pick (manipulation.pick), validated.

Units in the field names: [m], [m/s], [m/s^2], [rad/s], [rad/s^2], [N].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from manipulation.grasp import GraspConfig
from manipulation.gripper import DEFAULT_GRIPPER, GripperSpec
from manipulation.rim_grasp import RimGraspConfig
from manipulation.safety import SafetyConfig


class PickConfigError(ValueError):
    """A PickConfig field was out of range."""


@dataclass(frozen=True)
class PickConfig:
    """joint_speed_rad_s / joint_accel_rad_s2: caps of the move to the pre-grasp (lowered further
        so the TCP keeps safety.max_tcp_speed_m_s); approach_speed_m_s / linear_accel_m_s2: the
        straight approach and lift [m/s], [m/s^2]; transit_height_m: TCP height of the pose
        above the pre-grasp that the joint move goes to (above the tallest object) [m], then a
        straight descent at transit_speed_m_s [m/s]; slowdowns: how many times a plan whose
        joint speed/accel breaks a cap (near the base a straight line needs fast joints) is
        re-timed at half the approach speed and acceleration; grip_force_n: squeeze [N];
    min_held_opening_m: a closed gripper narrower than this holds nothing ("closed on air") [m];
    rim_classes: class hints grasped by the rim; round_classes: class hints whose plan view is
        round (any grasp yaw works); min_finger_clearance_m: wanted plan-view gap between the
        open fingers and neighbouring objects (obstacles_xy_m) [m];
    load_classes / min_resting_points: a target of these classes with at least this many
        scene points resting on its top (PickTarget.resting_points_m) is refused as "blocked":
        lifting it would spill what stands on it (the clutter axis stacks balls and cans on
        boxes; on development scenes free boxes showed 0 such points, loaded ones 150-500);
        plates are not checked: free plates in clutter showed up to 367 (a neighbour leaning
        over the rim, a settled ball), more than a load would;
    retreat_on_failure: after a failed grasp open the fingers and go back up to the pre-grasp
        height (best effort); open_wide: a body grasp opens its fingers as wide as the stroke
        and the neighbours allow (keeping min_finger_clearance_m), not just the perceived
        width + margin (GraspPlan.slack_m): a mask that missed part of the object gives too
        small a width, and the fingers then came down on it. Off by default: on fresh seeds
        it fixed none and, for a cube on a box perceived as one tall object, reached around
        the box and lifted it (the wrong object moved: worse than a failed grasp)."""

    safety: SafetyConfig = field(default_factory=SafetyConfig)
    grasp: GraspConfig = field(default_factory=GraspConfig)
    rim: RimGraspConfig = field(default_factory=RimGraspConfig)
    gripper: GripperSpec = DEFAULT_GRIPPER
    joint_speed_rad_s: float = 1.0
    joint_accel_rad_s2: float = 1.4
    approach_speed_m_s: float = 0.08
    linear_accel_m_s2: float = 0.25
    slowdowns: int = 2
    transit_height_m: float = 0.30
    transit_speed_m_s: float = 0.2
    grip_force_n: float = 60.0
    min_held_opening_m: float = 0.003
    rim_classes: tuple[str, ...] = ("bowl", "plate")
    round_classes: tuple[str, ...] = (
        "ball", "can", "bottle", "apple", "pear", "glass", "canister", "shaker",
    )  # fmt: skip
    min_finger_clearance_m: float = 0.008
    load_classes: tuple[str, ...] = ("box",)
    min_resting_points: int = 50
    retreat_on_failure: bool = True
    open_wide: bool = False

    @classmethod
    def for_safety(cls, safety: SafetyConfig, **fields) -> PickConfig:
        """The default pick with every speed and acceleration capped by ``safety``'s envelope
        (e.g. the conservative real-robot one), so the plan passes its checks as timed."""
        base = cls(safety=safety, **fields)
        caps = {
            "joint_speed_rad_s": min(safety.joint_max_speed_rad_s),
            "joint_accel_rad_s2": min(safety.joint_max_accel_rad_s2),
            "approach_speed_m_s": safety.max_tcp_speed_m_s,
            "transit_speed_m_s": safety.max_tcp_speed_m_s,
            "linear_accel_m_s2": safety.max_tcp_accel_m_s2,
        }
        return replace(base, **{k: min(getattr(base, k), v) for k, v in caps.items()})

    def __post_init__(self) -> None:
        for name in (
            "joint_speed_rad_s",
            "joint_accel_rad_s2",
            "approach_speed_m_s",
            "linear_accel_m_s2",
            "grip_force_n",
            "min_held_opening_m",
            "min_finger_clearance_m",
            "transit_height_m",
            "transit_speed_m_s",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise PickConfigError(f"PickConfig.{name} must be finite and > 0, got {value}")
        if not (isinstance(self.min_resting_points, int) and self.min_resting_points >= 1):
            raise PickConfigError(
                f"PickConfig.min_resting_points must be an int >= 1: {self.min_resting_points}"
            )
        if not (isinstance(self.slowdowns, int) and 0 <= self.slowdowns <= 4):
            raise PickConfigError(
                f"PickConfig.slowdowns must be an int in [0, 4]: {self.slowdowns}"
            )
