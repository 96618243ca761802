"""Closed-form UR10e inverse kinematics (the standard analytic solution, up to 8 solutions).

Geometry used (DH frames, see ``manipulation.kinematics``): joints 2-4 are parallel to
z1 = (sin q1, -cos q1, 0), so the wrist point p05 = p - d6*z6 has a constant offset d4 along
z1 (-> q1, two shoulder branches); z6 . z1 = cos q5 (-> q5, two wrist branches); the x6/y6
components of z1 give q6; what is left is a planar 2-link problem for q2, q3 (two elbow
branches) plus q4 = q234 - q2 - q3. Scalar ``math`` throughout: at this size numpy's per-call
overhead would dominate.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from manipulation.kinematics import (
    A2,
    A3,
    D1,
    D4,
    D5,
    D6,
    JOINT_LIMITS_RAD,
    MIN_LINK_HEIGHT_M,
    link_heights_m,
)

_TWO_PI = 2.0 * math.pi
# Tolerance for acos arguments slightly outside [-1, 1] from round-off on reachable poses.
_ACOS_TOL = 1e-9
# |sin q5| below this is the wrist singularity: q6 and q4 only matter through their sum.
_SINGULAR_S5 = 1e-10


class IKSolution(NamedTuple):
    """One closed-form solution.

    q_rad: (6,) joints, each wrapped to [-pi, pi] [rad].
    shoulder: +1 / -1 (branch of q1); wrist: +1 / -1 (sign of sin q5);
    elbow: +1 / -1 (sign of sin q3).
    """

    q_rad: np.ndarray
    shoulder: int
    wrist: int
    elbow: int


class IKError(ValueError):
    """Bad input to the IK (shape, non-finite values)."""


def _within_unit(c: float) -> float | None:
    """A cosine clamped to [-1, 1] when it is outside by rounding only, else None (no solution)."""
    if c > 1.0:
        return 1.0 if c <= 1.0 + _ACOS_TOL else None
    if c < -1.0:
        return -1.0 if c >= -1.0 - _ACOS_TOL else None
    return c


def ik_flange(T_base_flange: np.ndarray, q6_hint_rad: float = 0.0) -> list[IKSolution]:
    """All closed-form solutions for a flange pose T_base_flange (4, 4) [m].

    q6_hint_rad: q6 used at the wrist singularity (sin q5 = 0), where only q4 + q6 is fixed.
    Returns an empty list when the pose is out of reach.
    """
    T = np.asarray(T_base_flange, dtype=float)
    if T.shape != (4, 4):
        raise IKError(f"T_base_flange must have shape (4, 4), got {T.shape}")
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz) = T[:3].tolist()
    if not all(math.isfinite(v) for v in (nx, ox, ax, px, ny, oy, ay, py, nz, oz, az, pz)):
        raise IKError("T_base_flange has non-finite entries")
    return _solve(nx, ny, nz, ox, oy, oz, ax, ay, az, px, py, pz, q6_hint_rad)


def ik(
    T_base_tcp: np.ndarray, T_flange_tcp: np.ndarray | None = None, q6_hint_rad: float = 0.0
) -> list[IKSolution]:
    """All closed-form solutions for a TCP pose T_base_tcp (4, 4); T_flange_tcp (4, 4)."""
    T = np.asarray(T_base_tcp, dtype=float)
    if T.shape != (4, 4):
        raise IKError(f"T_base_tcp must have shape (4, 4), got {T.shape}")
    (nx, ox, ax, px), (ny, oy, ay, py), (nz, oz, az, pz) = T[:3].tolist()
    if T_flange_tcp is not None:
        Tft = np.asarray(T_flange_tcp, dtype=float)
        if Tft.shape != (4, 4):
            raise IKError(f"T_flange_tcp must have shape (4, 4), got {Tft.shape}")
        # T_base_flange = T_base_tcp @ inv(T_flange_tcp) = [R R_ft^T, p - R R_ft^T p_ft].
        (r00, r01, r02, tx), (r10, r11, r12, ty), (r20, r21, r22, tz) = Tft[:3].tolist()
        n2 = (
            nx * r00 + ox * r01 + ax * r02,
            ny * r00 + oy * r01 + ay * r02,
            nz * r00 + oz * r01 + az * r02,
        )
        o2 = (
            nx * r10 + ox * r11 + ax * r12,
            ny * r10 + oy * r11 + ay * r12,
            nz * r10 + oz * r11 + az * r12,
        )
        a2 = (
            nx * r20 + ox * r21 + ax * r22,
            ny * r20 + oy * r21 + ay * r22,
            nz * r20 + oz * r21 + az * r22,
        )
        px -= n2[0] * tx + o2[0] * ty + a2[0] * tz
        py -= n2[1] * tx + o2[1] * ty + a2[1] * tz
        pz -= n2[2] * tx + o2[2] * ty + a2[2] * tz
        (nx, ny, nz), (ox, oy, oz), (ax, ay, az) = n2, o2, a2
    vals = (nx, ox, ax, px, ny, oy, ay, py, nz, oz, az, pz)
    if not all(math.isfinite(v) for v in vals):
        raise IKError("T_base_tcp has non-finite entries")
    return _solve(nx, ny, nz, ox, oy, oz, ax, ay, az, px, py, pz, q6_hint_rad)


def _solve(nx, ny, nz, ox, oy, oz, ax, ay, az, px, py, pz, q6_hint):  # noqa: C901
    rem, tp = math.remainder, _TWO_PI  # remainder: wrap to [-pi, pi] in one C call
    rows: list[tuple[float, ...]] = []
    flags: list[tuple[int, int, int]] = []
    # Shoulder: the wrist point's offset along z1 equals d4.
    wx, wy = px - D6 * ax, py - D6 * ay
    r = math.hypot(wx, wy)
    if r < abs(D4):
        return []
    phi = math.atan2(wy, wx)
    alpha = math.asin(D4 / r)
    for shoulder, q1 in ((1, phi + alpha), (-1, phi + math.pi - alpha)):
        c1, s1 = math.cos(q1), math.sin(q1)
        # Wrist 2: z6 . z1 = cos q5.
        c5 = ax * s1 - ay * c1
        c5 = _within_unit(c5)
        if c5 is None:
            continue
        q5a = math.acos(c5)
        zx = nx * s1 - ny * c1  # x6 . z1 = cos q6 sin q5
        zy = ox * s1 - oy * c1  # y6 . z1 = -sin q6 sin q5
        for wrist, q5 in ((1, q5a), (-1, -q5a)):
            s5 = math.sin(q5)
            if abs(s5) < _SINGULAR_S5:
                q6 = q6_hint
            else:
                q6 = math.atan2(-zy / s5, zx / s5)
            c6, s6 = math.cos(q6), math.sin(q6)
            # y5 = s6 n + c6 o; z4 = -y5; frame-4 origin p04 = p - d6 a + d5 y5.
            y5x, y5y, y5z = s6 * nx + c6 * ox, s6 * ny + c6 * oy, s6 * nz + c6 * oz
            qx = px - D6 * ax + D5 * y5x
            qy = py - D6 * ay + D5 * y5y
            qz = pz - D6 * az + D5 * y5z
            # x4 = c5 x5 - s5 z5 with x5 = c6 n - s6 o.
            x4x = c5 * (c6 * nx - s6 * ox) - s5 * ax
            x4y = c5 * (c6 * ny - s6 * oy) - s5 * ay
            x4z = c5 * (c6 * nz - s6 * oz) - s5 * az
            # In frame 1: planar coordinates of the frame-4 origin, angle of x4.
            X = qx * c1 + qy * s1
            Y = qz - D1
            q234 = math.atan2(x4z, x4x * c1 + x4y * s1)
            c3 = (X * X + Y * Y - A2 * A2 - A3 * A3) / (2.0 * A2 * A3)
            c3 = _within_unit(c3)
            if c3 is None:
                continue
            q3a = math.acos(c3)
            beta = math.atan2(Y, X)
            for elbow, q3 in ((1, q3a), (-1, -q3a)):
                s3 = math.sin(q3)
                q2 = beta - math.atan2(A3 * s3, A2 + A3 * c3)
                q4 = q234 - q2 - q3
                rows.append(
                    (rem(q1, tp), rem(q2, tp), rem(q3, tp), rem(q4, tp), rem(q5, tp), rem(q6, tp))
                )
                flags.append((shoulder, wrist, elbow))
    if not rows:
        return []
    Q = np.array(rows)
    return [IKSolution(Q[i], *f) for i, f in enumerate(flags)]


def nearest_solution(
    solutions: list[IKSolution] | list[np.ndarray],
    q_current_rad: np.ndarray,
    limits_rad: np.ndarray = JOINT_LIMITS_RAD,
    weights: np.ndarray | None = None,
    min_link_height_m: float | None = MIN_LINK_HEIGHT_M,
) -> IKSolution | None:
    """Like ``select_nearest`` but returns the IKSolution (q shifted by the chosen 2pi, flags
    kept; flags are 0 for plain arrays) or None."""
    q_cur = np.asarray(q_current_rad, dtype=float)
    if q_cur.shape != (6,):
        raise IKError(f"q_current_rad must have shape (6,), got {q_cur.shape}")
    lim = np.asarray(limits_rad, dtype=float)
    if lim.shape != (6, 2):
        raise IKError(f"limits_rad must have shape (6, 2), got {lim.shape}")
    w = np.ones(6) if weights is None else np.asarray(weights, dtype=float)
    if not solutions:
        return None
    Q = np.stack([s.q_rad if isinstance(s, IKSolution) else np.asarray(s) for s in solutions])
    cand = Q[:, None, :] + np.array([-_TWO_PI, 0.0, _TWO_PI])[None, :, None]  # (n, 3, 6)
    ok = (cand >= lim[:, 0] - 1e-12) & (cand <= lim[:, 1] + 1e-12)
    dist = np.where(ok, np.abs(cand - q_cur), np.inf)
    k = np.argmin(dist, axis=1)  # (n, 6): best shift per joint
    best = np.take_along_axis(cand, k[:, None, :], axis=1)[:, 0, :]
    d = np.take_along_axis(dist, k[:, None, :], axis=1)[:, 0, :] * w
    feasible = np.all(np.isfinite(d), axis=1)
    if min_link_height_m is not None:  # an elbow-down branch puts the arm through the table
        feasible &= link_heights_m(Q).min(axis=-1) >= min_link_height_m
    if not np.any(feasible):
        return None
    score = np.where(feasible, d.max(axis=1) + 1e-6 * (d**2).sum(axis=1), np.inf)
    i = int(np.argmin(score))
    s = solutions[i]
    if isinstance(s, IKSolution):
        return IKSolution(best[i].copy(), s.shoulder, s.wrist, s.elbow)
    return IKSolution(best[i].copy(), 0, 0, 0)


def select_nearest(
    solutions: list[IKSolution] | list[np.ndarray],
    q_current_rad: np.ndarray,
    limits_rad: np.ndarray = JOINT_LIMITS_RAD,
    weights: np.ndarray | None = None,
    min_link_height_m: float | None = MIN_LINK_HEIGHT_M,
) -> np.ndarray | None:
    """The solution nearest to q_current (6,) [rad] inside limits (6, 2) [rad], or None.
    Solutions whose elbow or wrist frames lie below ``min_link_height_m`` above the table are
    never chosen (None: no such rule).

    Each joint may be shifted by +-2pi when the shifted value stays inside the limits (the
    UR10e joints turn +-2pi); per joint the representative closest to the current value is
    used. Distance: weighted max-norm over joints (``weights`` (6,), default 1), tie broken by
    the squared 2-norm, so the move that finishes soonest under equal joint speeds wins.
    """
    best = nearest_solution(solutions, q_current_rad, limits_rad, weights, min_link_height_m)
    return None if best is None else best.q_rad


def ik_nearest(
    T_base_tcp: np.ndarray,
    q_current_rad: np.ndarray,
    T_flange_tcp: np.ndarray | None = None,
    limits_rad: np.ndarray = JOINT_LIMITS_RAD,
) -> np.ndarray | None:
    """Closed-form solution nearest q_current within limits, or None if unreachable."""
    q_cur = np.asarray(q_current_rad, dtype=float)
    if q_cur.shape != (6,):
        raise IKError(f"q_current_rad must have shape (6,), got {q_cur.shape}")
    return select_nearest(ik(T_base_tcp, T_flange_tcp, float(q_cur[5])), q_cur, limits_rad)
