"""Where to put a held object, and the motion that puts it there (base frame, metres).

``plan_place`` turns a place relation and the perceived reference into a ``PlacePlan``: the
spot, the release pose and its checks, all before anything moves; ``place_commands`` are the
carry, lower, open and retreat moves that follow a pick's lift. Spots:
- inside a container: above its centre, the object's bottom ``rim_clearance_m`` above the rim;
- on a support: on its top surface, the object's bottom ``drop_m`` above it;
- beside (left_of, right_of, in_front_of, behind, near): on the table at ``gap_m`` from the
  reference along the named direction (between the two plan-view circumcircles, so the gap
  holds whatever the objects' yaws) (robot convention: left = +y, in front = towards the
  base, i.e. -x); "near" tries left, right, in front, behind and takes the first free one.
Refusals (``PlaceError.reason``): ``does_not_fit`` (too big for the container / support),
``place_occupied`` (another object stands on the spot), ``place_unreachable`` (no IK, or
outside the safety envelope). The grasp keeps the tool vertical, so upright objects stay
upright; the yaw is kept from the grasp.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from manipulation.grasp import GraspPlan
from manipulation.ik import ik_nearest
from manipulation.motion import (
    Command,
    GripperMove,
    JointMove,
    LinearMove,
    tcp_limited_joint_caps,
)
from manipulation.pick_config import PickConfig
from manipulation.safety import SafetyViolation, check_plan

PLACE_REASONS = ("does_not_fit", "place_occupied", "place_unreachable")
# A place hook: (grasp plan, joints at the lift) -> the (stage, command) list that follows the
# lift (manipulation.place.place_commands of a plan_place); raises PlaceError.
PlaceHook = Callable[[GraspPlan, np.ndarray], list[tuple[str, Command]]]
BESIDE = {
    "left_of": (0.0, 1.0),
    "right_of": (0.0, -1.0),
    "in_front_of": (-1.0, 0.0),
    "behind": (1.0, 0.0),
}
NEAR_ORDER = ("left_of", "right_of", "in_front_of", "behind")
# A load merged into a reference: this share of its middle points this far above its surface.
LOAD_RISE_M, LOAD_SHARE = 0.025, 0.10


class PlaceError(ValueError):
    """A place that cannot be done: ``reason`` is one of PLACE_REASONS."""

    def __init__(self, reason: str, message: str) -> None:
        if reason not in PLACE_REASONS:
            raise ValueError(f"unknown place reason {reason!r}")
        self.reason = reason
        super().__init__(message)


@dataclass(frozen=True)
class PlaceConfig:
    """rim_clearance_m: the object's bottom above a container's rim at release [m]; drop_m:
    above a support's top (or the table) at release [m]; gap_m: free gap between the object and
    a beside reference [m]; wall_m: a container's wall thickness (inner = outer - 2 wall) [m];
    overhang_m: how far an object may overhang a support on each side [m]; clear_m: margin
    around the object's footprint that must be free of other objects [m]; carry_height_m: TCP
    height of the carry [m] (raised when the release is higher, or when the hanging object's
    bottom would pass less than carry_clearance_m [m] over the tallest known neighbour);
    retreat_m: rise after the release [m]; speed_m_s: the lowering and retreat speed [m/s]."""

    rim_clearance_m: float = 0.02
    drop_m: float = 0.006
    gap_m: float = 0.04
    wall_m: float = 0.008
    overhang_m: float = 0.01
    clear_m: float = 0.01
    carry_height_m: float = 0.30
    carry_clearance_m: float = 0.05
    retreat_m: float = 0.10
    speed_m_s: float = 0.08


class PlaceRequest(NamedTuple):
    """relation: one of words.PLACE_RELATIONS; ref_center_m (3,) and ref_extent_m (3,) of the
    reference [m]; ref_class: its class hint (None: unknown); obj_extent_m (3,): the held
    object's size [m]; obj_bottom_z_m: its bottom at the grasp [m]; table_z_m: the surface the
    object stood on [m]; obstacles_xy_m: (M, 2|3) outline points of the other objects
    (the reference's and the held object's own points are told apart by position);
    surface_xy_m: the usable part of the table top: a beside spot whose footprint leaves it
    cannot be used (None: not checked); ref_points_m: the reference's own points, to see a
    load that perception merged into it (a cube on a plate seen as one taller instance)."""

    relation: str
    ref_center_m: np.ndarray
    ref_extent_m: np.ndarray
    ref_class: str | None
    obj_extent_m: np.ndarray
    obj_bottom_z_m: float
    table_z_m: float
    obstacles_xy_m: np.ndarray | None = None
    surface_xy_m: tuple | None = None  # ((x_lo, y_lo), (x_hi, y_hi)) usable table top [m]
    ref_points_m: np.ndarray | None = None  # (N, 3) the reference's own perceived points [m]


class PlacePlan(NamedTuple):
    """spot_m (3,): where the object's bottom centre should come to rest [m]; T_base_carry /
    T_base_release / T_base_retreat (4, 4) TCP poses; q_* their IK [rad]; relation: the one
    used ("near" resolves to a side)."""

    relation: str
    spot_m: np.ndarray
    T_base_carry: np.ndarray
    T_base_release: np.ndarray
    T_base_retreat: np.ndarray
    q_carry_rad: np.ndarray
    q_release_rad: np.ndarray


def _kind(req: PlaceRequest) -> str:
    if req.relation == "inside":
        return "inside"
    if req.relation == "on_top_of":
        return "on"
    return "beside"


def _occupied(spot_xy: np.ndarray, radius_m: float, obstacles, exclude_xy, exclude_r,
              above_z_m: float) -> bool:  # fmt: skip
    """Any obstacle point higher than above_z_m within radius_m of spot_xy, other than those
    of the excluded discs (the held object: it leaves its place; a beside reference)."""
    if obstacles is None or len(obstacles) == 0:
        return False
    P = np.asarray(obstacles, float)
    near = np.linalg.norm(P[:, :2] - spot_xy, axis=1) < radius_m
    if P.shape[1] == 3:
        near &= P[:, 2] > above_z_m
    for c, r in zip(exclude_xy, exclude_r, strict=True):
        near &= np.linalg.norm(P[:, :2] - c, axis=1) > r
    return bool(np.any(near))


def _finite_tops(obstacles) -> float:
    """The highest finite obstacle top [m] (0 when none is known)."""
    if obstacles is None or len(obstacles) == 0 or np.asarray(obstacles).shape[1] < 3:
        return 0.0
    z = np.asarray(obstacles, float)[:, 2]
    z = z[np.isfinite(z)]
    return float(z.max()) if len(z) else 0.0


def _half_diag(extent) -> float:
    return 0.5 * float(np.hypot(extent[0], extent[1]))


def _carries_load(points, center, extent, container: bool) -> bool:
    """The middle of a container or support should be one low surface (a bowl's bottom, a
    plate's dish, a box's top): when a share of its points there rise well above it, something
    stands in / on it (perception merged the two into one instance). A container's middle must
    also lie in its lower half (an object filling a bowl hides the bottom)."""
    if points is None or len(points) < 20:
        return False
    P = np.asarray(points, float)
    r = 0.25 * float(min(extent[0], extent[1]))
    inner = P[np.linalg.norm(P[:, :2] - np.asarray(center)[:2], axis=1) < r]
    if len(inner) < 20:
        return False
    surface = float(np.percentile(inner[:, 2], 30))
    base, top = float(P[:, 2].min()), float(P[:, 2].max())
    if container and surface - base > 0.5 * (top - base):
        return True
    return float(np.mean(inner[:, 2] > surface + LOAD_RISE_M)) > LOAD_SHARE


def place_spot(req: PlaceRequest, config: PlaceConfig = PlaceConfig()) -> tuple[str, np.ndarray]:
    """(relation used, spot (3,)): the rest point of the object's bottom centre [m]."""
    ref_c = np.asarray(req.ref_center_m, float)
    ref_e = np.asarray(req.ref_extent_m, float)
    obj_e = np.asarray(req.obj_extent_m, float)
    obj_r = 0.5 * float(np.hypot(obj_e[0], obj_e[1]))
    top = float(ref_c[2] + 0.5 * ref_e[2])
    kind = _kind(req)
    if kind == "inside":
        inner = float(min(ref_e[0], ref_e[1])) - 2 * config.wall_m
        if max(obj_e[0], obj_e[1]) > inner:
            raise PlaceError("does_not_fit", f"the object ({1e3 * max(obj_e[:2]):.0f} mm across) "
                             f"does not fit in the {req.ref_class or 'container'} "
                             f"({1e3 * inner:.0f} mm inside)")  # fmt: skip
        return "inside", np.array([ref_c[0], ref_c[1], top + config.rim_clearance_m])
    if kind == "on":
        if max(obj_e[0], obj_e[1]) > max(ref_e[0], ref_e[1]) + 2 * config.overhang_m:
            raise PlaceError("does_not_fit", f"the object ({1e3 * max(obj_e[:2]):.0f} mm across) "
                             f"is larger than the top of the {req.ref_class or 'support'} "
                             f"({1e3 * max(ref_e[:2]):.0f} mm)")  # fmt: skip
        return "on_top_of", np.array([ref_c[0], ref_c[1], top + config.drop_m])
    sides = NEAR_ORDER if req.relation == "near" else (req.relation,)
    for side in sides:
        d = np.array(BESIDE[side])
        # plan-view half-diagonals: the gap holds whatever the two objects' yaws
        reach = _half_diag(ref_e) + _half_diag(obj_e) + config.gap_m
        xy = ref_c[:2] + d * reach
        return_spot = np.array([xy[0], xy[1], req.table_z_m + config.drop_m])
        ref_r = _half_diag(ref_e) + 0.005
        free = not _occupied(xy, obj_r + config.clear_m, req.obstacles_xy_m, [ref_c[:2]],
                             [ref_r], req.table_z_m + 0.01)  # fmt: skip
        if len(sides) == 1 or free:
            return side, return_spot
    return sides[0], return_spot  # all taken: plan_place reports the first side as occupied


def plan_place(
    req: PlaceRequest,
    grasp: GraspPlan,
    obj_center_m: np.ndarray,
    q_lift_rad: np.ndarray,
    config: PickConfig = PickConfig(),
    place: PlaceConfig = PlaceConfig(),
) -> PlacePlan:
    """The place after ``grasp`` of the object centred at obj_center_m (3,) [m], from the lift
    joints q_lift_rad (6,). Raises PlaceError before anything moves."""
    relation, spot = place_spot(req, place)
    obj_e = np.asarray(req.obj_extent_m, float)
    obj_c = np.asarray(obj_center_m, float)
    obj_r = 0.5 * float(np.hypot(obj_e[0], obj_e[1]))
    ref_c = np.asarray(req.ref_center_m, float)
    ref_r = 0.5 * float(max(req.ref_extent_m[0], req.ref_extent_m[1]))
    ref_diag = _half_diag(req.ref_extent_m)
    # What stands on the spot, other than the held object (it leaves) and, for a beside
    # spot, the reference's own outline.
    ref_top = float(ref_c[2] + 0.5 * req.ref_extent_m[2])
    if relation in ("inside", "on_top_of"):
        # something standing in / on the reference rises above its rim or top
        occupied = _occupied(ref_c[:2], 0.6 * ref_r, req.obstacles_xy_m, [obj_c[:2]],
                             [obj_r + 0.005], ref_top + 0.01)  # fmt: skip
        occupied = occupied or _carries_load(
            req.ref_points_m, ref_c, req.ref_extent_m, relation == "inside"
        )
    else:
        occupied = _occupied(spot[:2], obj_r + place.clear_m, req.obstacles_xy_m,
                             [obj_c[:2], ref_c[:2]], [obj_r + 0.005, ref_diag + 0.005],
                             req.table_z_m + 0.01)  # fmt: skip
    if req.surface_xy_m is not None and relation not in ("inside", "on_top_of"):
        lo_xy, hi_xy = (np.asarray(v, float) for v in req.surface_xy_m)
        if np.any(spot[:2] - obj_r < lo_xy) or np.any(spot[:2] + obj_r > hi_xy):
            where = np.round(spot[:2], 3).tolist()
            raise PlaceError("place_unreachable", f"the {relation} spot {where} m is off the table")
    if occupied:
        raise PlaceError("place_occupied", f"something already stands at the {relation} spot "
                         f"{np.round(spot, 3).tolist()} m")  # fmt: skip
    # The TCP holds the object's bottom (grasp z - bottom) below it; keep that at release.
    hold = float(grasp.T_base_grasp[2, 3] - req.obj_bottom_z_m)
    T_rel = grasp.T_base_grasp.copy()
    T_rel[:3, 3] = [spot[0], spot[1], spot[2] + hold]
    # The carry keeps the hanging object's bottom above the tallest neighbour (a bottle held
    # by its neck hangs 19 cm under the TCP), with room for the joint move's dip.
    tops = _finite_tops(req.obstacles_xy_m)
    T_carry = T_rel.copy()
    T_carry[2, 3] = max(place.carry_height_m, T_rel[2, 3] + 0.05, grasp.T_base_lift[2, 3],
                        hold + tops + place.carry_clearance_m)  # fmt: skip
    T_ret = T_rel.copy()
    T_ret[2, 3] = T_rel[2, 3] + place.retreat_m
    lo, hi = np.array(config.safety.workspace_min_m), np.array(config.safety.workspace_max_m)
    tcp = config.gripper.T_flange_tcp
    q_carry = ik_nearest(T_carry, q_lift_rad, tcp, config.safety.limits)
    q_rel = None if q_carry is None else ik_nearest(T_rel, q_carry, tcp, config.safety.limits)
    inside = all(np.all(T[:3, 3] >= lo) and np.all(T[:3, 3] <= hi) for T in (T_carry, T_rel))
    if q_carry is None or q_rel is None or not inside:
        raise PlaceError("place_unreachable", f"the {relation} spot {np.round(spot, 3).tolist()}"
                         " m cannot be reached inside the safety envelope")  # fmt: skip
    return PlacePlan(relation, spot, T_carry, T_rel, T_ret, q_carry, q_rel)


def place_commands(plan: PlacePlan, grasp: GraspPlan, q_lift_rad: np.ndarray,
                   config: PickConfig = PickConfig(),
                   place: PlaceConfig = PlaceConfig()) -> list[tuple[str, Command]]:  # fmt: skip
    """(stage, command) after the lift: a straight rise to the carry height when the lift is
    lower, the joint carry, the straight descent, the release (fingers back to the pre-grasp
    opening) and the straight retreat."""
    out: list[tuple[str, Command]] = []
    q_start = np.asarray(q_lift_rad, float)
    tcp, limits = config.gripper.T_flange_tcp, config.safety.limits
    if grasp.T_base_lift[2, 3] < plan.T_base_carry[2, 3] - 1e-6:
        T_up = grasp.T_base_lift.copy()
        T_up[2, 3] = plan.T_base_carry[2, 3]
        out.append(("raise", LinearMove(T_up, config.transit_speed_m_s, config.linear_accel_m_s2)))
        q_up = ik_nearest(T_up, q_start, tcp, limits)
        q_start = q_start if q_up is None else q_up
    # The carry's joint caps keep the TCP under its caps (10% margin: the cap is computed on
    # the straight joint line, the check samples the timed trajectory).
    v, a = tcp_limited_joint_caps(
        q_start, plan.q_carry_rad, config.joint_speed_rad_s, config.joint_accel_rad_s2, tcp,
        0.9 * config.safety.max_tcp_speed_m_s, 0.9 * config.safety.max_tcp_accel_m_s2,
    )  # fmt: skip
    out += [
        ("carry", JointMove(plan.q_carry_rad, v, a)),
        ("lower", LinearMove(plan.T_base_release, place.speed_m_s, config.linear_accel_m_s2)),
        ("release", GripperMove(grasp.opening_m - grasp.slack_m)),  # not into the slack
        ("retreat", LinearMove(plan.T_base_retreat, place.speed_m_s, config.linear_accel_m_s2)),
    ]
    return out


def make_place_hook(req: PlaceRequest, obj_center_m: np.ndarray, config: PickConfig,
                    sink: dict | None = None):  # fmt: skip
    """The pick's place hook (``manipulation.pick.pick(place=...)``): plans the place for the
    grasp the pick chose and returns its commands; the PlacePlan goes to sink['place_plan']."""

    def hook(grasp: GraspPlan, q_lift_rad: np.ndarray) -> list[tuple[str, Command]]:
        plan = plan_place(req, grasp, obj_center_m, q_lift_rad, config)
        if sink is not None:
            sink["place_plan"] = plan
        return place_commands(plan, grasp, q_lift_rad, config)

    return hook


def checked_place_commands(
    plan: GraspPlan, q_now: np.ndarray, cmds, place: PlaceHook, config: PickConfig
) -> list[tuple[str, Command]]:
    """The place's commands, checked with the pick's from the current joints; a safety
    breach in them is a place the robot cannot reach (PlaceError place_unreachable)."""
    tcp, limits = config.gripper.T_flange_tcp, config.safety.limits
    q_grasp = plan.q_grasp_rad if plan.q_grasp_rad is not None else plan.q_pregrasp_rad
    q_lift = ik_nearest(plan.T_base_lift, q_grasp, tcp, limits)
    if q_lift is None:
        raise PlaceError("place_unreachable", "no joints for the lift pose to carry from")
    after = place(plan, q_lift)
    try:
        check_plan([c for _, c in cmds] + [c for _, c in after], q_now, config.safety)
    except SafetyViolation as e:
        raise PlaceError("place_unreachable", f"the place breaks the safety envelope: {e}") from e
    return after


def _as_xyz(points) -> np.ndarray | None:
    if points is None or len(points) == 0:
        return None
    P = np.asarray(points, float)
    if P.shape[1] == 2:  # heights unknown: count every point as standing tall
        P = np.column_stack([P, np.full(len(P), np.inf)])
    return P[:, :3]


def place_request(relation: str, target, reference, table_z_m: float,
                  surface_xy_m=None) -> PlaceRequest:  # fmt: skip
    """The PlaceRequest of ``relation`` from the held object's and the reference's PickTarget
    (manipulation.pick_target; base frame [m]); table_z_m: the surface the object stands on;
    surface_xy_m: the usable table top ((x_lo, y_lo), (x_hi, y_hi)) [m]. An extent-free
    target is fitted as a 6 cm cube."""
    parts = (target.obstacles_xy_m, reference.obstacles_xy_m, reference.load_points_m)
    obs = [o for o in (_as_xyz(x) for x in parts) if o is not None]
    c = np.asarray(target.centroid_m, float)
    ext = np.asarray(target.extent_m if target.extent_m is not None else (0.06,) * 3, float)
    return PlaceRequest(
        relation=relation,
        ref_center_m=np.asarray(reference.centroid_m, float),
        ref_extent_m=np.asarray(reference.extent_m, float),
        ref_class=reference.class_hint,
        obj_extent_m=ext,
        obj_bottom_z_m=max(table_z_m, float(c[2] - 0.5 * ext[2])),
        table_z_m=table_z_m,
        obstacles_xy_m=np.concatenate(obs) if obs else None,
        surface_xy_m=surface_xy_m,
        ref_points_m=reference.object_points_m,
    )
