"""Rim grasps for wide, thin-walled vessels (bowls, plates) that no body grasp can span.

The fingers straddle the vessel wall at one point of its rim and close radially (TCP y along
the radius): one finger inside the vessel, one outside. The wall's thickness and flare are not
known exactly, so the opening covers the wall plus the horizontal drift of a wall leaning out by
up to ``max_flare_rad`` over the pads' overlap, plus a clearance on each side. Rim points are
tried from the one nearest the robot base outwards until one is reachable.

Frames: base frame, z up, table top z = 0; the vessel's axis is vertical through the centroid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from manipulation.clearance import finger_clearance_m, outside_vessel, overhead_obstacle
from manipulation.grasp import (
    GraspConfig,
    GraspError,
    GraspPlan,
    top_down_tcp,
    turned_grasp,
    wrap_pi,
)
from manipulation.gripper import DEFAULT_GRIPPER, GripperSpec
from manipulation.ik import ik_nearest
from manipulation.kinematics import JOINT_LIMITS_RAD, fk


@dataclass(frozen=True)
class RimGraspConfig:
    """wall_m: assumed wall thickness [m]; max_flare_rad: steepest outward lean of the wall from
        vertical that the opening allows for [rad]; grip_depth_m: pad overlap below the rim top
        [m]; min_tcp_height_m: lowest TCP (clears the vessel floor and the table) [m];
    clearance_m: free space on each side of the wall when the fingers come down [m];
    n_candidates: rim points tried (nearest the robot first, then alternating sides);
    candidate_step_rad: angle between tried rim points [rad];
    ring_band_m / ring_hollow_ratio: ``rim_from_points`` looks at points within ring_band_m of
        the top; the object counts as a thin-walled vessel when their 10th-percentile radius is
        at least ring_hollow_ratio of the outer radius (the top is a ring, not a face)."""

    wall_m: float = 0.006
    max_flare_rad: float = math.radians(35.0)
    grip_depth_m: float = 0.015
    min_tcp_height_m: float = 0.012
    clearance_m: float = 0.006
    n_candidates: int = 12
    candidate_step_rad: float = math.radians(15.0)
    ring_band_m: float = 0.008
    ring_hollow_ratio: float = 0.6

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if not (math.isfinite(value) and value >= 0.0):
                raise GraspError("bad_input", f"RimGraspConfig.{name} must be finite >= 0: {value}")
        if self.max_flare_rad >= math.radians(80.0):
            raise GraspError("bad_input", "RimGraspConfig.max_flare_rad must be < 80 deg")
        if self.n_candidates < 1 or self.grip_depth_m <= 0.0 or self.wall_m <= 0.0:
            raise GraspError("bad_input", "n_candidates >= 1, grip_depth_m > 0, wall_m > 0 needed")


SHELL_M = 0.005  # vessel_points reads the points' distances from the axis in shells this wide ...
SHELL_MIN_SHARE = 0.03  # ... and the vessel ends at the first one holding fewer than this share
# of the fullest shell's points


def vessel_points(points_m: np.ndarray, centroid_m: np.ndarray) -> np.ndarray:
    """Boolean keep-mask (N,) of a vessel's points (N, 3) [m]: those inside the first shell
    around its vertical axis through centroid_m (3,), going out from the fullest one, that holds
    fewer than SHELL_MIN_SHARE of the fullest one's points. A vessel's wall and rim fill their
    shells; what lies beyond is a thin tail: a clump of a neighbour's or the table's points in
    one view's mask (10 of 789 points 9 cm out in a cluttered scene), or a depth camera's noise
    and a touching neighbour's edge (58 of 4,858 points up to 4 cm out on the D435 model).
    A 99th-percentile radius through them put the fingers 2-3 cm outside the rim."""
    P = np.asarray(points_m, dtype=float)
    r = np.hypot(P[:, 0] - centroid_m[0], P[:, 1] - centroid_m[1])
    counts = np.bincount((r / SHELL_M).astype(int))
    peak = int(np.argmax(counts))
    thin = np.flatnonzero(counts[peak:] < SHELL_MIN_SHARE * counts[peak])
    if len(thin) == 0:
        return np.ones(len(P), dtype=bool)
    return r < (peak + int(thin[0])) * SHELL_M


RIM_BAND = 0.93  # the rim's points: at least this share of the outer radius from the axis ...
RIM_TOP_PERCENTILE = 75.0  # ... and the rim top is this percentile of their heights


def rim_top_m(z_m: np.ndarray, r_m: np.ndarray, outer_radius_m: float) -> float:
    """The rim top [m] of a vessel from its points' heights z_m (N,) and distances from its
    axis r_m (N,) [m]: the RIM_TOP_PERCENTILE-th percentile of the heights of the points in the
    outer band (RIM_BAND x outer_radius_m and out), the rim and the top of the outer wall. The
    highest point is the top with exact depth, but a depth camera's noise lifts it: on the
    D435 model 10-18 mm over plates 28 mm tall (the pads then closed over the rim, on air);
    on development scenes (seeds 25.2M, 25.3M, 25.5M) this estimate was within -2 / +4 mm of
    the truth with the sensor model (17 vessels; the highest point: +4 to +60 mm) and within
    +1.3 mm with exact depth (21). Falls back to the highest point when the band is empty."""
    z, r = np.asarray(z_m, dtype=float), np.asarray(r_m, dtype=float)
    band = z[r >= RIM_BAND * outer_radius_m]
    if len(band) < 4:
        return float(z.max())
    return float(min(np.percentile(band, RIM_TOP_PERCENTILE), z.max()))


def vessel_rim(points_m: np.ndarray, centroid_m: np.ndarray):
    """(kept points (K, 3), their distances from the axis (K,) [m], outer radius [m], rim top
    [m]) of a vessel's points (N, 3) around the vertical axis through centroid_m (3,):
    ``vessel_points`` kept, the radius their 99th percentile, the top ``rim_top_m``."""
    P = np.asarray(points_m, dtype=float)
    P = P[vessel_points(P, centroid_m)]
    r = np.hypot(P[:, 0] - centroid_m[0], P[:, 1] - centroid_m[1])
    r_out = float(np.percentile(r, 99.0))
    return P, r, r_out, rim_top_m(P[:, 2], r, r_out)


def rim_from_points(
    points_m: np.ndarray, centroid_m: np.ndarray, config: RimGraspConfig = RimGraspConfig()
) -> tuple[float, float] | None:
    """(outer radius [m], height [m]) of a thin-walled vessel seen as points (N, 3) around the
    vertical axis through centroid_m (3,), or None when the top is not a ring (a solid top)."""
    P = np.asarray(points_m, dtype=float)
    if P.ndim != 2 or P.shape[1] != 3 or len(P) < 8 or not np.all(np.isfinite(P)):
        raise GraspError("bad_input", f"points_m must be finite (N>=8, 3), got {P.shape}")
    P, r, r_out, top = vessel_rim(P, centroid_m)
    band = r[P[:, 2] >= top - config.ring_band_m]
    if r_out <= 0.0 or len(band) < 4:
        return None
    return (
        (r_out, top)
        if float(np.percentile(band, 10.0)) >= config.ring_hollow_ratio * r_out
        else None
    )


def plan_rim_grasp(
    centroid_m: np.ndarray,
    outer_radius_m: float,
    height_m: float,
    *,
    q_current_rad: np.ndarray | None = None,
    gripper: GripperSpec = DEFAULT_GRIPPER,
    config: GraspConfig | None = None,
    rim: RimGraspConfig | None = None,
    limits_rad: np.ndarray = JOINT_LIMITS_RAD,
    obstacles_xy_m: np.ndarray | None = None,
    min_clearance_m: float = 0.008,
) -> GraspPlan:
    """Plan a radial pinch of a vessel's rim wall.

    centroid_m: (3,) a point on the vessel's vertical axis (only x, y are used) [m];
    outer_radius_m: the rim's outer radius [m]; height_m: the rim top above the table [m].
    Returns a GraspPlan with source "rim": width_m = assumed wall thickness, length_m = outer
    diameter, T_base_grasp at the planned rim grasp point. With q_current_rad the rim points
    are tried nearest-the-robot first until both IK poses exist; without it the nearest is used.
    obstacles_xy_m (M, 2) or (M, 3) (with heights, manipulation.clearance): neighbours' points;
    the first reachable rim point whose fingers keep min_clearance_m [m] from them, and whose
    palm meets none of them outside the vessel, wins, else the reachable one with most
    clearance.
    config / rim: default GraspConfig() / RimGraspConfig().
    Raises GraspError "too_wide" (the opening the wall needs exceeds the stroke), "too_flat",
    "too_small" (the inner finger does not fit), "unreachable" or "bad_input".
    """
    config = GraspConfig() if config is None else config
    rim = RimGraspConfig() if rim is None else rim
    c = np.asarray(centroid_m, dtype=float)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise GraspError("bad_input", f"centroid_m must be 3 finite values, got {c!r}")
    R, H = float(outer_radius_m), float(height_m)
    outside = outside_vessel(obstacles_xy_m, c, R)
    if not (math.isfinite(R) and math.isfinite(H) and R > 0.0 and H > 0.0):
        raise GraspError("bad_input", f"outer_radius_m={R}, height_m={H} must be finite > 0")
    z_tcp = max(H - rim.grip_depth_m, rim.min_tcp_height_m, config.min_fingertip_height_m)
    overlap = H - z_tcp
    if overlap < config.min_contact_m:
        raise GraspError(
            "too_flat",
            f"rim top {H:.4f} m leaves {overlap:.4f} m of wall above the "
            f"lowest TCP {z_tcp:.4f} m (< {config.min_contact_m} m)",
            rim.wall_m,
        )
    tan_f = math.tan(rim.max_flare_rad)
    r_outer_pad = R + rim.clearance_m  # outer pad face clears the rim's outer edge
    r_inner_pad = R - rim.wall_m / math.cos(rim.max_flare_rad) - overlap * tan_f - rim.clearance_m
    half_pad = 0.5 * gripper.pad_width_m  # a flat inner pad's corners reach further out
    if r_inner_pad <= gripper.finger_thickness_m + half_pad:
        raise GraspError(
            "too_small", f"vessel radius {R:.4f} m leaves no room for the inner finger", rim.wall_m
        )
    r_inner_pad -= math.hypot(r_inner_pad, half_pad) - r_inner_pad
    opening = r_outer_pad - r_inner_pad
    if opening > gripper.stroke_m:
        raise GraspError(
            "too_wide",
            f"rim wall needs an opening of {opening:.4f} m > stroke {gripper.stroke_m:.3f} m",
            rim.wall_m,
        )
    r_tcp = 0.5 * (r_outer_pad + r_inner_pad)

    phi0 = math.atan2(-c[1], -c[0])  # rim point nearest the robot base
    yaw_cur = None
    if q_current_rad is not None:
        T_cur = fk(np.asarray(q_current_rad, dtype=float), gripper.T_flange_tcp)
        yaw_cur = math.atan2(T_cur[1, 1], T_cur[0, 1])
    tried = []
    best: tuple[float, GraspPlan] | None = None
    for k in range(rim.n_candidates):
        phi = phi0 + rim.candidate_step_rad * ((k + 1) // 2) * (1 if k % 2 else -1) * (k > 0)
        yaw = wrap_pi(phi)  # TCP y (closing) radial
        if yaw_cur is not None and abs(wrap_pi(yaw + math.pi - yaw_cur)) < abs(
            wrap_pi(yaw - yaw_cur)
        ):
            yaw = wrap_pi(yaw + math.pi)
        p = np.array([c[0] + r_tcp * math.cos(phi), c[1] + r_tcp * math.sin(phi), z_tcp])
        T_grasp = top_down_tcp(p, yaw)
        T_pre = top_down_tcp(p + [0, 0, config.pregrasp_height_m], yaw)
        T_lift = top_down_tcp(p + [0, 0, config.lift_height_m], yaw)
        q_pre = q_grasp = None
        if q_current_rad is not None:
            q_pre = ik_nearest(T_pre, q_current_rad, gripper.T_flange_tcp, limits_rad)
            if q_pre is not None:
                q_grasp = ik_nearest(T_grasp, q_pre, gripper.T_flange_tcp, limits_rad)
            if q_pre is None or q_grasp is None:
                tried.append(round(math.degrees(phi), 1))
                continue
        plan = GraspPlan(T_pre, T_grasp, T_lift, float(opening), rim.wall_m, 2.0 * R, H,
                         float(yaw), False, "rim", q_pre, q_grasp)  # fmt: skip
        blocked = overhead_obstacle(T_grasp, outside, gripper)
        if blocked:  # the body over this rim point meets a taller neighbour: try it turned
            turned = turned_grasp(plan, q_current_rad, gripper, limits_rad)
            if turned is not None and not overhead_obstacle(turned.T_base_grasp, outside, gripper):
                plan, blocked = turned, False
        clear = -1.0 if blocked else finger_clearance_m(plan.T_base_grasp, opening,
                                                        obstacles_xy_m, gripper)  # fmt: skip
        if clear >= min_clearance_m:
            return plan
        if best is None or clear > best[0]:
            best = (clear, plan)
    if best is not None:
        return best[1]
    raise GraspError(
        "unreachable",
        f"no rim point of the vessel at {np.round(c[:2], 3)} m has "
        f"an IK solution (tried rim angles {tried} deg)",
        rim.wall_m,
    )
