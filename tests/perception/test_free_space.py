"""Points another view sees through are dropped (perception.geometry.free_space)."""

from __future__ import annotations

import numpy as np

from perception.geometry.base import SceneGeometry, ViewQuality
from perception.geometry.free_space import (
    depth_edges,
    ranges,
    seen_through,
    without_free_space,
)

H = W = 48
K = np.array([[60.0, 0, W / 2], [0, 60.0, H / 2], [0, 0, 1]])


def _cam(x_m: float) -> np.ndarray:
    """T_world_cam of a camera at (x_m, 0, 0) looking along world +z (OpenCV axes)."""
    T = np.eye(4)
    T[0, 3] = x_m
    return T


def _wall(T: np.ndarray, z_m: float = 1.0) -> np.ndarray:
    """(H, W, 3) world points where the camera T's pixel rays meet the plane z = z_m [m]."""
    v, u = np.mgrid[0:H, 0:W].astype(float)
    x = (u - K[0, 2]) / K[0, 0] * z_m
    y = (v - K[1, 2]) / K[1, 1] * z_m
    return np.stack([x + T[0, 3], y, np.full((H, W), z_m)], -1)


def _rig(xs=(0.0, 0.2)):
    Ts = np.stack([_cam(x) for x in xs])
    pts = np.stack([_wall(T) for T in Ts])
    return pts, np.ones((len(xs), H, W), bool), np.stack([K] * len(xs)), Ts


def _fly(pts, view, rows, cols, z_m=0.8):
    """Pull pixels of one view in along their rays to z_m: points in front of the wall."""
    pts[view, rows, cols] *= z_m / pts[view, rows, cols, 2:3]


def test_a_flying_patch_in_front_of_the_wall_goes_and_the_wall_stays():
    pts, valid, Ks, Ts = _rig()
    _fly(pts, 0, slice(20, 23), slice(20, 23))
    gone = seen_through(pts, valid, Ks, Ts)
    assert gone[0, 20:23, 20:23].all()  # view 1 sees the wall 20 cm behind them
    assert gone.sum() == 9  # nothing of the wall itself


def test_an_occluded_point_is_kept_and_a_hole_is_no_witness():
    pts, valid, Ks, Ts = _rig()
    _fly(pts, 0, slice(20, 23), slice(20, 23))
    # where view 1 looks toward the patch, something nearer stands: it cannot see past it
    occluded = pts.copy()
    occluded[1, :, :] = _wall(Ts[1], 0.5)
    assert not seen_through(occluded, valid, Ks, Ts)[0].any()
    holes = valid.copy()
    holes[1] = False  # view 1 has no depth at all: no evidence of free space
    assert not seen_through(pts, holes, Ks, Ts)[0].any()


def test_votes_through_must_outnumber_views_that_see_the_point():
    pts, valid, Ks, Ts = _rig((0.0, 0.2, 0.0))
    _fly(pts, 0, slice(20, 23), slice(20, 23))
    pts[2] = pts[0]  # a third view at view 0's pose saw the same patch: one against one
    gone = seen_through(pts, valid, Ks, Ts)
    assert not gone[0].any() and not gone[2].any()


def _face_before_wall(T: np.ndarray, x_edge_m: float) -> np.ndarray:
    """(H, W, 3): what camera T sees of a face at z = 0.8 m covering x < x_edge_m [m], in
    front of the wall at z = 1 m."""
    near, far = _wall(T, 0.8), _wall(T, 1.0)
    return np.where((near[..., 0] < x_edge_m)[..., None], near, far)


def test_a_point_beside_a_silhouette_keeps_its_neighbour():
    # view 0's last face column (x = 0.080 m) projects onto view 1's first wall pixel: its
    # ray meets the face plane at x = 0.086 m, just past the edge at 0.0805; the pixel
    # before it holds the face, so view 1 does not see past the point
    Ts = np.stack([_cam(0.0), _cam(0.206)])
    pts = np.stack([_face_before_wall(T, 0.0805) for T in Ts])
    valid = np.ones((2, H, W), bool)
    assert pts[0, 0, 30, 2] == 0.8 and pts[0, 0, 31, 2] == 1.0
    assert pts[1, 0, 15, 2] == 1.0 and pts[1, 0, 14, 2] == 0.8
    assert not seen_through(pts, valid, np.stack([K, K]), Ts).any()


def test_depth_edges_mark_steps_not_slopes():
    pts, valid, Ks, Ts = _rig((0.0,))
    slope = pts.copy()
    slope[0, :, :, 2] += np.linspace(0.0, 0.6, W)[None, :]  # a surface leaning away
    assert not depth_edges(ranges(slope, valid, Ts), valid, 0.015).any()
    step = pts.copy()
    step[0, :, 30:] *= 1.3
    e = depth_edges(ranges(step, valid, Ts), valid, 0.015)[0]
    assert e[:, 29:31].all() and not e[:, :27].any() and not e[:, 33:].any()


def _geometry(pts, valid, Ks, Ts) -> SceneGeometry:
    n = len(pts)
    P = np.where(valid[..., None], pts, np.nan).astype(np.float32)
    return SceneGeometry(
        depth_m=np.where(valid, pts[..., 2], np.nan).astype(np.float32),
        valid=valid,
        K=Ks,
        T_world_cam=Ts,
        points_world=P,
        frame="world",
        view_names=tuple(f"v{i}" for i in range(n)),
        quality=tuple(ViewQuality(1.0) for _ in range(n)),
        provider="calibrated",
    )


def test_without_free_space_invalidates_and_counts():
    pts, valid, Ks, Ts = _rig()
    _fly(pts, 0, slice(20, 23), slice(20, 23))
    geo = _geometry(pts, valid, Ks, Ts)
    out = without_free_space(geo)
    assert out.meta["free_space_dropped"] == [9, 0]
    assert not out.valid[0, 20:23, 20:23].any() and out.valid.sum() == valid.sum() - 9
    assert np.isnan(out.depth_m[0, 21, 21]) and np.isnan(out.points_world[0, 21, 21]).all()
    assert out.valid[1].all() and geo.valid.all()  # the input is not changed
    assert without_free_space(geo, tol_m=0.0) is geo
    one = _geometry(pts[:1], valid[:1], Ks[:1], Ts[:1])
    assert without_free_space(one) is one


def test_flying_pixels_of_the_d435_model_leave_the_objects():
    """On the sensor model's depth (sim.sensor, the `noise` shift), the points of each object's
    true masks that lie off its footprint are mostly flying pixels: the vote takes at least
    half of them away and keeps nearly all of the object."""
    from perception.geometry import build_provider
    from sim.episodes.rig import capture_fixed
    from sim.scene_yaml import load_scene
    from sim.shift import shift_scene
    from sim.world import World

    with World(shift_scene(load_scene(None), ("noise",), 5), seed=0) as world:
        sc = capture_fixed(world)
        states = world.object_states()
    geo = build_provider("calibrated").estimate(sc.capture)
    carved = without_free_space(geo)
    off = {"raw": 0, "carved": 0}
    on = {"raw": 0, "carved": 0}
    for s in states:
        lo, hi = s.aabb_min_world[:2] - 0.005, s.aabb_max_world[:2] + 0.005
        for name, g in (("raw", geo), ("carved", carved)):
            for k, v in enumerate(sc.capture.views):
                P = g.points_world[k][(sc.masks[v.name] == s.instance_id) & g.valid[k]][:, :2]
                inside = np.all((P >= lo) & (P <= hi), axis=1)
                off[name] += int((~inside).sum())
                on[name] += int(inside.sum())
    assert off["raw"] > 100  # the model does put points where nothing is
    assert off["carved"] <= 0.5 * off["raw"]
    assert on["carved"] >= 0.97 * on["raw"]
