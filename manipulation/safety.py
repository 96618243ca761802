"""The safety envelope: every command is validated, in full, before anything moves.

Rules (``SafetyViolation.rule``): "malformed", "joint_limit", "workspace", "base_keepout",
"fingertip_height", "joint_speed", "joint_accel", "tcp_speed", "tcp_accel", "motion".
Frames: base frame (z up, table top at z = 0); TCP = flange @ T_flange_tcp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from manipulation.gripper import GRIPPER_STROKE_M, GRIPPER_TCP_OFFSET_M, T_flange_tcp_from_offset
from manipulation.kinematics import (
    JOINT_LIMITS_RAD,
    JOINT_MAX_SPEED_RAD_S,
    MIN_LINK_HEIGHT_M,
    fk,
    link_heights_m,
)
from manipulation.motion import (
    Command,
    GripperMove,
    JointMove,
    LinearMove,
    MotionError,
    expand_commands,
)
from manipulation.transforms import PoseError, check_transform

_SLACK = 1e-9  # numeric slack on every comparison so a value exactly at a limit passes


class SafetyConfigError(ValueError):
    """A SafetyConfig field was invalid."""


class SafetyViolation(RuntimeError):
    """A command or plan left the envelope. rule: which rule; value, limit: the numbers."""

    def __init__(self, rule: str, value: float, limit: float, message: str) -> None:
        super().__init__(
            f"safety rule {rule!r} violated: {message} (value {value:.6g}, limit {limit:.6g})"
        )
        self.rule = rule
        self.value = float(value)
        self.limit = float(limit)


def _t(x) -> tuple[float, ...]:
    return tuple(float(v) for v in np.asarray(x, float).ravel())


@dataclass(frozen=True)
class SafetyConfig:
    """The envelope. All positions in the base frame.

    workspace_min_m / workspace_max_m: (3,) TCP box corners [m].
    base_keepout_radius_m: TCP must stay this far from the base z axis (horizontally) [m].
    min_fingertip_height_m: lowest fingertip point above the table (z = 0) [m]; the fingertips
        are the TCP and the pad centres at full stroke, TCP +- stroke/2 along tcp y.
    max_tcp_speed_m_s, max_tcp_accel_m_s2: TCP linear speed / acceleration caps.
    joint_max_speed_rad_s, joint_max_accel_rad_s2: (6,) caps [rad/s], [rad/s^2].
    joint_limits_rad: (6, 2) [lower, upper] [rad].
    tcp_offset_m: flange -> TCP along flange z [m]; stroke_m: gripper stroke [m].
    min_link_height_m: lowest the elbow and wrist frames may go above the table [m]
        (kinematics.ARM_LINK_FRAMES; a joint-space move can swing the elbow through the table
        while the TCP stays high).
    """

    workspace_min_m: tuple[float, float, float] = (-1.1, -1.1, 0.0)
    workspace_max_m: tuple[float, float, float] = (1.1, 1.1, 1.2)
    base_keepout_radius_m: float = 0.2
    min_fingertip_height_m: float = 0.005
    max_tcp_speed_m_s: float = 0.25
    max_tcp_accel_m_s2: float = 1.0
    joint_max_speed_rad_s: tuple[float, ...] = (1.05,) * 6
    joint_max_accel_rad_s2: tuple[float, ...] = (1.4,) * 6
    joint_limits_rad: tuple[float, ...] = field(default_factory=lambda: _t(JOINT_LIMITS_RAD))
    tcp_offset_m: float = GRIPPER_TCP_OFFSET_M
    stroke_m: float = GRIPPER_STROKE_M
    min_link_height_m: float = MIN_LINK_HEIGHT_M

    def __post_init__(self) -> None:
        for name in (
            "workspace_min_m",
            "workspace_max_m",
            "joint_max_speed_rad_s",
            "joint_max_accel_rad_s2",
            "joint_limits_rad",
        ):
            object.__setattr__(self, name, _t(getattr(self, name)))
        lo, hi = np.array(self.workspace_min_m), np.array(self.workspace_max_m)
        if lo.shape != (3,) or hi.shape != (3,):
            raise SafetyConfigError("workspace_min_m and workspace_max_m must have 3 entries")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo < hi)):
            raise SafetyConfigError(f"workspace box needs finite min < max, got {lo} .. {hi}")
        if len(self.joint_max_speed_rad_s) != 6 or len(self.joint_max_accel_rad_s2) != 6:
            raise SafetyConfigError("joint speed/accel caps must have 6 entries")
        vj = np.array(self.joint_max_speed_rad_s)
        if not np.all((vj > 0) & (vj <= JOINT_MAX_SPEED_RAD_S + 1e-12)):
            raise SafetyConfigError(
                f"joint_max_speed_rad_s must be in (0, rated "
                f"{np.round(JOINT_MAX_SPEED_RAD_S, 3)}], got {vj}"
            )
        aj = np.array(self.joint_max_accel_rad_s2)
        if not np.all((aj > 0) & (aj <= 40.0)):
            raise SafetyConfigError(f"joint_max_accel_rad_s2 must be in (0, 40], got {aj}")
        lim = np.array(self.joint_limits_rad)
        if lim.shape != (12,):
            raise SafetyConfigError("joint_limits_rad must have shape (6, 2)")
        lim = lim.reshape(6, 2)
        if not (np.all(lim[:, 0] < lim[:, 1]) and np.all(np.abs(lim) <= 2 * math.pi + 1e-9)):
            raise SafetyConfigError(f"joint_limits_rad need lower < upper within +-2pi, got {lim}")
        checks = {
            "max_tcp_speed_m_s": (self.max_tcp_speed_m_s, 0.0, 3.0),  # ur_rtde refuses > 3 m/s
            "max_tcp_accel_m_s2": (self.max_tcp_accel_m_s2, 0.0, 15.0),
            "min_fingertip_height_m": (self.min_fingertip_height_m, -1e-12, 0.5),
            "base_keepout_radius_m": (self.base_keepout_radius_m, -1e-12, 1.0),
            "tcp_offset_m": (self.tcp_offset_m, -1e-12, 0.5),
            "stroke_m": (self.stroke_m, 0.0, 0.3),
        }
        if not (math.isfinite(self.min_link_height_m) and -1.0 <= self.min_link_height_m <= 0.5):
            raise SafetyConfigError(
                f"SafetyConfig.min_link_height_m must be in [-1, 0.5], got {self.min_link_height_m}"
            )
        for name, (value, low, high) in checks.items():
            if not (math.isfinite(value) and low < value <= high):
                raise SafetyConfigError(
                    f"SafetyConfig.{name} must be in ({max(low, 0)}, {high}], got {value}"
                )

    @property
    def limits(self) -> np.ndarray:
        """(6, 2) joint limits [rad]."""
        return np.array(self.joint_limits_rad).reshape(6, 2)

    @property
    def T_flange_tcp(self) -> np.ndarray:
        return T_flange_tcp_from_offset(self.tcp_offset_m)


def _fingertip_min_z(T_base_tcp: np.ndarray, stroke_m: float) -> np.ndarray:
    """Lowest fingertip z [m] for poses (..., 4, 4): TCP and TCP +- stroke/2 * y_tcp."""
    z = T_base_tcp[..., 2, 3]
    return z - 0.5 * stroke_m * np.abs(T_base_tcp[..., 2, 1])


def _check_poses(T: np.ndarray, config: SafetyConfig, what: str) -> None:
    """Workspace, keep-out and fingertip rules for poses (N, 4, 4); raises on the first bad."""
    p = T[:, :3, 3]
    lo, hi = np.array(config.workspace_min_m), np.array(config.workspace_max_m)
    below, above = lo - p, p - hi
    over = np.maximum(below, above)  # (N, 3) > 0 where outside
    if np.any(over > _SLACK):
        i, ax = np.unravel_index(int(np.argmax(over)), over.shape)
        bound = lo[ax] if below[i, ax] > above[i, ax] else hi[ax]
        raise SafetyViolation(
            "workspace",
            p[i, ax],
            bound,
            f"{what}: TCP {'xyz'[ax]} = {p[i, ax]:.4f} m outside the box "
            f"[{lo[ax]:.3f}, {hi[ax]:.3f}] m (sample {i})",
        )
    r = np.hypot(p[:, 0], p[:, 1])
    if np.any(r < config.base_keepout_radius_m - _SLACK):
        i = int(np.argmin(r))
        raise SafetyViolation(
            "base_keepout",
            r[i],
            config.base_keepout_radius_m,
            f"{what}: TCP {r[i]:.4f} m from the base axis (sample {i})",
        )
    zmin = _fingertip_min_z(T, config.stroke_m)
    if np.any(zmin < config.min_fingertip_height_m - _SLACK):
        i = int(np.argmin(zmin))
        raise SafetyViolation(
            "fingertip_height",
            zmin[i],
            config.min_fingertip_height_m,
            f"{what}: fingertips {zmin[i]:.4f} m above the table (sample {i})",
        )


def _check_joint_limits(Q: np.ndarray, config: SafetyConfig, what: str) -> None:
    lim = config.limits
    below, above = lim[:, 0] - Q, Q - lim[:, 1]
    over = np.maximum(below, above)
    if np.any(over > _SLACK):
        i, j = np.unravel_index(int(np.argmax(over)), over.shape)
        bound = lim[j, 0] if below[i, j] > above[i, j] else lim[j, 1]
        raise SafetyViolation(
            "joint_limit",
            Q[i, j],
            bound,
            f"{what}: joint {j} = {Q[i, j]:.4f} rad outside "
            f"[{lim[j, 0]:.4f}, {lim[j, 1]:.4f}] rad (sample {i})",
        )


def _check_links(Q: np.ndarray, config: SafetyConfig, what: str) -> None:
    """Elbow and wrist frames above the table for joints Q (N, 6); raises on the lowest."""
    z = link_heights_m(Q).min(axis=-1)
    if np.any(z < config.min_link_height_m - _SLACK):
        i = int(np.argmin(z))
        raise SafetyViolation(
            "link_height",
            z[i],
            config.min_link_height_m,
            f"{what}: an arm link {z[i]:.4f} m above the table (sample {i})",
        )


def check_pose_target(T_base_tcp: np.ndarray, config: SafetyConfig) -> None:
    """Validate a TCP target (4, 4): a rigid transform inside the box, off the base axis,
    fingertips above the table. Raises SafetyViolation."""
    try:
        T = check_transform(T_base_tcp, "T_base_tcp")
    except PoseError as e:
        raise SafetyViolation("malformed", 0, 0, str(e)) from e
    _check_poses(T[None], config, "pose target")


def check_joint_target(q_rad: np.ndarray, config: SafetyConfig) -> None:
    """Validate a joint target (6,) [rad]: limits, then the TCP it implies. Raises."""
    q = np.asarray(q_rad, dtype=float)
    if q.shape != (6,) or not np.all(np.isfinite(q)):
        raise SafetyViolation("malformed", 0, 0, f"q_rad must be 6 finite values, got {q!r}")
    _check_joint_limits(q[None], config, "joint target")
    _check_poses(fk(q, config.T_flange_tcp)[None], config, "joint target")
    _check_links(q[None], config, "joint target")


def check_speeds(kind: str, speed: float, accel: float, config: SafetyConfig) -> None:
    """Validate a command's speed/accel caps; kind "joint" (rad/s, any joint) or "linear"."""
    if kind == "joint":
        caps = (min(config.joint_max_speed_rad_s), min(config.joint_max_accel_rad_s2))
        rules = ("joint_speed", "joint_accel")
    elif kind == "linear":
        caps = (config.max_tcp_speed_m_s, config.max_tcp_accel_m_s2)
        rules = ("tcp_speed", "tcp_accel")
    else:
        raise SafetyViolation("malformed", 0, 0, f"kind must be 'joint' or 'linear', got {kind!r}")
    for value, cap, rule in zip((speed, accel), caps, rules, strict=True):
        if not (math.isfinite(value) and value > 0):
            raise SafetyViolation("malformed", value, cap, f"{rule} must be finite and > 0")
        if value > cap + _SLACK:
            raise SafetyViolation(rule, value, cap, f"commanded {rule} {value:.4g} over the cap")


def check_trajectory(trajectory, config: SafetyConfig) -> None:
    """Validate a sampled joint trajectory (``.t_s`` (N,) [s], ``.q_rad`` (N, 6) [rad]) in full.

    Joint limits and TCP rules at every sample; joint and TCP speed/acceleration from finite
    differences (an interval average never exceeds the true peak, so a compliant trajectory
    never fails). Raises SafetyViolation naming the first rule broken.
    """
    t = np.asarray(trajectory.t_s, dtype=float)
    Q = np.asarray(trajectory.q_rad, dtype=float)
    if t.ndim != 1 or Q.shape != (t.shape[0], 6) or not np.all(np.isfinite(Q)):
        raise SafetyViolation(
            "malformed",
            0,
            0,
            f"trajectory needs t_s (N,), finite q (N, 6); got {t.shape}, {Q.shape}",
        )
    _check_joint_limits(Q, config, "trajectory")
    T = fk(Q, config.T_flange_tcp)
    _check_poses(T, config, "trajectory")
    _check_links(Q, config, "trajectory")
    if len(t) < 2:
        return
    dt = np.diff(t)
    if np.any(dt <= 0):
        raise SafetyViolation("malformed", float(dt.min()), 0, "t_s must increase")
    for rule, X, cap in (
        ("joint", Q, np.array(config.joint_max_speed_rad_s)),
        ("tcp", T[:, :3, 3], None),
    ):
        V = np.diff(X, axis=0) / dt[:, None]
        speed = np.abs(V) if rule == "joint" else np.linalg.norm(V, axis=1, keepdims=True)
        limit = cap if cap is not None else np.array([config.max_tcp_speed_m_s])
        _raise_over(f"{rule}_speed", speed, limit)
        if len(t) > 2:
            Acc = np.diff(V, axis=0) / (0.5 * (dt[1:] + dt[:-1]))[:, None]
            acc = np.abs(Acc) if rule == "joint" else np.linalg.norm(Acc, axis=1, keepdims=True)
            alim = (
                np.array(config.joint_max_accel_rad_s2)
                if rule == "joint"
                else np.array([config.max_tcp_accel_m_s2])
            )
            _raise_over(f"{rule}_accel", acc, alim)


def _raise_over(rule: str, value: np.ndarray, limit: np.ndarray) -> None:
    ratio = value / limit
    if np.any(value > limit * (1 + 1e-6) + _SLACK):
        i, j = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        raise SafetyViolation(
            rule,
            value[i, j],
            limit[j],
            f"trajectory {rule} {value[i, j]:.4g} over the cap (interval {i})",
        )


def check_plan(
    commands: list[Command], q_start_rad: np.ndarray, config: SafetyConfig, dt_s: float = 0.008
) -> None:
    """Validate a whole command list before the first command is sent.

    Each command's targets and caps, then the joint trajectory it implies (chained from
    q_start_rad), then the gripper openings. Raises SafetyViolation; nothing is executed here.
    """
    check_joint_target(q_start_rad, config)
    for i, cmd in enumerate(commands):
        if isinstance(cmd, JointMove):
            check_speeds("joint", cmd.speed_rad_s, cmd.accel_rad_s2, config)
            check_joint_target(cmd.q_goal_rad, config)
        elif isinstance(cmd, LinearMove):
            check_speeds("linear", cmd.speed_m_s, cmd.accel_m_s2, config)
            check_pose_target(cmd.T_base_tcp, config)
        elif isinstance(cmd, GripperMove):
            if not (math.isfinite(cmd.opening_m) and 0.0 <= cmd.opening_m <= config.stroke_m):
                raise SafetyViolation(
                    "malformed",
                    cmd.opening_m,
                    config.stroke_m,
                    f"command {i}: gripper opening outside [0, stroke]",
                )
        else:
            raise SafetyViolation("malformed", i, 0, f"command {i}: unknown type {type(cmd)}")
    try:
        trajs = expand_commands(commands, q_start_rad, config.T_flange_tcp, dt_s, config.limits)
    except MotionError as e:
        raise SafetyViolation("motion", e.index if e.index is not None else -1, 0, str(e)) from e
    for traj in trajs:
        if traj is not None:
            check_trajectory(traj, config)


def execute_checked(backend, commands: list[Command], config: SafetyConfig) -> list[bool]:
    """Validate the whole plan from the backend's current joints, then send it command by
    command (``manipulation.backends.base.RobotBackend``). Nothing is sent if any check fails.

    Returns, per GripperMove, whether the fingers stopped on an object.
    """
    q_now = np.asarray(backend.get_state().q_rad, dtype=float)
    check_plan(commands, q_now, config)
    detected: list[bool] = []
    for cmd in commands:
        if isinstance(cmd, JointMove):
            backend.move_joints(
                np.asarray(cmd.q_goal_rad, float), cmd.speed_rad_s, cmd.accel_rad_s2
            )
        elif isinstance(cmd, LinearMove):
            backend.move_linear(np.asarray(cmd.T_base_tcp, float), cmd.speed_m_s, cmd.accel_m_s2)
        else:
            detected.append(bool(backend.set_gripper(cmd.opening_m, cmd.speed_m_s, cmd.force_n)))
    return detected
