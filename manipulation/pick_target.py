"""One pick target, built once from a perception answer: what pick needs about the chosen object
besides its centre (its own points, the points of whatever stands near it, its grasp shape),
in the robot base frame [m], z up from the table top.

The episode runner and ``triangulang robot`` both build it with ``pick_target`` and hand it to
the planner through ``PickTarget.pick_kwargs``: one route for the sim and the real cell. The
point functions are pure numpy."""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

TABLE_POINT_Z_M = 0.004  # scene points below this height [m] are the table top
OBSTACLE_RADIUS_M = 0.25  # scene points this close (plan view) to the target may block a finger
RIM_CLASSES = ("bowl", "plate")  # grasped by the rim: pick finds the rim in the points
ROUND_CLASSES = ("can", "bottle", "ball")  # round in plan view: their centre is a circle's
ROUND_SQUARE = 0.8  # a round class's rectangle this near square is its circle's square


@dataclass(frozen=True)
class PickTarget:
    """The chosen object in the robot base frame, built by keyword.

    centroid_m (3,): the fused centre [m]; centroid_view_m (3,): the chosen view's estimate;
    grasp_center_m (3,): where the fingers close when it differs from the centroid (body
    classes: the centre of the plan-view rectangle of the object's points, at the centroid's
    height); extent_m (3,): the grasp extent (length along principal_axis_xy, width, top
    height) or, for rim classes, the perceived extent [m]; principal_axis_xy (2,) unit;
    object_points_m (N, 3): the object's points, given for rim classes (pick finds the rim);
    obstacles_xy_m (M, 3): points of the neighbours with their heights [m]; load_points_m
    (L, 3): points standing on or in the object (a place checks them); resting_points_m
    (R, 3): points over the middle of its top (pick refuses a box carrying something);
    class_hint: the vocabulary class (the one perception chose, else the command's head
    noun)."""

    centroid_m: np.ndarray
    centroid_view_m: np.ndarray | None = None
    grasp_center_m: np.ndarray | None = None
    extent_m: tuple[float, float, float] | None = None
    principal_axis_xy: np.ndarray | None = None
    object_points_m: np.ndarray | None = None
    obstacles_xy_m: np.ndarray | None = None
    load_points_m: np.ndarray | None = None
    resting_points_m: np.ndarray | None = None
    class_hint: str | None = None

    @property
    def grasp_point_m(self) -> np.ndarray:
        """(3,) the point pick aims at [m]: the grasp centre where known, else the centroid."""
        return np.asarray(
            self.centroid_m if self.grasp_center_m is None else self.grasp_center_m, float
        )

    def pick_kwargs(self) -> dict:
        """The shape keywords of manipulation.pick.pick / plan_grasp. An extent without an axis
        or points is no grasp frame (its axes are the camera's or the support's): dropped."""
        ext = self.extent_m
        if ext is not None and self.principal_axis_xy is None and self.object_points_m is None:
            ext = None
        return {
            "extent_m": ext,
            "principal_axis_xy": self.principal_axis_xy,
            "class_hint": self.class_hint,
            "obstacles_xy_m": self.obstacles_xy_m,
            "object_points_m": self.object_points_m,
            "resting_points_m": self.resting_points_m,
        }


def grasp_shape(pts: np.ndarray | None, class_hint: str | None, ext):
    """(object_points_m, principal_axis_xy, extent_m, center_xy) for pick. Rim classes get the
    points; body classes the minimum-area plan-view rectangle of the points (axis along its
    long side, extent = (length, width, top height), its centre): a point-cloud PCA is biased
    by where the views happen to sample the sides (a box seen from four sides looks square to
    it), and the rectangle's centre is where the fingers must close even where the fused
    centroid leans toward the better-seen side. Stray points (a real depth camera's flying
    pixels on the mask's edge) are dropped first, sparse ones and those outside the robust
    band: a rectangle spans every point."""
    if pts is None or len(pts) < 3:
        return None, None, None, None
    if class_hint in RIM_CLASSES:
        return pts, None, None if ext is None else tuple(float(v) for v in ext), None
    dense = without_sparse_points(pts)  # for the footprint only: a neck's few points set the top
    xy = _without_stray_points(np.ascontiguousarray(dense[:, :2], dtype=np.float32))
    (cx, cy), (w, h), angle = cv2.minAreaRect(xy)
    a = np.deg2rad(angle)
    axis = np.array([np.cos(a), np.sin(a)])
    length, width = (w, h) if w >= h else (h, w)
    if h > w:
        axis = np.array([-axis[1], axis[0]])
    circle = round_footprint(xy, length) if class_hint in ROUND_CLASSES else None
    if circle is not None:  # the wall's arc, wherever the views happened to see it
        (cx, cy), r = circle
        length = width = 2.0 * r
    elif class_hint in ROUND_CLASSES and width >= ROUND_SQUARE * length:
        width = length  # round but no arc to fit: the diameter is the longer side (the shorter
        # one is a side the views missed), and then any yaw may close on it
    top = object_top_m(pts)
    c = np.array([cx, cy], float)
    if class_hint in FLAT_CLASSES:  # where the side faces are, not where their noise reaches
        c, length, width = flat_faces(dense, c, axis, length, width, top)
    return None, axis, (float(length), float(width), top), c


FLAT_CLASSES = ("box", "cube")  # flat vertical sides: the fingers close on two faces
FACE_BAND = (0.2, 0.008)  # side points: above this share of the top, below the top by [m]
FACE_INSET_M = 0.012  # ... away from the other faces' edges [m]
FACE_DEPTH_M = 0.025  # ... and this close inside the rectangle's edge [m]
FACE_MIN_POINTS = 8  # each face needs this many points ...
FACE_BALANCE = 0.25  # ... and this share of its opposite face's


def flat_faces(pts, center_xy, axis, length_m: float, width_m: float, top_m: float):
    """(centre (2,), length, width) [m] of a flat-sided object from its points (N, 3) on its
    side faces, given its rectangle (centre, unit axis along the length, extents). A face's
    points lie on a plane, so the median of their distances along its normal is where it
    stands; a rectangle spans their noise instead (a depth camera's error along the rays, a
    few millimetres at a metre, widened a 68 mm box by 6-10 mm on the D435 model). Side points:
    below the top face, above the table's edge pixels, inset from the faces across and near
    the rectangle's edge; each axis is corrected only where both of its faces hold enough
    points (FACE_MIN_POINTS, and FACE_BALANCE of the other's), and never widened."""
    u = np.asarray(axis, float)
    frame = np.stack([u, np.array([-u[1], u[0]])])  # rows: along the length, across
    q = (np.asarray(pts, float)[:, :2] - center_xy) @ frame.T
    z = np.asarray(pts, float)[:, 2]
    side = (z > FACE_BAND[0] * top_m) & (z < top_m - FACE_BAND[1])
    half = [0.5 * length_m, 0.5 * width_m]
    c = np.zeros(2)
    for k in (0, 1):
        inner = side & (np.abs(q[:, 1 - k]) < half[1 - k] - FACE_INSET_M)
        inner &= np.abs(q[:, k]) > half[k] - FACE_DEPTH_M
        hi, lo = q[inner & (q[:, k] > 0), k], q[inner & (q[:, k] < 0), k]
        if min(len(hi), len(lo)) < max(FACE_MIN_POINTS, FACE_BALANCE * max(len(hi), len(lo))):
            continue  # a face unseen: what lies there is the other faces' scatter
        a, b = float(np.median(lo)), float(np.median(hi))
        if b - a < 2.0 * half[k]:
            half[k], c[k] = 0.5 * (b - a), 0.5 * (a + b)
    return center_xy + c @ frame, 2.0 * half[0], 2.0 * half[1]


ROUND_RMS_M, ROUND_RMS_FRACTION = 0.004, 0.15  # a round footprint's points: this close [m, x r]


def round_footprint(xy: np.ndarray, length_m: float):
    """((cx, cy), r) [m] of the circle through a round object's plan-view points (N, 2): an
    algebraic least-squares fit, which finds the axis from an arc. A minimum-area rectangle's
    centre sits on the seen side of a cylinder seen from one side (up to r / 2 off: 16 mm on a
    can); the fit does not. None when it is implausible: fewer than 30 points, or a radius
    outside [0.35, 0.75] x the rectangle's length (a half-seen circle spans 2r by r, a full
    one 2r by 2r), or points farther from the circle than ROUND_RMS (RMS): not round."""
    if len(xy) < 30:
        return None
    x, y = np.asarray(xy, float).T
    A = np.column_stack([x, y, np.ones_like(x)])
    sol, *_ = np.linalg.lstsq(A, x * x + y * y, rcond=None)
    cx, cy = 0.5 * sol[0], 0.5 * sol[1]
    r2 = sol[2] + cx * cx + cy * cy
    if not (np.isfinite(r2) and r2 > 0):
        return None
    r = float(np.sqrt(r2))
    if not 0.35 * length_m <= r <= 0.75 * length_m:
        return None
    rms = float(np.sqrt(np.mean((np.hypot(x - cx, y - cy) - r) ** 2)))
    if rms > max(ROUND_RMS_M, ROUND_RMS_FRACTION * r):
        return None  # the points do not lie on a circle
    return (float(cx), float(cy)), r


TOP_SUPPORT = 5  # the top is the height this many of the object's points reach


def object_top_m(pts: np.ndarray) -> float:
    """The height [m] of an object's top from its points (N, 3): the TOP_SUPPORT-th highest.
    A low estimate lowers the grasp until the palm meets the top (a bottle's neck holds few
    points, and a 99th percentile cut it by 10 mm on a D435); a high one only raises the
    grasp. A depth camera's flying pixels lie between an edge and what is behind it, below
    the top, so they do not lift this estimate."""
    z = np.sort(np.asarray(pts, float)[:, 2])
    return float(z[max(0, len(z) - TOP_SUPPORT)])


STRAY_PERCENTILE = 1.0  # the plan-view spread is read between these percentiles ...
STRAY_TOLERANCE_M = 0.003  # ... grown by this much [m]: beyond it a point is a stray


SPARSE_NEIGHBOURS = 8  # a point's sparseness: its mean distance to this many nearest points
SPARSE_SIGMAS = 2.0  # ... more than this many standard deviations above the mean: a stray
SPARSE_MAX_POINTS = 1500  # above this many points the test runs on an even subsample
SPARSE_MIN_POINTS = 200  # ... and below this many it does not run


def without_sparse_points(pts: np.ndarray) -> np.ndarray:
    """pts (N, 3) [m] less the sparse ones (a statistical outlier test): a depth camera's
    flying pixels spread along the rays between an edge and the table, far from each other,
    while a surface's points lie a pixel apart. Left alone below SPARSE_MIN_POINTS: a few
    views' handful of points has no density to judge by (a 5 cm cube in two 96 px views lost
    an edge and its grasp closed onto it)."""
    P = np.asarray(pts, float)
    if len(P) < SPARSE_MIN_POINTS:
        return P
    step = max(1, -(-len(P) // SPARSE_MAX_POINTS))
    ref = P[::step]
    k = min(SPARSE_NEIGHBOURS, len(ref) - 1)
    d = np.linalg.norm(P[:, None, :] - ref[None, :, :], axis=-1)
    near = np.partition(d, k, axis=1)[:, 1 : k + 1].mean(axis=1)  # column 0: itself (or 0)
    return P[near <= near.mean() + SPARSE_SIGMAS * near.std()]


def _without_stray_points(xy: np.ndarray) -> np.ndarray:
    """xy (N, 2) [m] less the points beyond the [1, 99] percentile band (plus 3 mm) along the
    axes of their robust rectangle: the orientation, in 1 deg steps over 90 deg, whose band
    has the smallest area. With exact depth nothing real lies beyond it; a few flying pixels
    5 cm out would otherwise widen the grasp past the gripper's stroke. The orientation is not
    the minimum-area rectangle's of all the points: two strays tilt that one by 6 deg, and a
    band along a tilted axis keeps a long box's corners (13 mm of width on a 13 cm box)."""
    if len(xy) < 30:
        return xy
    a = np.deg2rad(np.arange(90.0))
    u = np.stack([np.cos(a), np.sin(a)])  # (2, 90): one axis per angle, the other is normal
    pu = xy @ u
    pv = xy @ np.stack([-u[1], u[0]])
    q = (STRAY_PERCENTILE, 100.0 - STRAY_PERCENTILE)
    lo_u, hi_u = np.percentile(pu, q, axis=0)
    lo_v, hi_v = np.percentile(pv, q, axis=0)
    k = int(np.argmin((hi_u - lo_u) * (hi_v - lo_v)))
    t = STRAY_TOLERANCE_M
    keep = (pu[:, k] >= lo_u[k] - t) & (pu[:, k] <= hi_u[k] + t)
    keep &= (pv[:, k] >= lo_v[k] - t) & (pv[:, k] <= hi_v[k] + t)
    return np.ascontiguousarray(xy[keep])


def object_points(pts: np.ndarray, c: np.ndarray, ext, margin_m: float = 0.02) -> np.ndarray:
    """Mask points that belong to the object: above the table top (mask edges bleed onto the
    table) and within the circle around the centroid that holds its robust extent (the
    extent's axes are the support plane's, not base x/y), grown by margin_m [m]."""
    keep = pts[:, 2] > TABLE_POINT_Z_M
    if ext is not None:
        r = 0.5 * float(np.hypot(ext[0], ext[1])) + margin_m
        keep &= np.linalg.norm(pts[:, :2] - c[:2], axis=1) <= r
    return pts[keep]


OBSTACLE_CELL_M = 0.004  # plan-view cell of the neighbours' height map [m]


def obstacle_points(all_m, target_m, c, ext, n_max: int = 2000) -> np.ndarray | None:
    """Points (M, 3) of whatever stands near the target (other objects), from the scene
    points: above the table, within OBSTACLE_RADIUS_M of the target, outside its footprint;
    each point's z is the obstacle's height there (manipulation.clearance).

    A height map, not a sample: per OBSTACLE_CELL_M cell, the cell's point nearest the target
    carrying the cell's highest z (never farther or lower than what stands there), the n_max
    nearest cells kept. A random sample of a cluttered table missed the tall neighbour beside
    a can, and the fingers then came down on it."""
    if len(all_m) == 0:
        return None
    r_target = 0.5 * float(np.hypot(ext[0], ext[1])) if ext is not None else 0.04
    d = np.linalg.norm(all_m[:, :2] - c[:2], axis=1)
    keep = (all_m[:, 2] > 0.01) & (all_m[:, 2] < 0.35) & (d > r_target + 0.012)
    keep &= d < OBSTACLE_RADIUS_M
    P, d = all_m[keep, :3], d[keep]
    if len(P) == 0:
        return None
    cells = np.floor(P[:, :2] / OBSTACLE_CELL_M).astype(np.int64)
    uniq, cell = np.unique(cells, axis=0, return_inverse=True)
    cell = cell.ravel()  # (N,) on every numpy version
    top = np.full(len(uniq), -np.inf)
    np.maximum.at(top, cell, P[:, 2])
    order = np.lexsort((d, cell))  # by cell, nearest first
    first = order[np.r_[True, cell[order][1:] != cell[order][:-1]]]
    out = np.column_stack([P[first, :2], top[cell[first]]])
    return out[np.argsort(d[first], kind="stable")[:n_max]]


def load_points(all_m, c, ext, n_max: int = 300) -> np.ndarray | None:
    """Points (M, 3) of whatever stands on or in the object (c, ext): inside its plan-view
    footprint and more than 1 cm above its top (a place checks them: the spot is taken)."""
    if len(all_m) == 0 or ext is None:
        return None
    r = 0.5 * float(max(ext[0], ext[1]))
    top = float(c[2] + 0.5 * ext[2])
    d = np.linalg.norm(all_m[:, :2] - c[:2], axis=1)
    P = all_m[(d < r) & (all_m[:, 2] > top + 0.01) & (all_m[:, 2] < 0.35), :3]
    if len(P) > n_max:
        P = P[np.random.default_rng(0).choice(len(P), n_max, replace=False)]
    return P if len(P) else None


RESTING_RISE_M = 0.02  # resting_points: this far above the object's perceived top [m] ...


def resting_points(all_m, c, ext) -> np.ndarray | None:
    """Points (R, 3) [m] over the middle of an object's top (c (3,), ext (3,)): within the
    circle its footprint's shorter side spans (a neighbour touching a long box's side stands
    outside it) and more than RESTING_RISE_M above its top, below 0.35 m (an arm above)."""
    if len(all_m) == 0 or ext is None:
        return None
    r = 0.5 * float(min(ext[0], ext[1]))
    top = float(c[2] + 0.5 * ext[2])
    d = np.linalg.norm(all_m[:, :2] - c[:2], axis=1)
    P = all_m[(d < r) & (all_m[:, 2] > top + RESTING_RISE_M) & (all_m[:, 2] < 0.35), :3]
    return P if len(P) else None


def apply_T(T: np.ndarray, p) -> np.ndarray:
    """Points p (..., 3) mapped by the rigid transform T (4, 4)."""
    p = np.asarray(p, float)
    return p @ T[:3, :3].T + T[:3, 3]


COLUMN_FRACTION = 0.35  # the column over a grasp: this x the grasp width around its centre
COLUMN_REACH_M = 0.08  # ... up to this far above the object's own top [m]


def column_top_m(scene_m: np.ndarray, center_xy, radius_m: float, top_m: float) -> float:
    """The top [m] the palm must clear: the object's own ``top_m``, or higher where the scene
    points (M, 3) in the column of ``radius_m`` over ``center_xy`` reach higher (the
    TOP_SUPPORT-th highest, at most COLUMN_REACH_M above): a bottle's neck that the masks
    missed (26 mm across: a few pixels at the backbone's 128 px) stands there, as does
    whatever rests on the object. Points farther up are not the object (an arm above it)."""
    d = np.hypot(scene_m[:, 0] - center_xy[0], scene_m[:, 1] - center_xy[1])
    z = scene_m[(d <= radius_m) & (scene_m[:, 2] > top_m), 2]
    z = np.sort(z[z <= top_m + COLUMN_REACH_M])
    return float(z[-TOP_SUPPORT]) if len(z) >= TOP_SUPPORT else float(top_m)


def target_from_points(
    centroid_m: np.ndarray,
    mask_points_m: np.ndarray,
    scene_points_m: np.ndarray,
    *,
    extent_m=None,
    class_hint: str | None = None,
    centroid_view_m: np.ndarray | None = None,
) -> PickTarget:
    """The PickTarget of an object (all inputs in the base frame [m]): centroid (3,), the points
    under its masks (N, 3), every valid scene point (M, 3), its robust extent (3,) along
    base-aligned support axes (None where unknown: no radius filter)."""
    c = np.asarray(centroid_m, float)
    ext = None if extent_m is None else np.asarray(extent_m, float)
    pts = object_points(np.asarray(mask_points_m, float).reshape(-1, 3), c, ext)
    scene = np.asarray(scene_points_m, float).reshape(-1, 3)
    obstacles = obstacle_points(scene, pts, c, ext)
    load, resting = load_points(scene, c, ext), resting_points(scene, c, ext)
    gp, axis, gext, gxy = grasp_shape(pts, class_hint, ext)
    if gext is not None and gxy is not None:  # whatever rises above the footprint's middle
        gext = (gext[0], gext[1], column_top_m(scene, gxy, COLUMN_FRACTION * gext[1], gext[2]))
    return PickTarget(
        centroid_m=c,
        centroid_view_m=None if centroid_view_m is None else np.asarray(centroid_view_m, float),
        grasp_center_m=None if gxy is None else np.array([gxy[0], gxy[1], c[2]]),
        extent_m=gext,
        principal_axis_xy=axis,
        object_points_m=gp,
        obstacles_xy_m=obstacles,
        load_points_m=load,
        resting_points_m=resting,
        class_hint=class_hint,
    )


def pick_target(result, geometry, T_base_frame: np.ndarray, parse=None) -> PickTarget:
    """The PickTarget of a found LocateResult: its masks' points and the scene's valid points
    from the capture's geometry (points_world (N, H, W, 3) and valid (N, H, W) in the result's
    frame), mapped to the base frame by T_base_frame (4, 4). The class hint is the class
    perception chose, else the parse's head noun. The result's extent lies along its frame's
    axes: used only where that frame's z is the base's (else no radius filter)."""
    if result.centroid_m is None:
        raise ValueError(f"no target in a {result.status!r} result")
    T = np.asarray(T_base_frame, float)
    P = np.asarray(geometry.points_world)
    valid = np.asarray(geometry.valid, bool)
    sel = np.asarray(result.masks, bool) & valid
    ext = None
    if result.extent_m is not None and np.allclose(T[:3, :3], np.eye(3)):
        ext = result.extent_m
    hint = getattr(result, "chosen_class", None)
    if hint is None and parse is not None:
        hint = parse.target.head
    cv = getattr(result, "centroid_view_m", None)
    return target_from_points(
        apply_T(T, result.centroid_m),
        apply_T(T, P[sel]),
        apply_T(T, P[valid]),
        extent_m=ext,
        class_hint=hint,
        centroid_view_m=None if cv is None else apply_T(T, cv),
    )
