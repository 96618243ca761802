"""A verified top-down pick on any RobotBackend: plan, check, open, pre-grasp, approach, close,
lift, verify.

The verification here is what any backend can report: the gripper stalled on something when it
closed and is still held open by it after the lift (it did not close on air, the object did not
slip out). The ground-truth check that the object rose belongs to whoever owns the world (the
sim episode / benchmark). Poses are ``T_base_tcp`` in the robot base frame [m].
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np

from manipulation.backends.base import BackendError, NotConnectedError, RobotBackend
from manipulation.clearance import (
    BLOCKED_CLEARANCE_M,
    finger_clearance_m,
    outside_vessel,
    overhead_obstacle,
)
from manipulation.grasp import (
    GraspError,
    GraspPlan,
    pick_commands,
    plan_top_down_grasp,
    turned_grasp,
)
from manipulation.ik import ik_nearest
from manipulation.motion import Command, GripperMove, JointMove, LinearMove
from manipulation.pick_config import PickConfig, PickConfigError
from manipulation.place import PLACE_REASONS, PlaceError, PlaceHook, checked_place_commands
from manipulation.rim_grasp import plan_rim_grasp, rim_from_points, vessel_rim
from manipulation.safety import SafetyViolation, check_plan

__all__ = [
    "REASONS", "STAGES", "PickConfig", "PickConfigError", "PickResult",
    "checked_pick_commands", "checked_place_commands", "pick", "plan_grasp",
]  # fmt: skip

STAGES = (
    "plan", "check", "open", "pregrasp", "descend", "approach", "close", "lift", "verify",
    "raise", "carry", "lower", "release", "retreat", "done",
)  # fmt: skip

REASONS = (
    "bad_input",
    "too_wide",
    "too_flat",
    "too_small",
    "unreachable",
    "unsafe",
    "not_connected",
    "backend_fault",
    "grasp_failed",
    "dropped",
    "blocked",
    *PLACE_REASONS,
)


@dataclass(frozen=True)
class PickResult:
    """success: the object is held after the lift (backend-side evidence, see the module doc).
    stage: the last stage entered (one of STAGES; "done" on success); reason: None on success,
    else one of REASONS; message: the error text. plan: the grasp (None if planning failed).
    timings_s: wall time per stage [s]. T_base_tcp_at_grasp: TCP (4, 4) when the approach ended
    (just before closing); T_base_tcp_at_close: after closing. gripper_opening_m: opening after
    closing [m] (nan if not reached); object_detected: the gripper reported a stall on closing."""

    success: bool
    stage: str
    reason: str | None
    message: str
    plan: GraspPlan | None
    timings_s: dict[str, float]
    T_base_tcp_at_grasp: np.ndarray | None = None
    T_base_tcp_at_close: np.ndarray | None = None
    gripper_opening_m: float = float("nan")
    object_detected: bool = False


def plan_grasp(
    centroid_m: np.ndarray,
    q_current_rad: np.ndarray,
    *,
    obstacles_xy_m: np.ndarray | None = None,
    resting_points_m: np.ndarray | None = None,
    config: PickConfig = PickConfig(),
    **shape,
) -> GraspPlan:
    """``plan_candidate``, refused before anything moves when its open fingers would land on a
    neighbour (clearance under BLOCKED_CLEARANCE_M at every yaw tried), or something rests on
    the target (resting_points_m (R, 3), see PickConfig.load_classes): GraspError "blocked"."""
    hint = shape.get("class_hint")
    n_rest = 0 if resting_points_m is None else len(resting_points_m)
    if hint in config.load_classes and n_rest >= config.min_resting_points:
        raise GraspError("blocked", f"something rests on the {hint} ({n_rest} points stand on "
                         "its top): lifting it would spill it")  # fmt: skip
    plan = plan_candidate(centroid_m, q_current_rad, obstacles_xy_m=obstacles_xy_m,
                          config=config, **shape)  # fmt: skip
    palm = obstacles_xy_m  # a rim grasp's palm stands over the wall, not over the inside
    if plan.source == "rim":
        palm = outside_vessel(obstacles_xy_m, centroid_m, 0.5 * plan.length_m)
    if overhead_obstacle(plan.T_base_grasp, palm, config.gripper):
        raise GraspError(
            "blocked",
            f"something under the gripper's body (on the object, or a taller neighbour) is "
            f"higher than its underside at the grasp {np.round(plan.T_base_grasp[:3, 3], 3)} m "
            "(every yaw tried, turned too)",
            plan.width_m,
        )
    clear = finger_clearance_m(plan.T_base_grasp, plan.opening_m, obstacles_xy_m, config.gripper)
    if clear < BLOCKED_CLEARANCE_M:
        raise GraspError(
            "blocked",
            f"a neighbour stands {1e3 * clear:.1f} mm from a finger of the best grasp "
            f"(at {np.round(plan.T_base_grasp[:3, 3], 3)} m): the fingers would land on it",
            plan.width_m,
        )
    return _opened_wide(plan, obstacles_xy_m, config) if config.open_wide else plan


SLACK_STEP_M = 0.0025  # the openings tried between the stroke and the planned one [m]


def _opened_wide(plan: GraspPlan, obstacles, config: PickConfig) -> GraspPlan:
    """A body grasp with its fingers opened as wide as the stroke and the neighbours allow:
    the widest opening (in SLACK_STEP_M steps down from the stroke) whose fingers keep
    config.min_finger_clearance_m; unchanged for a rim grasp, an opening already at the
    stroke, or one whose fingers are already nearer a neighbour than that."""
    stroke, need = config.gripper.stroke_m, config.min_finger_clearance_m
    if plan.source not in ("extent", "points") or plan.opening_m >= stroke:
        return plan
    T = plan.T_base_grasp
    if finger_clearance_m(T, plan.opening_m, obstacles, config.gripper) < need:
        return plan
    for opening in np.arange(stroke, plan.opening_m, -SLACK_STEP_M):
        if finger_clearance_m(T, float(opening), obstacles, config.gripper) >= need:
            slack = float(opening) - plan.opening_m
            return replace(plan, opening_m=float(opening), slack_m=slack)
    return plan


def plan_candidate(
    centroid_m: np.ndarray,
    q_current_rad: np.ndarray,
    *,
    object_points_m: np.ndarray | None = None,
    extent_m: tuple[float, float, float] | None = None,
    principal_axis_xy: np.ndarray | None = None,
    class_hint: str | None = None,
    obstacles_xy_m: np.ndarray | None = None,
    config: PickConfig = PickConfig(),
) -> GraspPlan:
    """A body grasp, or a rim grasp for rim classes and for too-wide objects whose points show a
    thin-walled top. Raises GraspError (reason "too_wide" for wide objects without a rim).

    obstacles_xy_m (M, 2): plan-view points of neighbouring objects [m]. Where the object leaves
    a choice (round or square in plan view, a rim point) the grasp whose open fingers keep
    config.min_finger_clearance_m from them is preferred (see manipulation.clearance)."""
    c = np.asarray(centroid_m, dtype=float)
    kw = dict(gripper=config.gripper, config=config.grasp, limits_rad=config.safety.limits)
    rim_kw = dict(obstacles_xy_m=obstacles_xy_m, min_clearance_m=config.min_finger_clearance_m)
    if class_hint is not None and class_hint in config.rim_classes:
        if object_points_m is not None:
            found = rim_from_points(object_points_m, c, config.rim)
            R, H = found if found is not None else vessel_rim(object_points_m, c)[2:]
        elif extent_m is not None:
            R, H = 0.5 * max(extent_m[0], extent_m[1]), float(extent_m[2])
        else:
            raise GraspError(
                "bad_input",
                f"a {class_hint!r} rim grasp needs extent_m or "
                "object_points_m (the rim radius is unknown)",
            )
        return plan_rim_grasp(c, R, H, q_current_rad=q_current_rad, rim=config.rim, **kw, **rim_kw)
    try:
        plan = plan_top_down_grasp(
            c,
            points_m=object_points_m,
            extent_m=extent_m,
            principal_axis_xy=principal_axis_xy,
            q_current_rad=q_current_rad,
            **kw,
        )
    except GraspError as e:
        if e.reason != "too_wide" or object_points_m is None:
            raise
        found = rim_from_points(object_points_m, c, config.rim)
        if found is None:
            raise GraspError("too_wide", f"{e} and its top is not a thin rim", e.width_m) from e
        return plan_rim_grasp(
            c, *found, q_current_rad=q_current_rad, rim=config.rim, **kw, **rim_kw
        )
    return _clear_body_grasp(plan, c, q_current_rad, extent_m, principal_axis_xy, class_hint,
                             obstacles_xy_m, config, kw)  # fmt: skip


RAISES_M = (0.005, 0.010, 0.015, 0.020)  # TCP raises tried over a low neighbour [m]


def _clear_body_grasp(plan, c, q_current_rad, extent_m, axis_xy, class_hint, obstacles, config, kw):
    """plan, or the first alternative whose fingers clear the obstacles by
    config.min_finger_clearance_m and whose body clears them overhead: the plan turned by pi
    (the wrist camera on the other side), the same yaw with the TCP raised (RAISES_M, up to
    the object's mid-height: fingertips over a low neighbour), then, for objects that allow
    it, re-yawed copies (square ones by 90 deg, round classes (config.round_classes) every 15
    deg, nearest the original yaw first), each also raised; every one also turned. The
    clearest wins if none is clear."""
    need = config.min_finger_clearance_m

    def clearance(p: GraspPlan) -> float:  # the fingers' gap; -1 when the body meets something
        if overhead_obstacle(p.T_base_grasp, obstacles, config.gripper):
            return -1.0
        return finger_clearance_m(p.T_base_grasp, p.opening_m, obstacles, config.gripper)

    def turned(p: GraspPlan) -> GraspPlan | None:
        return turned_grasp(p, q_current_rad, config.gripper, kw["limits_rad"])

    def alternatives():  # in the order the docstring gives, each followed by its turned copy
        yield turned(plan)
        if extent_m is None:
            return
        is_round = class_hint in config.round_classes
        # (axis, raises): the plan's own yaw is only raised; each re-yaw is tried as planned first
        axes = [] if axis_xy is None else [(np.asarray(axis_xy, dtype=float), RAISES_M)]
        if plan.symmetric and (axis_xy is not None or is_round):
            step = 15.0 if is_round else 90.0
            angles = sorted(np.arange(step, 180.0, step), key=lambda a: min(a, 180.0 - a))
            u = np.array([1.0, 0.0]) if axis_xy is None else np.asarray(axis_xy, dtype=float)
            for a in np.deg2rad(angles):
                ca, sa = math.cos(a), math.sin(a)
                axes.append((np.array([ca * u[0] - sa * u[1], sa * u[0] + ca * u[1]]),
                             (0.0, *RAISES_M)))  # fmt: skip
        for axis, raises in axes:
            for raise_m in raises:
                try:
                    cand = plan_top_down_grasp(c, extent_m=extent_m, principal_axis_xy=axis,
                                               q_current_rad=q_current_rad, raise_m=raise_m,
                                               **kw)  # fmt: skip
                except GraspError:
                    continue
                yield cand
                yield turned(cand)

    best = (clearance(plan), plan)
    if best[0] >= need:
        return plan
    for p in alternatives():
        if p is None:  # a turned copy without an IK solution
            continue
        cl = clearance(p)
        if cl >= need:
            return p
        if cl > best[0]:
            best = (cl, p)
    return best[1]


def pick(
    target: np.ndarray,
    backend: RobotBackend,
    *,
    object_points_m: np.ndarray | None = None,
    extent_m: tuple[float, float, float] | None = None,
    principal_axis_xy: np.ndarray | None = None,
    class_hint: str | None = None,
    obstacles_xy_m: np.ndarray | None = None,
    resting_points_m: np.ndarray | None = None,
    config: PickConfig = PickConfig(),
    place: PlaceHook | None = None,
) -> PickResult:
    """Pick the object whose centre is ``target`` (3,) [m, base frame] with ``backend``.

    Shape knowledge as in ``plan_grasp``. ``place``: pick and place; its commands are planned
    after the grasp and follow the verified lift. The whole command list (the place's too) is
    validated against ``config.safety`` before the first command is sent. Never raises for a
    failed pick or place: the result names the stage and the reason.
    """
    timings: dict[str, float] = {}
    stage = "plan"
    plan: GraspPlan | None = None
    T_grasp = T_close = None
    opening, detected = float("nan"), False
    t0 = time.perf_counter()

    def result(success: bool, reason: str | None, message: str) -> PickResult:
        timings[stage] = timings.get(stage, 0.0) + time.perf_counter() - t0
        return PickResult(
            success,
            stage,
            reason,
            message,
            plan,
            dict(timings),
            T_grasp,
            T_close,
            opening,
            detected,
        )

    def enter(name: str) -> None:
        nonlocal stage, t0
        now = time.perf_counter()
        timings[stage] = timings.get(stage, 0.0) + now - t0
        stage, t0 = name, now

    try:
        q_now = np.asarray(backend.get_state().q_rad, dtype=float)
        c = np.asarray(target, dtype=float)
        if c.shape != (3,) or not np.all(np.isfinite(c)):
            return result(False, "bad_input", f"target must be 3 finite values [m], got {c!r}")
        if obstacles_xy_m is not None:
            obs = np.asarray(obstacles_xy_m, dtype=float)
            if obs.ndim != 2 or obs.shape[1] not in (2, 3) or not np.all(np.isfinite(obs)):
                return result(False, "bad_input", f"obstacles_xy_m must be finite (M, 2) or "
                              f"(M, 3) [m], got shape {obs.shape}")  # fmt: skip
        plan = plan_grasp(
            c,
            q_now,
            object_points_m=object_points_m,
            extent_m=extent_m,
            principal_axis_xy=principal_axis_xy,
            class_hint=class_hint,
            obstacles_xy_m=obstacles_xy_m,
            resting_points_m=resting_points_m,
            config=config,
        )
        enter("check")
        cmds = checked_pick_commands(plan, q_now, config)
        after: list[tuple[str, Command]] = []
        if place is not None:
            after = checked_place_commands(plan, q_now, cmds, place, config)
        for name, cmd in cmds:
            enter(name)
            if name == "close":
                T_grasp = backend.get_state().T_base_tcp
            _send(backend, cmd)
            if name == "close":
                st = backend.get_state()
                T_close, opening = st.T_base_tcp, float(st.gripper_opening_m)
                detected = bool(st.gripper_object_detected)
                if not detected or opening < config.min_held_opening_m:
                    msg = (
                        f"fingers closed to {opening * 1000:.1f} mm without stalling on the "
                        "object (closed on air)"
                    )
                    _retreat(backend, plan, config)
                    return result(False, "grasp_failed", msg)
        enter("verify")
        st = backend.get_state()
        opening = float(st.gripper_opening_m)
        if not st.gripper_object_detected or opening < config.min_held_opening_m:
            return result(
                False,
                "dropped",
                f"after the lift the fingers are at {opening * 1000:.1f}"
                " mm: the object slipped out",
            )
        for name, cmd in after:
            enter(name)
            _send(backend, cmd)
        enter("done")
        return result(True, None, "placed" if after else "picked")
    except PlaceError as e:
        return result(False, e.reason, str(e))
    except GraspError as e:
        return result(False, e.reason if e.reason in REASONS else "bad_input", str(e))
    except SafetyViolation as e:
        return result(False, "unreachable" if e.rule == "motion" else "unsafe", str(e))
    except NotConnectedError as e:
        return result(False, "not_connected", str(e))
    except BackendError as e:
        return result(False, "backend_fault", str(e))


def checked_pick_commands(
    plan: GraspPlan, q_now: np.ndarray, config: PickConfig
) -> list[tuple[str, Command]]:
    """(stage, command) pairs of the pick, validated by check_plan, re-timed slower on joint
    speed/accel breaches. When the pre-grasp is below config.transit_height_m the joint move
    goes to a transit pose above it (a joint-space swing stays clear of tall neighbours) and a
    straight descent ("descend") follows."""
    T_pre = plan.T_base_pregrasp
    transit = None
    if T_pre[2, 3] < config.transit_height_m:
        T_tr = T_pre.copy()
        T_tr[2, 3] = config.transit_height_m
        q_tr = ik_nearest(T_tr, q_now, config.gripper.T_flange_tcp, config.safety.limits)
        if q_tr is not None:
            transit = replace(plan, T_base_pregrasp=T_tr, q_pregrasp_rad=q_tr)
    for k in range(config.slowdowns + 1):
        cmds = pick_commands(
            plan if transit is None else transit,
            q_now,
            joint_speed_rad_s=config.joint_speed_rad_s,
            joint_accel_rad_s2=config.joint_accel_rad_s2,
            approach_speed_m_s=config.approach_speed_m_s / 2**k,
            linear_accel_m_s2=config.linear_accel_m_s2 / 4**k,
            max_tcp_speed_m_s=config.safety.max_tcp_speed_m_s,
            max_tcp_accel_m_s2=config.safety.max_tcp_accel_m_s2,
            grip_force_n=config.grip_force_n,
            gripper=config.gripper,
        )
        staged = list(zip(("open", "pregrasp", "approach", "close", "lift"), cmds, strict=True))
        if transit is not None:
            descend = LinearMove(T_pre, config.transit_speed_m_s / 2**k,
                                 config.linear_accel_m_s2 / 4**k)  # fmt: skip
            staged.insert(2, ("descend", descend))
        try:
            check_plan([c for _, c in staged], q_now, config.safety)
            return staged
        except SafetyViolation as e:
            if e.rule not in ("joint_speed", "joint_accel") or k == config.slowdowns:
                raise
    raise AssertionError("unreachable")  # the loop returns or raises


_checked_commands = checked_pick_commands  # the name other modules imported first


def _send(backend: RobotBackend, cmd) -> None:
    if isinstance(cmd, JointMove):
        backend.move_joints(np.asarray(cmd.q_goal_rad, float), cmd.speed_rad_s, cmd.accel_rad_s2)
    elif isinstance(cmd, LinearMove):
        backend.move_linear(np.asarray(cmd.T_base_tcp, float), cmd.speed_m_s, cmd.accel_m_s2)
    elif isinstance(cmd, GripperMove):
        backend.set_gripper(cmd.opening_m, cmd.speed_m_s, cmd.force_n)
    else:  # check_plan refuses unknown commands first; this guards direct misuse
        raise TypeError(f"unknown command {type(cmd).__name__}")


def _retreat(backend: RobotBackend, plan: GraspPlan, config: PickConfig) -> None:
    """Open and rise back to the pre-grasp pose; a failed retreat leaves the arm where it is."""
    if not config.retreat_on_failure:
        return
    try:
        backend.set_gripper(plan.opening_m)
        backend.move_linear(
            plan.T_base_pregrasp, config.approach_speed_m_s, config.linear_accel_m_s2
        )
    except (BackendError, SafetyViolation):
        pass
