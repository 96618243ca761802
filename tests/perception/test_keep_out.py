"""Keep-out capsules (perception.keep_out): the distance, the filter on a geometry, the View
field through the folder format, and the Localizer dropping a 'robot' from its answers."""

from __future__ import annotations

import numpy as np
import pytest

from perception.capture import Capture, CaptureError, View
from perception.geometry import build_provider
from perception.keep_out import (
    Capsule,
    capsule,
    capsule_distance,
    capsules_from_json,
    capsules_to_json,
    inside_keep_out,
    view_keep_out,
    without_keep_out,
)

H = W = 32
K = np.array([[40.0, 0, W / 2], [0, 40.0, H / 2], [0, 0, 1]])


def test_the_distance_to_a_capsule_its_sides_its_caps_and_a_sphere():
    c = capsule((0, 0, 0), (1, 0, 0), 0.1)
    pts = np.array([[0.5, 0.3, 0.0], [0.5, 0.05, 0.0], [1.3, 0.0, 0.0], [-0.2, 0.0, 0.0]])
    assert capsule_distance(pts, [c]) == pytest.approx([0.2, -0.05, 0.2, 0.1])
    ball = capsule((0, 0, 1), (0, 0, 1), 0.5)
    assert capsule_distance(np.array([[0, 0, 0.0]]), [c, ball]) == pytest.approx([-0.1])
    assert capsule_distance(np.array([[0, 0, 2.0]]), [ball]) == pytest.approx([0.5])
    assert np.isinf(capsule_distance(np.zeros((2, 3)), [])).all()


def test_inside_counts_the_margin_and_keeps_the_points_shape():
    c = capsule((0, 0, 0), (0, 0, 0.2), 0.05)
    pts = np.zeros((2, 2, 3))
    pts[0, 0] = (0.06, 0, 0.1)  # 1 cm outside
    pts[0, 1] = (0.08, 0, 0.1)  # 3 cm outside
    pts[1, 0] = (0, 0, 0.26)  # 1 cm past the cap
    pts[1, 1] = (np.nan, np.nan, np.nan)  # invalid depth
    hit = inside_keep_out(pts, [c], margin_m=0.015)
    assert hit.tolist() == [[True, False], [True, False]]
    assert not inside_keep_out(pts, [c], margin_m=0.0).any()
    assert not inside_keep_out(pts, [], margin_m=0.015).any()


@pytest.mark.parametrize(
    "a, b, r",
    [((0, 0), (0, 0, 1), 0.1), ((0, 0, np.nan), (0, 0, 1), 0.1), ((0, 0, 0), (1, 0, 0), 0)],
)
def test_a_bad_capsule_is_refused(a, b, r):
    with pytest.raises(ValueError, match="capsule"):
        capsule(a, b, r)


def _plane_capture(keep_out=((), ()), frame="world") -> Capture:
    """Two downward cameras 1 m over a flat floor (z = 0), the second 10 cm along x."""
    views = []
    for i, caps in enumerate(keep_out):
        T = np.diag([1.0, -1.0, -1.0, 1.0])
        T[:3, 3] = (0.1 * i, 0.0, 1.0)
        rgb = np.full((H, W, 3), 120, np.uint8)
        views.append(View(f"v{i}", rgb, np.ones((H, W), np.float32), K, T, caps))
    return Capture(tuple(views), frame)


def test_a_views_points_inside_its_own_capsules_are_dropped_and_counted():
    ball = capsule((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.105)  # on the floor under view 0
    cap = _plane_capture(keep_out=((ball,), ()))
    geo = build_provider("calibrated").estimate(cap)
    out = without_keep_out(geo, [v.keep_out for v in cap.views], cap.frame, margin_m=0.0)
    d = np.linalg.norm(geo.points_world[0], axis=-1)
    assert np.array_equal(~out.valid[0], d <= 0.105)  # exactly the disc under the ball
    disc = d <= 0.105
    assert np.isnan(out.points_world[0][disc]).all() and np.isnan(out.depth_m[0][disc]).all()
    assert out.valid[1].all()  # view 1 has no capsules: it keeps the same floor
    assert out.meta["keep_out_dropped"] == [int((d <= 0.105).sum()), 0]
    assert without_keep_out(geo, [(), ()], cap.frame) is geo
    # a geometry in another frame (a pose-free estimate anchored to an unposed camera)
    assert without_keep_out(geo, [v.keep_out for v in cap.views], "base") is geo


def test_the_view_field_keeps_its_capsules_through_resize_key_and_folder(tmp_path):
    c = capsule((0.1, 0.2, 0.3), (0.1, 0.2, 0.5), 0.04)
    cap = _plane_capture(keep_out=((c,), ()))
    plain = _plane_capture()
    assert cap.content_key() != plain.content_key()  # a cached state is not reused across
    assert cap.fit(16).views[0].keep_out == (c,)
    back = Capture.load(cap.save(tmp_path / "cap"))
    assert back.views[0].keep_out == (c,) and back.views[1].keep_out == ()
    assert back.content_key() == cap.content_key()
    assert capsules_from_json(capsules_to_json([c])) == (c,)
    with pytest.raises(CaptureError, match="keep_out"):
        View("v", np.zeros((4, 4, 3), np.uint8), keep_out=((0, 0, 0), (0, 0, 1), 0.1))
    with pytest.raises(ValueError, match="radius_m"):
        capsules_from_json([{"a_m": [0, 0, 0], "b_m": [0, 0, 1]}])
    assert isinstance(back.views[0].keep_out[0], Capsule)


def test_the_per_view_filter_is_the_plain_test_in_front_of_and_across_the_camera():
    rng = np.random.default_rng(0)
    # a camera at the origin looking along +z; its depth: a wall 1 m away with things nearer
    depth = np.ones((H, W), np.float32)
    depth[rng.random((H, W)) < 0.3] = rng.uniform(0.05, 0.9, 1)[0]
    depth[:4] = np.nan  # no depth there
    v, u = np.mgrid[0:H, 0:W].astype(float)
    pts = np.stack([(u - K[0, 2]) / K[0, 0] * depth, (v - K[1, 2]) / K[1, 1] * depth, depth], -1)
    caps = (
        capsule((0.05, 0.0, -0.3), (0.0, 0.02, 0.6), 0.08),  # through the camera's plane
        capsule((-0.2, -0.1, 0.9), (0.2, 0.1, 1.0), 0.05),  # in front, across the wall
        capsule((0.0, 0.0, -1.0), (0.1, 0.0, -0.8), 0.1),  # wholly behind
    )
    fast = view_keep_out(pts, depth, caps, K, np.eye(4), 0.015)
    assert np.array_equal(fast, inside_keep_out(pts, caps, 0.015))
    assert 0 < fast.sum() < fast.size
