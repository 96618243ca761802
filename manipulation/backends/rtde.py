"""RobotBackend for a real UR10e through ur_rtde (imported only inside this module's methods).

Connection: a raw-socket handshake with a deadline runs first, because ur_rtde's constructors
hold the Python GIL and block for minutes on a controller that accepts but never answers; only
a controller that answered gets the real constructors. Every exit path disconnects.
Motion: moves run asynchronously and are watched every ``monitor_period_s`` against the plan:
protective/emergency stop, lost or stale connection, program stopped, deviation from the
straight path, overrun. Any anomaly or Ctrl-C sends stopJ/stopL and raises BackendError.
The communication watchdog is armed at connect and kicked in every monitor cycle.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np

from manipulation import safety
from manipulation.backends.base import BackendError, NotConnectedError, RobotBackend, RobotState
from manipulation.backends.rtde_session import (
    RETIRED,
    Heartbeat,
    handshake,
    safety_stop_reason,
    segment_distance,
    trapezoid_s,
    with_deadline,
)
from manipulation.gripper import DEFAULT_GRIPPER
from manipulation.kinematics import fk
from manipulation.transforms import T_to_pose_vector, check_transform, pose_vector_to_T


def conservative_safety() -> safety.SafetyConfig:
    """The sim envelope with real-robot speed caps: 0.1 m/s TCP, 0.5 rad/s joints."""
    return safety.SafetyConfig(
        max_tcp_speed_m_s=0.1,
        max_tcp_accel_m_s2=0.5,
        joint_max_speed_rad_s=(0.5,) * 6,
        joint_max_accel_rad_s2=(1.0,) * 6,
    )


@dataclass(frozen=True)
class RTDEConfig:
    """host: controller address. Times in [s], tolerances in [m] / [rad], payload [kg], [m].

    deviation_m / deviation_rad: allowed distance of the measured TCP (moveL) or joints (moveJ)
    from the straight planned path; reach_m / reach_rad: final error allowed.
    """

    host: str
    connect_timeout_s: float = 3.0
    reconnect_attempts: int = 2
    watchdog_hz: float = 5.0  # the arm halts 0.2 s after this process stops kicking
    idle_watchdog_hz: float = 0.5  # ... or 2 s while it holds still (RTDEBackend.idle)
    monitor_period_s: float = 0.01
    stale_after_s: float = 0.2
    deviation_m: float = 0.01
    deviation_rad: float = 0.02
    reach_m: float = 0.001
    reach_rad: float = 0.002
    overrun_factor: float = 1.5
    overrun_margin_s: float = 2.0
    stop_timeout_s: float = 0.5
    stop_decel_m_s2: float = 2.0
    stop_decel_rad_s2: float = 3.0
    payload_kg: float = 0.925  # 2F-85 mass
    payload_cog_m: tuple[float, float, float] = (0.0, 0.0, 0.058)
    safety: safety.SafetyConfig = field(default_factory=conservative_safety)

    def __post_init__(self) -> None:
        for name in (
            "connect_timeout_s",
            "watchdog_hz",
            "idle_watchdog_hz",
            "monitor_period_s",
            "stale_after_s",
            "deviation_m",
            "deviation_rad",
            "reach_m",
            "reach_rad",
            "stop_timeout_s",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"RTDEConfig.{name} must be finite and > 0, got {v}")
        if 1.0 / self.watchdog_hz <= 2 * self.monitor_period_s:
            raise ValueError("watchdog period must exceed two monitor periods")
        if self.idle_watchdog_hz > self.watchdog_hz:
            raise ValueError("idle_watchdog_hz must not exceed watchdog_hz")
        if not 0 <= self.reconnect_attempts <= 10:
            raise ValueError(f"reconnect_attempts must be in 0..10, got {self.reconnect_attempts}")


class RTDEBackend(RobotBackend):
    """A UR10e through ur_rtde. ``gripper``: an optional RobotiqGripper (connected here)."""

    name = "rtde"

    def __init__(self, config: RTDEConfig, gripper=None):
        self.config = config
        self.gripper = gripper
        self._c = None  # rtde_control.RTDEControlInterface
        self._r = None  # rtde_receive.RTDEReceiveInterface
        self._last_kind = "joint"
        self._gripper_opening_m = DEFAULT_GRIPPER.stroke_m
        self._gripper_object = False
        self._lock = threading.Lock()  # one control command at a time
        self._heartbeat: Heartbeat | None = None
        self._idle_depth = 0  # > 0 inside idle(): the watchdog is relaxed between moves

    # ----- connection -----
    def connect(self) -> None:
        errors = []
        for attempt in range(self.config.reconnect_attempts + 1):
            try:
                self._connect_once()
                return
            except BackendError as err:
                errors.append(str(err))
                self.disconnect()
                if "stalled" in str(err):
                    break  # retrying a hung controller only adds waiting
                time.sleep(min(0.5 * (attempt + 1), 2.0))
        raise BackendError("could not connect: " + " | ".join(errors))

    def _connect_once(self) -> None:
        import rtde_control
        import rtde_receive

        host, timeout = self.config.host, self.config.connect_timeout_s
        # A fresh lock per session: a call abandoned in a dead session must not block this one.
        self._lock = threading.Lock()
        handshake(host, timeout)
        self._r = with_deadline(
            lambda: rtde_receive.RTDEReceiveInterface(host), timeout, "RTDEReceiveInterface()"
        )
        self._c = with_deadline(
            lambda: rtde_control.RTDEControlInterface(host), timeout, "RTDEControlInterface()"
        )
        pose = T_to_pose_vector(self.config.safety.T_flange_tcp)
        self._require(self._c.setTcp(pose.tolist()), "setTcp")
        self._require(
            self._c.setPayload(self.config.payload_kg, list(self.config.payload_cog_m)),
            "setPayload",
        )
        # Kicks flow before the watchdog is armed, so no gap can trip it; every command takes
        # the lock so a kick never lands inside another command's register handshake.
        self._heartbeat = Heartbeat(
            self._c.kickWatchdog, self._lock, 1.0 / (5.0 * self.config.watchdog_hz)
        )
        with self._lock:
            self._require(self._c.setWatchdog(self.config.watchdog_hz), "setWatchdog")
        if self.gripper is not None:
            self.gripper.connect()
            self.gripper.activate()

    def disconnect(self) -> None:
        errors = []
        if self._heartbeat is not None:
            self._heartbeat.stop()
            self._heartbeat = None
        c, r, self._c, self._r = self._c, self._r, None, None
        RETIRED.extend(x for x in (c, r) if x is not None)
        # Bounded steps (ur_rtde's own disconnect sleeps 0.5 s): at most 4.5 s in all.
        live = c is not None and c.isConnected()
        for what, fn, limit_s in (
            ("stopScript", getattr(c, "stopScript", None) if live else None, 1.0),
            ("control disconnect", getattr(c, "disconnect", None), 1.5),
            ("receive disconnect", getattr(r, "disconnect", None), 1.0),
            ("gripper disconnect", getattr(self.gripper, "disconnect", None), 1.0),
        ):
            if fn is None:
                continue
            try:
                with_deadline(fn, limit_s, what)
            except BackendError as err:
                errors.append(str(err))
        if errors:
            raise BackendError("disconnect incomplete: " + "; ".join(errors))

    def reconnect(self) -> None:
        try:
            self.disconnect()
        except BackendError:
            pass  # the old session is gone either way
        self.connect()

    @property
    def is_connected(self) -> bool:
        return (
            self._c is not None
            and self._r is not None
            and self._c.isConnected()
            and self._r.isConnected()
        )

    def _interfaces(self):
        if self._c is None or self._r is None:
            raise NotConnectedError("RTDEBackend is not connected; call connect() first")
        return self._c, self._r

    def _set_watchdog(self, hz: float) -> None:
        c, _ = self._interfaces()
        with self._lock:
            self._require(c.setWatchdog(hz), "setWatchdog")

    @contextlib.contextmanager
    def idle(self):
        """The arm holds still: the watchdog allows 1 / idle_watchdog_hz between kicks (a
        forward pass or a plot can starve the kick thread for longer than 0.2 s on a busy
        machine, and a watchdog stop then refuses the next move); each move inside arms the
        strict limit for its duration; the strict limit is back when the stretch ends."""
        self._idle_depth += 1
        if self._idle_depth == 1:
            self._set_watchdog(self.config.idle_watchdog_hz)
        try:
            yield self
        finally:
            self._idle_depth -= 1
            if self._idle_depth == 0 and self._c is not None and self._c.isConnected():
                self._set_watchdog(self.config.watchdog_hz)

    @staticmethod
    def _require(ok: bool, what: str) -> None:
        if not ok:
            raise BackendError(f"{what} was refused by the controller")

    # ----- state -----
    def get_state(self) -> RobotState:
        if self.gripper is not None and self.gripper.is_connected:
            self._gripper_opening_m = self.gripper.opening_m()
            self._gripper_object = self.gripper.object_detected()
        return self.get_arm_state()

    def get_arm_state(self) -> RobotState:
        """RTDE's receive stream only (the gripper socket is the moving thread's)."""
        _, r = self._interfaces()
        return RobotState(
            q_rad=np.array(r.getActualQ()),
            qd_rad_s=np.array(r.getActualQd()),
            T_base_tcp=pose_vector_to_T(np.array(r.getActualTCPPose())),
            gripper_opening_m=self._gripper_opening_m,
            gripper_object_detected=self._gripper_object,
            protective_stop=bool(r.isProtectiveStopped()),
            emergency_stop=bool(r.isEmergencyStopped()),
        )

    # ----- motion -----
    def move_joints(self, q_rad: np.ndarray, speed_rad_s: float, accel_rad_s2: float) -> None:
        q = np.asarray(q_rad, dtype=float)
        safety.check_joint_target(q, self.config.safety)
        safety.check_speeds("joint", speed_rad_s, accel_rad_s2, self.config.safety)
        c, r = self._interfaces()
        q0 = np.array(r.getActualQ())
        duration = trapezoid_s(float(np.max(np.abs(q - q0))), speed_rad_s, accel_rad_s2)
        self._last_kind = "joint"

        def deviation() -> str | None:
            d = segment_distance(np.array(r.getActualQ()), q0, q)
            return (
                f"joints {d:.4f} rad off the planned path"
                if d > self.config.deviation_rad
                else None
            )

        self._run(
            lambda: c.moveJ(q.tolist(), speed_rad_s, accel_rad_s2, True),
            "moveJ",
            duration,
            deviation,
        )
        err = float(np.max(np.abs(np.array(r.getActualQ()) - q)))
        if err > self.config.reach_rad:
            raise BackendError(f"moveJ ended {err:.4f} rad from the target")

    def move_linear(self, T_base_tcp: np.ndarray, speed_m_s: float, accel_m_s2: float) -> None:
        T = check_transform(T_base_tcp, "T_base_tcp")
        safety.check_pose_target(T, self.config.safety)
        safety.check_speeds("linear", speed_m_s, accel_m_s2, self.config.safety)
        c, r = self._interfaces()
        p0 = np.array(r.getActualTCPPose())[:3]
        p1 = T[:3, 3]
        duration = trapezoid_s(float(np.linalg.norm(p1 - p0)), speed_m_s, accel_m_s2)
        self._last_kind = "linear"

        def deviation() -> str | None:
            d = segment_distance(np.array(r.getActualTCPPose())[:3], p0, p1)
            return (
                f"TCP {d * 1000:.1f} mm off the planned line"
                if d > self.config.deviation_m
                else None
            )

        pose = T_to_pose_vector(T).tolist()
        self._run(lambda: c.moveL(pose, speed_m_s, accel_m_s2, True), "moveL", duration, deviation)
        err = float(np.linalg.norm(np.array(r.getActualTCPPose())[:3] - p1))
        if err > self.config.reach_m:
            raise BackendError(f"moveL ended {err * 1000:.2f} mm from the target")

    def _run(self, start, what: str, duration_s: float, deviation) -> None:
        if not self._idle_depth:
            return self._run_guarded(start, what, duration_s, deviation)
        self._set_watchdog(self.config.watchdog_hz)  # a move inside an idle stretch: strict
        try:
            return self._run_guarded(start, what, duration_s, deviation)
        finally:
            if self._c is not None and self._c.isConnected():
                with contextlib.suppress(BackendError, RuntimeError):
                    self._set_watchdog(self.config.idle_watchdog_hz)

    def _run_guarded(self, start, what: str, duration_s: float, deviation) -> None:
        c, r = self._interfaces()
        cfg = self.config
        try:
            with self._lock:
                self._require(start(), what)
            t0 = time.monotonic()
            t_end = t0 + duration_s * cfg.overrun_factor + cfg.overrun_margin_s
            last_stamp, last_change = r.getTimestamp(), t0
            while True:
                now = time.monotonic()
                reason = safety_stop_reason(r)
                if reason:
                    raise BackendError(f"{what}: {reason}")
                if not (c.isConnected() and r.isConnected()):
                    raise BackendError(f"{what}: connection to the controller lost")
                stamp = r.getTimestamp()
                if stamp != last_stamp:
                    last_stamp, last_change = stamp, now
                elif now - last_change > cfg.stale_after_s:
                    raise BackendError(
                        f"{what}: no robot data for {now - last_change:.2f} s "
                        f"(connection lost or controller stalled)"
                    )
                if not c.isProgramRunning():
                    # The two RTDE streams are not in lockstep: give the safety bits a moment
                    # to explain why the program ended.
                    t_wait = time.monotonic() + 5 * cfg.monitor_period_s
                    while not reason and time.monotonic() < t_wait:
                        time.sleep(cfg.monitor_period_s / 2)
                        reason = safety_stop_reason(r)
                    raise BackendError(f"{what}: {reason or 'the control script stopped running'}")
                problem = deviation()
                if problem:
                    raise BackendError(f"{what}: {problem}")
                if c.getAsyncOperationProgress() < 0:
                    return
                if now > t_end:
                    raise BackendError(
                        f"{what}: still moving {now - t0:.1f} s after start "
                        f"(planned {duration_s:.1f} s)"
                    )
                time.sleep(cfg.monitor_period_s)
        except KeyboardInterrupt:
            self._stop_quietly()
            raise
        except BackendError:
            self._stop_quietly()
            raise
        except RuntimeError as err:  # ur_rtde raises RuntimeError on socket failures
            self._stop_quietly()
            raise BackendError(f"{what}: {err}") from err

    def _stop_quietly(self) -> None:
        try:
            self.stop()
        except BackendError:
            pass  # the original error is the one to report

    def stop(self) -> None:
        c, _ = self._interfaces()
        cfg = self.config
        linear = self._last_kind == "linear"
        what = "stopL" if linear else "stopJ"

        def send() -> None:
            if not self._lock.acquire(timeout=cfg.stop_timeout_s):
                raise BackendError(f"{what}: another control command is stuck")
            try:
                ok = (
                    c.stopL(cfg.stop_decel_m_s2, False)
                    if linear
                    else c.stopJ(cfg.stop_decel_rad_s2, False)
                )
            finally:
                self._lock.release()
            return ok

        with_deadline(send, cfg.stop_timeout_s, what)

    def set_gripper(self, opening_m: float, speed_m_s: float = 0.1, force_n: float = 60.0) -> bool:
        if self.gripper is None:
            raise BackendError("RTDEBackend has no gripper configured")
        self._interfaces()
        self._gripper_object = bool(self.gripper.move(opening_m, speed_m_s, force_n))
        self._gripper_opening_m = self.gripper.opening_m()
        return self._gripper_object

    def tcp_pose_for(self, q_rad: np.ndarray) -> np.ndarray:
        """T_base_tcp (4, 4) the controller will report at q_rad (6,) with this TCP."""
        return fk(np.asarray(q_rad, float), self.config.safety.T_flange_tcp)
