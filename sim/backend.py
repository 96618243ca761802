"""SimBackend: the RobotBackend ABC on a MuJoCo ``sim.world.World``.

Moves are blocking, as on the real arm: a joint move streams the time-parametrised trajectory of
``manipulation.motion.plan_joint_trajectory`` to the arm's position servos, one sample per physics
step (``model.opt.timestep``); a linear move streams the IK-tracked straight line of
``plan_linear_path``. Both then settle on the goal. Every command is validated against
``manipulation.safety`` (target, caps and the whole sampled trajectory) before the first step, so
a refused command moves nothing (``SafetyViolation``). A robot-table contact during a command
halts the arm, latches a protective stop and raises ``TableContactError``.

Frames: world = robot base frame, so ``T_base_tcp`` is the world TCP site pose [m].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from manipulation.backends.base import BackendError, NotConnectedError, RobotBackend, RobotState
from manipulation.kinematics import fk
from manipulation.motion import (
    JointTrajectory,
    MotionError,
    plan_joint_trajectory,
    plan_linear_path,
)
from manipulation.safety import (
    SafetyConfig,
    SafetyViolation,
    check_joint_target,
    check_pose_target,
    check_speeds,
    check_trajectory,
)
from sim import robot_model as rm


class TableContactError(BackendError):
    """The robot touched the table during a command; the arm was halted (protective stop)."""


class SettleError(BackendError):
    """The arm did not reach its goal within the settle timeout."""


class SimBackendConfigError(ValueError):
    """A SimBackendConfig field was out of range."""


@dataclass(frozen=True)
class SimBackendConfig:
    """settle_tol_rad / settle_vel_rad_s: a move is settled when every joint is within this of
        its goal [rad] and slower than this [rad/s].
    settle_timeout_s: longest settle after a trajectory [s]; settle_fail_rad: a joint still
        farther than this from its goal at the timeout raises SettleError [rad].
    gripper_timeout_s: longest gripper command [s]; gripper_still_m_s: fingers count as stopped
        below this opening rate [m/s]; gripper_stall_m: a closing gripper that stops this far
        above its target while touching an object reports "object detected" [m].
    trace_every_s: trace sample period [s] (0 disables the trace).
    linear_plan_dt_s: IK sample period of a linear move [s]; the joint path between samples is
        interpolated linearly at the physics step (a 0.05 m/s line moves 0.4 mm a sample)."""

    settle_tol_rad: float = 5e-4
    settle_vel_rad_s: float = 0.01
    settle_timeout_s: float = 1.5
    settle_fail_rad: float = 0.01
    gripper_timeout_s: float = 2.0
    gripper_still_m_s: float = 0.002
    gripper_stall_m: float = 0.002
    trace_every_s: float = 0.01
    linear_plan_dt_s: float = 0.008

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise SimBackendConfigError(f"SimBackendConfig.{name} must be finite >= 0: {value}")
        for name in ("settle_tol_rad", "settle_timeout_s", "gripper_timeout_s", "linear_plan_dt_s"):
            if getattr(self, name) <= 0.0:
                raise SimBackendConfigError(f"SimBackendConfig.{name} must be > 0")


class TraceSample(NamedTuple):
    """One trace row: sim time t_s [s], q_rad (6,), T_base_tcp (4, 4), gripper_opening_m [m],
    table_contact, and the command (``"joint"``, ``"linear"``, ``"gripper"``, ``"stop"``)."""

    t_s: float
    q_rad: np.ndarray
    T_base_tcp: np.ndarray
    gripper_opening_m: float
    table_contact: bool
    command: str


class SimBackend(RobotBackend):
    """A UR10e with gripper in a ``sim.world.World`` (which must have the robot)."""

    name = "sim"

    def __init__(
        self,
        world,
        safety: SafetyConfig | None = None,
        config: SimBackendConfig | None = None,
    ) -> None:
        import mujoco

        if not getattr(world, "has_robot", False):
            raise BackendError("SimBackend needs a World whose scene has the robot (robot: true)")
        self.world = world
        self.safety = SafetyConfig() if safety is None else safety
        self.config = SimBackendConfig() if config is None else config
        m = world.model
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in rm.JOINT_NAMES]
        self._arm_dof = np.array([m.jnt_dofadr[j] for j in jids])
        self._grip_act = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_ACTUATOR, rm.GRIPPER_ACTUATOR)
        self._grip_force_max_n = float(m.actuator_forcerange[self._grip_act, 1])
        self._object_names = tuple(o.name for o in world.objects)
        self._connected = False
        self._protective_stop = False
        self._grip_target_m: float | None = None  # set by a closing command, None after opening
        self._trace: list[TraceSample] = []
        self._trace_every = max(1, round(self.config.trace_every_s / m.opt.timestep))
        self._steps_since_trace = 0
        self._warn_base = 0
        self._grace_steps = max(1, round(0.05 / m.opt.timestep))
        self._contact_grace = 0  # steps of contact tolerance left (recovery)
        self._steps = 0
        self._physics_wall_s = 0.0

    # ---- connection and state --------------------------------------------------------------
    def connect(self) -> None:
        self._connected = True
        self._warn_base = self._warning_count()

    def disconnect(self) -> None:
        self._connected = False

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def dt_s(self) -> float:
        """Physics (and streaming) period [s]."""
        return float(self.world.model.opt.timestep)

    def _need(self, moving: bool = True) -> None:
        if not self._connected:
            raise NotConnectedError("SimBackend is not connected: call connect() first")
        if moving and self._protective_stop:
            raise BackendError("protective stop latched after a fault: call clear_fault() first")

    def get_state(self) -> RobotState:
        self._need(moving=False)
        w = self.world
        return RobotState(
            q_rad=w.arm_q(),
            qd_rad_s=w.data.qvel[self._arm_dof].copy(),
            T_base_tcp=w.T_world_tcp(),
            gripper_opening_m=w.gripper_opening_m(),
            gripper_object_detected=self._detected(),
            protective_stop=self._protective_stop,
        )

    def _detected(self) -> bool:
        """Live, like the Robotiq's object status: the fingers were told to close, stopped
        gripper_stall_m above their target and touch an object (False once it slips out)."""
        w = self.world
        return bool(
            self._grip_target_m is not None
            and w.gripper_opening_m() > self._grip_target_m + self.config.gripper_stall_m
            and any(w.gripper_touches(n) for n in self._object_names)
        )

    def clear_fault(self) -> None:
        """Release a latched protective stop (the arm holds where it stopped); the next command
        may move the robot out of its table contact."""
        self._protective_stop = False
        self._contact_grace = self._grace_steps

    def _start_command(self) -> None:
        if self.world.table_contact():
            self._contact_grace = self._grace_steps

    # ---- trace -------------------------------------------------------------------------------
    @property
    def trace(self) -> tuple[TraceSample, ...]:
        return tuple(self._trace)

    @property
    def physics_stats(self) -> tuple[int, float]:
        """(physics steps taken by commands, wall time spent inside mj_step [s])."""
        return self._steps, self._physics_wall_s

    def clear_trace(self) -> None:
        self._trace.clear()

    def _record(self, command: str, contact: bool, force: bool = False) -> None:
        if self.config.trace_every_s <= 0.0:
            return
        self._steps_since_trace += 1
        if not force and self._steps_since_trace < self._trace_every:
            return
        self._steps_since_trace = 0
        w = self.world
        self._trace.append(
            TraceSample(
                w.time_s, w.arm_q(), w.T_world_tcp(), w.gripper_opening_m(), contact, command
            )
        )

    # ---- stepping ----------------------------------------------------------------------------
    def _warning_count(self) -> int:
        return int(sum(w.number for w in self.world.data.warning))

    def _step(self, command: str) -> None:
        """One physics step; a new table contact halts the arm and raises TableContactError.
        A command that starts in contact, or the first after clear_fault(), may move out of it:
        contacts are tolerated until 50 ms have passed without one."""
        w = self.world
        t0 = time.perf_counter()
        w.step(1)
        self._physics_wall_s += time.perf_counter() - t0
        self._steps += 1
        contact = self.world.table_contact()
        self._record(command, contact)
        if self._contact_grace > 0:
            self._contact_grace = self._grace_steps if contact else self._contact_grace - 1
        elif contact:
            self._halt(command)
            self._protective_stop = True
            p = w.T_world_tcp()[:3, 3]
            raise TableContactError(
                f"{command} move: robot touched the table at t={w.time_s:.3f} s "
                f"(TCP at {np.round(p, 4).tolist()} m); arm halted"
            )

    def _check_warnings(self, command: str) -> None:
        n = self._warning_count()
        if n > self._warn_base:
            self._warn_base = n
            self._halt(command)
            self._protective_stop = True
            raise BackendError(f"{command} move: MuJoCo warnings {self.world.warnings()}")

    def _halt(self, command: str) -> None:
        self.world.set_arm_targets(self.world.arm_q())
        self._record(command, self.world.table_contact(), force=True)

    def _stream(self, traj: JointTrajectory, command: str) -> None:
        """Send each sample as the servo target for one step, then settle on the last one."""
        w, cfg = self.world, self.config
        self._start_command()
        for q in _resample(traj, self.dt_s)[1:]:
            w.set_arm_targets(q)
            self._step(command)
        q_goal = traj.q_rad[-1]
        w.set_arm_targets(q_goal)
        for _ in range(max(1, round(cfg.settle_timeout_s / self.dt_s))):
            err = np.abs(w.arm_q() - q_goal)
            vel = np.abs(w.data.qvel[self._arm_dof])
            if err.max() < cfg.settle_tol_rad and vel.max() < cfg.settle_vel_rad_s:
                break
            self._step(command)
        self._check_warnings(command)
        err = float(np.abs(w.arm_q() - q_goal).max())
        if err > cfg.settle_fail_rad:
            raise SettleError(
                f"{command} move: joint error {err:.4f} rad after settling "
                f"(> {cfg.settle_fail_rad} rad)"
            )

    # ---- commands ------------------------------------------------------------------------------
    def move_joints(self, q_rad: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> None:
        """Joint move to q_rad (6,) [rad]; speed/accel caps [rad/s], [rad/s^2]. Validated in full
        (caps, target, every trajectory sample) before anything moves."""
        self._need()
        check_speeds("joint", speed_rad_s, accel_rad_s2, self.safety)
        check_joint_target(q_rad, self.safety)
        q_now = self.world.arm_q()
        traj = plan_joint_trajectory(
            q_now, np.asarray(q_rad, float), speed_rad_s, accel_rad_s2, self.dt_s
        )
        check_trajectory(traj, self.safety)
        self._stream(traj, "joint")

    def move_linear(self, T_base_tcp: np.ndarray, speed_m_s: float, accel_m_s2: float) -> None:
        """Straight TCP line to T_base_tcp (4, 4) [m]; caps [m/s], [m/s^2]. Validated in full
        (caps, target, trackability, every sample) before anything moves."""
        self._need()
        check_speeds("linear", speed_m_s, accel_m_s2, self.safety)
        check_pose_target(T_base_tcp, self.safety)
        q_now = self.world.arm_q()
        T_ft = self.safety.T_flange_tcp
        try:
            path = plan_linear_path(
                fk(q_now, T_ft),
                np.asarray(T_base_tcp, float),
                q_now,
                T_ft,
                speed_m_s,
                accel_m_s2,
                joint_max_speed_rad_s=np.array(self.safety.joint_max_speed_rad_s),
                dt_s=self.config.linear_plan_dt_s,
                limits_rad=self.safety.limits,
            )
        except MotionError as e:
            raise SafetyViolation("motion", -1, 0, f"linear move: {e}") from e
        check_trajectory(path.traj, self.safety)
        self._stream(path.traj, "linear")

    def set_gripper(self, opening_m: float, speed_m_s: float = 0.1, force_n: float = 60.0) -> bool:
        """Drive the fingers to opening_m [m] at speed_m_s [m/s] (opening rate) squeezing with at
        most force_n [N] per pad (capped at the model's limit). Returns True when a closing
        gripper stalled on an object above its target."""
        self._need()
        for name, value, low, high in (
            ("opening_m", opening_m, 0.0, self.safety.stroke_m),
            ("speed_m_s", speed_m_s, 1e-6, math.inf),
            ("force_n", force_n, 1e-6, math.inf),
        ):
            if not (math.isfinite(value) and low <= value <= high):
                raise SafetyViolation(
                    "malformed", value, high, f"gripper {name} = {value} outside [{low}, {high}]"
                )
        w, cfg = self.world, self.config
        m = w.model
        f = min(force_n, self._grip_force_max_n)
        m.actuator_forcerange[self._grip_act] = (-f, f)
        self._start_command()
        # the measured opening can sit a few mm outside [0, stroke] (pads pressed together or
        # into an object); ramp from the nearest commandable value
        start = min(max(w.gripper_opening_m(), 0.0), self.safety.stroke_m)
        closing = opening_m < start
        delta = opening_m - start
        ramp_steps = max(1, math.ceil(abs(delta) / (speed_m_s * self.dt_s)))
        still_needed = max(1, round(0.05 / self.dt_s))  # 50 ms without motion = stopped
        still = 0
        prev = start
        for k in range(1, max(ramp_steps, round(cfg.gripper_timeout_s / self.dt_s)) + 1):
            w.set_gripper(float(start + delta * min(1.0, k / ramp_steps)))
            self._step("gripper")
            now = w.gripper_opening_m()
            still = still + 1 if abs(now - prev) < cfg.gripper_still_m_s * self.dt_s else 0
            prev = now
            if k >= ramp_steps and still >= still_needed:
                break
        self._check_warnings("gripper")
        self._grip_target_m = float(opening_m) if closing else None
        return self._detected()

    def stop(self) -> None:
        """Hold the arm where it is (moves are blocking, so nothing is in flight between them)."""
        self._need(moving=False)
        self._halt("stop")


def _resample(traj: JointTrajectory, dt_s: float) -> np.ndarray:
    """Joint samples (M, 6) of traj every dt_s [s] (linear interpolation), ending on its goal."""
    if len(traj.t_s) < 2:
        return traj.q_rad
    n = max(1, math.ceil(traj.duration_s / dt_s - 1e-9))
    t = np.minimum(np.arange(n + 1) * dt_s, traj.t_s[-1])
    return np.stack([np.interp(t, traj.t_s, traj.q_rad[:, j]) for j in range(6)], axis=1)
