"""Plan-view clearance between the open fingers of a top-down grasp and neighbouring objects.

At the grasp pose the fingers stand beside the object, open to the planned opening; a neighbour
closer than that is hit on the way down or pushed aside. Fingers are rectangles in plan view:
centred at TCP +- (opening/2 + finger_thickness/2) along TCP y, half sizes pad_width/2 (TCP x) by
finger_thickness/2 (TCP y). Obstacles are plan-view points (M, 2) in the base frame [m] (for
example the outline of each other object), or (M, 3) with the height [m] of the obstacle's top
at that point: a point whose top lies below the fingertips (TCP z - TIP_MARGIN_M) is passed
over, not hit (a plate under the ball that rests on it).
"""

from __future__ import annotations

import math

import numpy as np

from manipulation.gripper import DEFAULT_GRIPPER, GripperSpec

TIP_MARGIN_M = 0.005  # the fingertips reach this far below the TCP (fingertip centre)
BLOCKED_CLEARANCE_M = 0.0015  # closer than this, a finger lands on the neighbour


def finger_clearance_m(
    T_base_grasp: np.ndarray,
    opening_m: float,
    obstacles_xy_m: np.ndarray | None,
    gripper: GripperSpec = DEFAULT_GRIPPER,
) -> float:
    """Smallest plan-view distance [m] from obstacle points (M, 2) or (M, 3) (see above) to
    either finger at the grasp pose (4, 4) with the fingers open to opening_m [m]; inf without
    obstacles."""
    if obstacles_xy_m is None or len(obstacles_xy_m) == 0:
        return math.inf
    P = np.asarray(obstacles_xy_m, dtype=float)
    if P.ndim != 2 or P.shape[1] not in (2, 3) or not np.all(np.isfinite(P)):
        raise ValueError(f"obstacles_xy_m must be finite (M, 2) or (M, 3) [m], got {P.shape}")
    T = np.asarray(T_base_grasp, dtype=float)
    if P.shape[1] == 3:
        P = P[P[:, 2] >= T[2, 3] - TIP_MARGIN_M, :2]
        if len(P) == 0:
            return math.inf
    x_axis, y_axis = T[:2, 0], T[:2, 1]
    nx, ny = np.linalg.norm(x_axis), np.linalg.norm(y_axis)
    if nx < 1e-9 or ny < 1e-9:  # not top-down: the plan-view footprint is undefined
        raise ValueError("T_base_grasp must be a top-down pose (TCP x, y horizontal)")
    x_axis, y_axis = x_axis / nx, y_axis / ny
    half = np.array([0.5 * gripper.pad_width_m, 0.5 * gripper.finger_thickness_m])
    offset = 0.5 * opening_m + 0.5 * gripper.finger_thickness_m
    best = math.inf
    for side in (1.0, -1.0):
        centre = T[:2, 3] + side * offset * y_axis
        d = P - centre
        local = np.abs(np.stack([d @ x_axis, d @ y_axis], axis=1)) - half
        dist = np.linalg.norm(np.maximum(local, 0.0), axis=1)
        best = min(best, float(dist.min()))
    return best


BODY_MARGIN_M = 0.003  # the gripper body's boxes grown by this in plan and lowered by it [m]


def outside_vessel(obstacles_m: np.ndarray | None, centre_xy_m, radius_m: float):
    """The obstacle points (M, 3) outside a vessel of plan-view radius_m [m] around
    centre_xy_m: what rests in a bowl or on a plate stays below a palm over its wall.
    Points without heights (M, 2) or None come back unchanged."""
    if obstacles_m is None or np.shape(obstacles_m)[1] != 3:
        return obstacles_m
    P = np.asarray(obstacles_m, dtype=float)
    return P[np.hypot(*(P[:, :2] - np.asarray(centre_xy_m, float)[:2]).T) >= radius_m]


def overhead_obstacle(
    T_base_grasp: np.ndarray,
    obstacles_m: np.ndarray | None,
    gripper: GripperSpec = DEFAULT_GRIPPER,
) -> bool:
    """True when an obstacle point (M, 3) under a part of the gripper body (gripper.body_boxes:
    the palm, the housing, the wrist camera beside them) is taller than that part's underside
    at the grasp pose (4, 4): something rests on the object, or a tall neighbour stands in the
    body's way. (M, 2) points carry no height: False."""
    if obstacles_m is None or len(obstacles_m) == 0 or np.shape(obstacles_m)[1] != 3:
        return False
    P = np.asarray(obstacles_m, dtype=float)
    T = np.asarray(T_base_grasp, dtype=float)
    d = P[:, :2] - T[:2, 3]
    x = d @ (T[:2, 0] / np.linalg.norm(T[:2, 0]))
    y = d @ (T[:2, 1] / np.linalg.norm(T[:2, 1]))
    m = BODY_MARGIN_M
    for b in gripper.body_boxes:
        under = (
            (x >= b.x_m[0] - m) & (x <= b.x_m[1] + m) & (y >= b.y_m[0] - m) & (y <= b.y_m[1] + m)
        )
        if np.any(under & (P[:, 2] > T[2, 3] + b.above_tcp_m - m)):
            return True
    return False


def outline_points_xy(
    center_xy_m: np.ndarray,
    axis_xy: np.ndarray,
    length_m: float,
    width_m: float,
    round_shape: bool,
    n: int = 48,
) -> np.ndarray:
    """Plan-view outline (n, 2) [m] of an object: a circle of diameter max(length, width) when
    round_shape, else a rectangle length x width with its length along axis_xy (2,)."""
    c = np.asarray(center_xy_m, dtype=float)
    a = np.linspace(0.0, 2.0 * math.pi, n, endpoint=False)
    if round_shape:
        r = 0.5 * max(length_m, width_m)
        return c + r * np.stack([np.cos(a), np.sin(a)], axis=1)
    u = np.asarray(axis_xy, dtype=float)
    u = u / np.linalg.norm(u)
    v = np.array([-u[1], u[0]])
    # square-ish parametrisation: points on the rectangle boundary by angle
    dx, dy = np.cos(a), np.sin(a)
    s = 1.0 / np.maximum(np.abs(dx) / (0.5 * length_m), np.abs(dy) / (0.5 * width_m))
    return c + (s * dx)[:, None] * u + (s * dy)[:, None] * v
