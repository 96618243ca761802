"""Top-down grasp planning for a parallel gripper on the UR10e.

From an object centroid in the base frame (plus, when known, its points or a principal axis
and extent) build the grasp, pre-grasp and lift TCP poses and the opening. Conventions: the
TCP z axis points down (-z base) for a top-down approach; the fingers close along TCP y,
which is laid across the object's narrow side; objects rest on the table (z = 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from manipulation.gripper import DEFAULT_GRIPPER, GripperSpec
from manipulation.ik import ik_nearest
from manipulation.kinematics import JOINT_LIMITS_RAD, fk
from manipulation.motion import (
    Command,
    GripperMove,
    JointMove,
    LinearMove,
    tcp_limited_joint_caps,
)


class GraspError(ValueError):
    """No safe grasp. reason: "too_wide", "too_flat", "unreachable", "blocked" (a neighbour
    where a finger would go) or "bad_input"."""

    def __init__(self, reason: str, message: str, width_m: float | None = None) -> None:
        super().__init__(f"{reason}: {message}")
        self.reason = reason
        self.width_m = width_m


@dataclass(frozen=True)
class GraspConfig:
    """opening_margin_m: wanted extra opening over the object width (total) [m]; the opening
        is clipped to the stroke.
    min_clearance_m: extra opening that must remain (total); wider objects are refused [m].
    min_fingertip_height_m: fingertips never below this above the table [m].
    min_contact_m: pad length that must overlap the object's side [m].
    pregrasp_height_m / lift_height_m: TCP rise above the grasp [m].
    round_tol_m: extents closer than this count as round (yaw follows the wrist) [m].
    palm_clearance_m: the object's top may rise at most this far above the TCP, else the TCP
        is raised (the palm underside is 60 mm above the fingertips; this keeps a margin) [m]."""

    opening_margin_m: float = 0.02
    min_clearance_m: float = 0.004
    min_fingertip_height_m: float = 0.006
    min_contact_m: float = 0.008
    pregrasp_height_m: float = 0.10
    lift_height_m: float = 0.15
    round_tol_m: float = 0.005
    palm_clearance_m: float = 0.054

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise GraspError("bad_input", f"GraspConfig.{name} must be finite >= 0: {value}")
        if self.pregrasp_height_m <= 0 or self.lift_height_m <= 0:
            raise GraspError("bad_input", "pregrasp_height_m and lift_height_m must be > 0")


@dataclass(frozen=True)
class GraspPlan:
    """A top-down grasp. Poses (4, 4) T_base_tcp; lengths [m]; yaw_rad: angle of TCP y (the
    closing direction) from base x; width_m: object size across the fingers; symmetric: the
    object is round in plan view, so yaw was chosen by the wrist alone. q_*: closed-form IK
    nearest the given current joints (None when no q_current_rad was given); slack_m: how much
    of opening_m is extra room the neighbours leave (pick opens into it, so a width perception
    underestimated still fits between the fingers; a place releases without it)."""

    T_base_pregrasp: np.ndarray
    T_base_grasp: np.ndarray
    T_base_lift: np.ndarray
    opening_m: float
    width_m: float
    length_m: float
    object_height_m: float
    yaw_rad: float
    symmetric: bool
    source: str
    q_pregrasp_rad: np.ndarray | None = None
    q_grasp_rad: np.ndarray | None = None
    slack_m: float = 0.0


def object_extent_from_points(points_m: np.ndarray) -> tuple[np.ndarray, float, float, float]:
    """Plan-view principal axis (2,) and (length, width, top z) [m] of points (N, 3)."""
    P = np.asarray(points_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3 or not np.all(np.isfinite(P)):
        raise GraspError("bad_input", f"points_m must be finite (N>=3, 3), got {P.shape}")
    xy = P[:, :2] - P[:, :2].mean(axis=0)
    evals, evecs = np.linalg.eigh(xy.T @ xy)
    u = evecs[:, int(np.argmax(evals))]
    v = np.array([-u[1], u[0]])
    length = float(np.ptp(xy @ u))
    width = float(np.ptp(xy @ v))
    return u, length, width, float(P[:, 2].max())


ELEVATED_M = 0.015  # an object whose base is this far above the table rests on another one


def wrap_pi(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def top_down_tcp(p_base_m: np.ndarray, yaw_rad: float) -> np.ndarray:
    """T_base_tcp (4, 4): TCP at p (3,), z down, TCP y (closing) at yaw_rad from base x."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    T = np.eye(4)
    T[:3, 0] = (-s, c, 0.0)
    T[:3, 1] = (c, s, 0.0)
    T[:3, 2] = (0.0, 0.0, -1.0)
    T[:3, 3] = p_base_m
    return T


def plan_top_down_grasp(
    centroid_m: np.ndarray,
    *,
    points_m: np.ndarray | None = None,
    principal_axis_xy: np.ndarray | None = None,
    extent_m: tuple[float, float, float] | None = None,
    q_current_rad: np.ndarray | None = None,
    wrist_yaw_rad: float | None = None,
    gripper: GripperSpec = DEFAULT_GRIPPER,
    config: GraspConfig = GraspConfig(),
    limits_rad: np.ndarray = JOINT_LIMITS_RAD,
    raise_m: float = 0.0,
) -> GraspPlan:
    """Plan a top-down grasp of an object resting on the table.

    centroid_m: (3,) object centre in the base frame [m]. Shape knowledge, best first:
    points_m (N, 3); or principal_axis_xy (2,) with extent_m (length along the axis, width
    across it, height) [m]; or nothing (the fingers open fully, height = 2 * centroid z).
    q_current_rad (6,) or wrist_yaw_rad picks the yaw (symmetric mod pi) nearest the current
    TCP yaw; with q_current_rad the grasp poses are also checked with the closed-form IK.
    raise_m: the TCP this much higher than the pads-on-mid-height rule puts it, but never
    with the fingertips above the object's mid-height (the pads still span it) [m]: to keep
    the fingertips over a low neighbour (the rim of the plate a ball rests in).
    Raises GraspError ("too_wide" naming the width, "too_flat", "unreachable", "bad_input").
    """
    c = np.asarray(centroid_m, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise GraspError("bad_input", f"centroid_m must be 3 finite values, got {c!r}")
    bottom = 0.0  # the surface it rests on: the table, unless it clearly stands on something
    if points_m is not None:
        u, length, width, top = object_extent_from_points(points_m)
        low = float(np.percentile(np.asarray(points_m, dtype=float)[:, 2], 2.0))
        bottom = low if low > ELEVATED_M else 0.0
        source = "points"
    elif extent_m is not None:
        ext = np.asarray(extent_m, dtype=float)
        if ext.shape != (3,) or not np.all(np.isfinite(ext) & (ext >= 0)):
            raise GraspError("bad_input", f"extent_m must be 3 values >= 0, got {extent_m!r}")
        length, width, height = (float(x) for x in ext)
        if principal_axis_xy is None:
            u = np.array([1.0, 0.0])
        else:
            u = np.asarray(principal_axis_xy, dtype=float)
            if u.shape != (2,) or not np.isfinite(u).all() or np.linalg.norm(u) < 1e-9:
                raise GraspError("bad_input", f"principal_axis_xy must be a nonzero (2,): {u!r}")
            u = u / np.linalg.norm(u)
        if width > length:  # keep the convention: u along the long side
            length, width, u = width, length, np.array([-u[1], u[0]])
        top = height
        if float(c[2]) - 0.5 * height > ELEVATED_M:  # resting on another object
            bottom, top = float(c[2]) - 0.5 * height, float(c[2]) + 0.5 * height
        source = "extent"
    else:
        u, length, width, top = np.array([1.0, 0.0]), 0.0, float("nan"), 2.0 * float(c[2])
        source = "centroid"
    height = max(top - bottom, 0.0)  # of the object itself, above what it rests on

    # Opening: width + margin, or the full stroke when the width is unknown.
    if source == "centroid":
        opening = gripper.stroke_m
        width_report = float("nan")
        symmetric = True
    else:
        if width > gripper.stroke_m - config.min_clearance_m:
            raise GraspError(
                "too_wide",
                f"object width {width:.4f} m > stroke {gripper.stroke_m:.3f} m - clearance "
                f"{config.min_clearance_m:.3f} m",
                width_m=width,
            )
        opening = min(gripper.stroke_m, width + config.opening_margin_m)
        width_report = width
        symmetric = length - width < config.round_tol_m

    # Height: pads centred on the object's mid-height, fingertips above the table, and high
    # enough that the palm stays above the object's top (tall bottles, cans, mugs).
    z_tcp = bottom + max(
        config.min_fingertip_height_m,
        0.5 * height - 0.5 * gripper.pad_length_m,
        height - config.palm_clearance_m,
    )
    if raise_m > 0.0:
        z_tcp = max(z_tcp, min(z_tcp + raise_m, bottom + 0.5 * height))
    if bottom + height - z_tcp < config.min_contact_m:
        raise GraspError(
            "too_flat",
            f"object height {height:.4f} m leaves {bottom + height - z_tcp:.4f} m of side "
            f"above the fingertips (< {config.min_contact_m} m)",
            width_m=width_report,
        )

    # Yaw: closing direction (TCP y) across the narrow side, i.e. perpendicular to u.
    yaw_cur = wrist_yaw_rad
    if q_current_rad is not None:
        T_cur = fk(np.asarray(q_current_rad, dtype=float), gripper.T_flange_tcp)
        yaw_cur = math.atan2(T_cur[1, 1], T_cur[0, 1])
    axis_known = source == "points" or principal_axis_xy is not None
    if symmetric and axis_known:
        # Round or square in plan view: close across a side (sides repeat every pi/2; for a
        # round object any yaw works), the side direction nearest the wrist.
        yaw = math.atan2(u[0], -u[1])
        if yaw_cur is not None:
            yaw = wrap_pi(yaw + math.pi / 2 * round(wrap_pi(yaw_cur - yaw) / (math.pi / 2)))
    elif symmetric:
        yaw = wrap_pi(yaw_cur) if yaw_cur is not None else 0.0
    else:
        yaw = math.atan2(u[0], -u[1])  # direction of v = (-u_y, u_x)
    if yaw_cur is not None:  # of yaw and yaw + pi take the one nearer the current wrist
        if abs(wrap_pi(yaw + math.pi - yaw_cur)) < abs(wrap_pi(yaw - yaw_cur)):
            yaw = wrap_pi(yaw + math.pi)

    p_grasp = np.array([c[0], c[1], z_tcp])
    T_grasp = top_down_tcp(p_grasp, yaw)
    T_pre = top_down_tcp(p_grasp + [0, 0, config.pregrasp_height_m], yaw)
    T_lift = top_down_tcp(p_grasp + [0, 0, config.lift_height_m], yaw)
    q_pre = q_grasp = None
    if q_current_rad is not None:
        q_pre = ik_nearest(T_pre, q_current_rad, gripper.T_flange_tcp, limits_rad)
        q_grasp = (
            None if q_pre is None else ik_nearest(T_grasp, q_pre, gripper.T_flange_tcp, limits_rad)
        )
        if q_pre is None or q_grasp is None:
            raise GraspError(
                "unreachable",
                f"grasp at {np.round(p_grasp, 3)} m has no IK solution within the joint limits",
                width_m=width_report,
            )
    return GraspPlan(
        T_pre,
        T_grasp,
        T_lift,
        float(opening),
        width_report,
        float(length),
        float(height),
        float(yaw),
        bool(symmetric),
        source,
        q_pre,
        q_grasp,
    )


def turned_grasp(
    plan: GraspPlan,
    q_current_rad: np.ndarray | None,
    gripper: GripperSpec = DEFAULT_GRIPPER,
    limits_rad: np.ndarray = JOINT_LIMITS_RAD,
) -> GraspPlan | None:
    """The same grasp with the TCP turned by pi about its approach axis: the fingers meet the
    object in the same places, the gripper body's one-sided parts (the wrist camera) stand on
    the other side. IK nearest q_current_rad as in plan_top_down_grasp; None where it has no
    solution."""
    flip = np.diag([-1.0, -1.0, 1.0, 1.0])
    T_pre, T_grasp, T_lift = (T @ flip for T in (plan.T_base_pregrasp, plan.T_base_grasp,
                                                  plan.T_base_lift))  # fmt: skip
    q_pre = q_grasp = None
    if q_current_rad is not None:
        q_pre = ik_nearest(T_pre, q_current_rad, gripper.T_flange_tcp, limits_rad)
        if q_pre is None:
            return None
        q_grasp = ik_nearest(T_grasp, q_pre, gripper.T_flange_tcp, limits_rad)
        if q_grasp is None:
            return None
    return replace(plan, T_base_pregrasp=T_pre, T_base_grasp=T_grasp, T_base_lift=T_lift,
                   yaw_rad=wrap_pi(plan.yaw_rad + math.pi), q_pregrasp_rad=q_pre,
                   q_grasp_rad=q_grasp)  # fmt: skip


def pick_commands(
    plan: GraspPlan,
    q_current_rad: np.ndarray,
    *,
    joint_speed_rad_s: float = 1.0,
    joint_accel_rad_s2: float = 1.4,
    approach_speed_m_s: float = 0.05,
    linear_accel_m_s2: float = 0.5,
    max_tcp_speed_m_s: float = 0.25,
    max_tcp_accel_m_s2: float = 1.0,
    grip_force_n: float = 60.0,
    gripper: GripperSpec = DEFAULT_GRIPPER,
) -> list[Command]:
    """The command list of a pick (open, pre-grasp, approach, close, lift) for check_plan and
    then a backend. The joint move's caps are lowered so the TCP respects its caps."""
    if plan.q_pregrasp_rad is None:
        raise GraspError("bad_input", "plan has no q_pregrasp_rad: plan with q_current_rad")
    v, a = tcp_limited_joint_caps(
        q_current_rad,
        plan.q_pregrasp_rad,
        joint_speed_rad_s,
        joint_accel_rad_s2,
        gripper.T_flange_tcp,
        max_tcp_speed_m_s,
        max_tcp_accel_m_s2,
    )
    return [
        GripperMove(plan.opening_m),
        JointMove(plan.q_pregrasp_rad, v, a),
        LinearMove(plan.T_base_grasp, approach_speed_m_s, linear_accel_m_s2),
        GripperMove(0.0, force_n=grip_force_n),
        LinearMove(plan.T_base_lift, approach_speed_m_s, linear_accel_m_s2),
    ]
