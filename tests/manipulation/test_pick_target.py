"""The one PickTarget: grasp shape from an object's points (stray points dropped), the
neighbours and the load, the frame mapping, and the keywords the planner gets."""

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from manipulation.pick_target import (
    OBSTACLE_CELL_M,
    PickTarget,
    grasp_shape,
    obstacle_points,
    pick_target,
    target_from_points,
)


def _box_points(center, size, yaw_rad, n=800, seed=0):
    """Points on the top and sides of a box (plan-view rectangle size[:2], height size[2])."""
    rng = np.random.default_rng(seed)
    u = rng.uniform(-0.5, 0.5, (n, 3)) * size
    side = rng.random(n) < 0.5
    u[side, 0] = np.sign(u[side, 0]) * 0.5 * size[0]  # half of them on the long sides' faces
    u[:, 2] = np.where(side, u[:, 2], 0.5 * size[2])  # the rest on the top
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    R = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    return u @ R.T + center


def test_the_grasp_rectangle_matches_the_box_and_its_axis():
    size = np.array([0.12, 0.066, 0.06])
    pts = _box_points(np.array([0.7, 0.1, 0.03]), size, np.deg2rad(30))
    _, axis, ext, cxy = grasp_shape(pts, "box", None)
    assert ext[0] == pytest.approx(0.12, abs=0.002) and ext[1] == pytest.approx(0.066, abs=0.002)
    assert ext[2] == pytest.approx(0.06, abs=0.001)  # the top's height above the table
    assert abs(abs(axis @ [np.cos(np.pi / 6), np.sin(np.pi / 6)]) - 1) < 1e-3
    np.testing.assert_allclose(cxy, [0.7, 0.1], atol=0.002)


def test_a_few_flying_pixels_do_not_widen_the_grasp():
    """Three stray points 5-9 cm out (a real depth camera's edge pixels) would make a 66 mm
    box look 12 cm wide: too wide for an 85 mm stroke. They are dropped."""
    size = np.array([0.12, 0.066, 0.06])
    c = np.array([0.8, 0.2, 0.03])
    pts = _box_points(c, size, 0.0)
    stray = c + np.array([[0.0, 0.09, 0.0], [-0.07, 0.05, -0.02], [0.06, -0.07, 0.01]])
    _, _, clean, _ = grasp_shape(pts, "box", None)
    _, _, ext, cxy = grasp_shape(np.vstack([pts, stray]), "box", None)
    assert ext[1] == pytest.approx(0.066, abs=0.002) and ext[0] == pytest.approx(0.12, abs=0.002)
    assert abs(ext[1] - clean[1]) < 0.001
    np.testing.assert_allclose(cxy, c[:2], atol=0.002)


def test_rim_classes_keep_their_points_for_the_rim_search():
    pts = _box_points(np.array([0.6, 0.0, 0.03]), np.array([0.14, 0.14, 0.05]), 0.0)
    gp, axis, ext, cxy = grasp_shape(pts, "bowl", (0.14, 0.14, 0.05))
    assert gp is pts and axis is None and cxy is None and ext == (0.14, 0.14, 0.05)


def test_neighbours_and_load_are_split_from_the_scene():
    c = np.array([0.7, 0.0, 0.03])
    obj = _box_points(c, np.array([0.06, 0.06, 0.06]), 0.0, n=300)
    neighbour = _box_points(np.array([0.7, 0.12, 0.04]), np.array([0.05, 0.05, 0.08]), 0, n=200)
    on_top = _box_points(np.array([0.7, 0.0, 0.08]), np.array([0.03, 0.03, 0.03]), 0, n=100)
    table = np.column_stack([np.random.default_rng(1).uniform(0.4, 0.9, (400, 2)), np.zeros(400)])
    scene = np.vstack([obj, neighbour, on_top, table])
    t = target_from_points(c, obj, scene, extent_m=(0.06, 0.06, 0.06), class_hint="cube")
    assert t.obstacles_xy_m is not None and t.load_points_m is not None
    assert np.all(np.abs(t.obstacles_xy_m[:, 1] - 0.12) < 0.04)  # only the neighbour
    assert np.all(t.load_points_m[:, 2] > 0.07)  # only what stands on the cube
    assert t.class_hint == "cube" and t.grasp_center_m is not None
    np.testing.assert_allclose(t.grasp_point_m, [0.7, 0.0, 0.03], atol=0.002)


def test_what_rests_on_a_box_is_told_from_a_neighbour_beside_it():
    c = np.array([0.6, 0.0, 0.035])
    box = _box_points(c, np.array([0.13, 0.07, 0.07]), 0.0, n=600)
    ball = _box_points(np.array([0.62, 0.0, 0.095]), np.array([0.05, 0.05, 0.05]), 0, n=200)
    tall = _box_points(np.array([0.6, 0.065, 0.06]), np.array([0.05, 0.05, 0.12]), 0, n=200)
    ext = (0.13, 0.07, 0.07)
    loaded = target_from_points(c, box, np.vstack([box, ball]), extent_m=ext, class_hint="box")
    assert loaded.resting_points_m is not None and len(loaded.resting_points_m) > 50
    assert loaded.pick_kwargs()["resting_points_m"] is loaded.resting_points_m
    # a tall neighbour touching the box's long side is no load (outside the inscribed circle)
    free = target_from_points(c, box, np.vstack([box, tall]), extent_m=ext, class_hint="box")
    assert free.resting_points_m is None and free.load_points_m is not None


def test_pick_target_maps_a_camera_frame_result_to_the_base():
    """A result in a camera frame: centroid and points go through T_base_frame; its extent
    (along camera axes) is not used as a plan-view radius."""
    c_base = np.array([0.7, 0.05, 0.03])
    pts_base = _box_points(c_base, np.array([0.1, 0.05, 0.06]), 0.3, n=400)
    T = np.eye(4)
    T[:3, :3] = np.array([[0, -1, 0], [-1, 0, 0], [0, 0, -1]])  # a camera looking down
    T[:3, 3] = [0.6, 0.0, 0.9]
    Tinv = np.linalg.inv(T)
    pts_cam = pts_base @ Tinv[:3, :3].T + Tinv[:3, 3]
    geo = SimpleNamespace(points_world=pts_cam.reshape(1, 20, 20, 3),
                          valid=np.ones((1, 20, 20), bool))  # fmt: skip
    res = SimpleNamespace(status="found", centroid_m=Tinv[:3, :3] @ c_base + Tinv[:3, 3],
                          masks=np.ones((1, 20, 20), bool), extent_m=(0.3, 0.3, 0.3),
                          chosen_class=None, centroid_view_m=None)  # fmt: skip
    parse = SimpleNamespace(target=SimpleNamespace(head="box"))
    t = pick_target(res, geo, T, parse)
    np.testing.assert_allclose(t.centroid_m, c_base, atol=1e-9)
    assert t.class_hint == "box"  # from the parse: perception named no class
    assert t.extent_m[0] == pytest.approx(0.1, abs=0.003)
    assert t.extent_m[1] == pytest.approx(0.05, abs=0.003)


def test_pick_target_refuses_a_result_without_a_target():
    res = SimpleNamespace(status="not_found", centroid_m=None)
    with pytest.raises(ValueError, match="not_found"):
        pick_target(res, None, np.eye(4))


def test_an_extent_without_an_axis_or_points_is_no_grasp_frame():
    t = PickTarget(centroid_m=np.zeros(3), extent_m=(0.1, 0.05, 0.05), class_hint="box")
    assert t.pick_kwargs()["extent_m"] is None
    t2 = PickTarget(centroid_m=np.zeros(3), extent_m=(0.1, 0.05, 0.05),
                    principal_axis_xy=np.array([1.0, 0.0]))  # fmt: skip
    assert t2.pick_kwargs()["extent_m"] == (0.1, 0.05, 0.05)
    np.testing.assert_array_equal(t2.grasp_point_m, np.zeros(3))


def _wall_arc(center_xy, r, arc_rad, n=600, height=0.12, seed=3):
    """Points on the side of a vertical cylinder that one camera sees: an arc of arc_rad
    facing -x, 1 mm noise."""
    rng = np.random.default_rng(seed)
    t = np.pi + rng.uniform(-0.5, 0.5, n) * arc_rad
    pts = np.column_stack([center_xy[0] + r * np.cos(t), center_xy[1] + r * np.sin(t),
                           rng.uniform(0.005, height, n)])  # fmt: skip
    return pts + rng.normal(0, 0.001, pts.shape)


def test_a_can_seen_from_one_side_is_centred_on_its_axis():
    c, r = np.array([0.7, -0.1]), 0.033
    pts = _wall_arc(c, r, np.pi)  # the half facing the camera
    _, _, ext_box, cxy_box = grasp_shape(pts, "box", None)  # a rectangle: on the seen side
    assert np.linalg.norm(cxy_box - c) > 0.012
    _, _, ext, cxy = grasp_shape(pts, "can", None)
    np.testing.assert_allclose(cxy, c, atol=0.003)
    assert ext[0] == ext[1] == pytest.approx(2 * r, abs=0.004)


def test_a_round_class_whose_points_are_not_round_keeps_the_rectangle():
    pts = _box_points(np.array([0.6, 0.1, 0.03]), np.array([0.12, 0.03, 0.06]), 0.0)
    (_, _, ext_can, cxy_can), (_, _, ext_box, cxy_box) = (grasp_shape(pts, k, None)
                                                          for k in ("can", "box"))  # fmt: skip
    assert ext_can == pytest.approx(ext_box) and cxy_can == pytest.approx(cxy_box)
    assert ext_can[0] == pytest.approx(0.12, abs=0.002)


def test_a_bottle_neck_of_a_few_points_sets_the_top():
    """Thousands of points on the body, a dozen on the neck: the top is the neck's (a low top
    puts the palm on it), and one flying pixel above does not raise it."""
    body = _wall_arc(np.array([0.6, 0.0]), 0.032, np.pi, n=3000, height=0.15)
    rng = np.random.default_rng(4)
    neck = np.column_stack([0.6 + rng.normal(0, 0.004, 12), rng.normal(0, 0.004, 12),
                            np.linspace(0.2, 0.23, 12)])  # fmt: skip
    fly = np.array([[0.6, 0.0, 0.31]])
    top = grasp_shape(np.vstack([body, neck, fly]), "bottle", None)[2][2]
    assert top == pytest.approx(0.23, abs=0.01) and top < 0.25
    assert float(np.percentile(np.vstack([body, neck])[:, 2], 99.0)) < 0.16  # what it was


def test_a_neck_the_masks_missed_still_sets_the_palm_height():
    """The bottle's body under the mask, its neck only among the scene points (too thin for
    the mask at 128 px): the palm must clear the neck. An arm link 30 cm up is not the
    bottle, and a neighbour beside it is not in its column."""
    c = np.array([0.6, 0.0])
    body = _wall_arc(c, 0.032, np.pi, n=3000, height=0.15)
    rng = np.random.default_rng(5)
    neck = np.column_stack([c[0] + rng.normal(0, 0.004, 40), c[1] + rng.normal(0, 0.004, 40),
                            rng.uniform(0.16, 0.23, 40)])  # fmt: skip
    arm = np.column_stack([np.full(20, c[0]), np.full(20, c[1]), np.linspace(0.45, 0.5, 20)])
    tall_neighbour = np.column_stack([np.full(20, c[0] + 0.09), np.full(20, c[1]),
                                      np.linspace(0.0, 0.3, 20)])  # fmt: skip
    table = np.column_stack([rng.uniform(0.4, 0.8, 500), rng.uniform(-0.2, 0.2, 500),
                             np.zeros(500)])  # fmt: skip
    scene = np.vstack([body, neck, arm, tall_neighbour, table])
    centroid = np.array([c[0], c[1], 0.08])
    without = target_from_points(centroid, body, np.vstack([body, table]), class_hint="bottle")
    t = target_from_points(centroid, body, scene, class_hint="bottle")
    assert without.extent_m[2] < 0.16
    assert t.extent_m[2] == pytest.approx(0.23, abs=0.01)


def test_a_box_seen_through_the_d435_model_fits_the_gripper():
    """The 813 mask points of a 119 x 68 mm box (yaw 106 deg) as the sim's D435 sensor model
    gave them on four 128 px views (`--shift noise`, episode r17000000-noise-0016, true
    masks, before the free-space vote): 2% are flying pixels spread 1-12 cm off the box.
    The rectangle of all the points, cut by a 1% band along its own axes, was 114 mm wide
    (refused: over the 81 mm a 2F-85 takes); without the sparse points and with the band's
    own orientation, its side faces' medians give the box's own width."""
    pts = np.load(Path(__file__).parent / "data" / "box_d435_points.npy").astype(float)
    _, axis, ext, cxy = grasp_shape(pts, "box", None)
    assert ext[1] == pytest.approx(0.0676, abs=0.003) and ext[1] < 0.081
    assert ext[0] == pytest.approx(0.1193, abs=0.004)
    yaw = np.deg2rad(106.31)
    assert abs(abs(axis @ [np.cos(yaw), np.sin(yaw)]) - 1) < 0.01
    np.testing.assert_allclose(cxy, [0.6902, -0.1533], atol=0.006)


def test_a_streak_of_flying_pixels_is_too_sparse_to_be_the_object():
    """3% of the points fly off one long side, spread along the rays down to the table (more
    than the 1% band can cut): each lies centimetres from the next, the box's points a few
    millimetres apart, so they are dropped as sparse and the width stays the box's."""
    size = np.array([0.12, 0.066, 0.06])
    c = np.array([0.75, 0.1, 0.03])
    pts = _box_points(c, size, 0.0, n=800, seed=5)
    rng = np.random.default_rng(6)
    s = rng.uniform(0.0, 1.0, 25)
    streak = np.column_stack(
        [c[0] + rng.uniform(-0.06, 0.06, 25), c[1] + 0.033 + 0.05 * s, 0.06 * (1.0 - s)]
    )
    _, _, ext, _ = grasp_shape(np.vstack([pts, streak]), "box", None)
    assert ext[1] == pytest.approx(0.066, abs=0.003)
    assert ext[2] == pytest.approx(0.06, abs=0.001)


def test_a_flat_sided_box_is_as_wide_as_its_faces_not_their_noise():
    """A depth camera scatters a box's points by a few millimetres along its rays: the
    rectangle spans the scatter (8-10 mm too wide at 4 mm), the side faces' medians do not.
    A mug, not flat-sided, keeps its rectangle; a face the views missed leaves its axis alone."""
    size = np.array([0.12, 0.068, 0.06])
    c = np.array([0.7, -0.1, 0.03])
    yaw = np.deg2rad(20.0)
    rng = np.random.default_rng(7)
    u = rng.uniform(-0.5, 0.5, (2000, 3)) * size
    face = rng.integers(0, 5, 2000)  # 0: top, 1-2: the long faces, 3-4: the ends
    u[face == 0, 2] = 0.5 * size[2]
    u[face == 1, 1], u[face == 2, 1] = 0.5 * size[1], -0.5 * size[1]
    u[face == 3, 0], u[face == 4, 0] = 0.5 * size[0], -0.5 * size[0]
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]])
    pts = u @ R.T + c
    noisy = pts + rng.normal(0.0, 0.004, pts.shape) * [1.0, 1.0, 0.3]
    _, _, rect, _ = grasp_shape(noisy, "mug", None)
    _, axis, ext, cxy = grasp_shape(noisy, "box", None)
    assert rect[1] > 0.068 + 0.004  # what the rectangle gives
    assert ext[1] == pytest.approx(0.068, abs=0.0015) and ext[0] == pytest.approx(0.12, abs=0.002)
    np.testing.assert_allclose(cxy, c[:2], atol=0.0015)
    assert abs(abs(axis @ [np.cos(yaw), np.sin(yaw)]) - 1) < 2e-3
    across = (noisy[:, :2] - c[:2]) @ [-np.sin(yaw), np.cos(yaw)]
    hidden = noisy[~((across < -0.02) & (noisy[:, 2] < 0.05))]  # one long face unseen
    assert grasp_shape(hidden, "box", None)[2][1] == grasp_shape(hidden, "mug", None)[2][1]


def test_a_round_class_seen_as_a_near_square_closes_on_its_longer_side():
    # a can whose arc the views did not catch: 67 x 58 mm of points. The narrower side is a
    # side the views missed, so the grasp takes the longer as the diameter (a square: any yaw
    # may then close on it, to clear a neighbour); a box keeps its rectangle
    pts = _box_points(np.array([0.6, 0.1, 0.06]), np.array([0.067, 0.058, 0.12]), 0.3)
    _, _, ext_can, _ = grasp_shape(pts, "can", None)
    _, _, ext_box, _ = grasp_shape(pts, "box", None)
    assert ext_can[0] == ext_can[1] == pytest.approx(0.067, abs=0.003)
    assert ext_box[1] == pytest.approx(0.058, abs=0.003)


def test_the_neighbours_height_map_keeps_the_nearest_and_highest_of_every_cell():
    # a dense cluttered table: far more neighbour points than the map holds. A random sample
    # of them missed the tall thin neighbour beside the target; the map never does
    c = np.array([0.7, 0.0, 0.06])
    rng = np.random.default_rng(3)
    far = np.column_stack([rng.uniform(0.5, 0.9, 40000), rng.uniform(-0.2, 0.2, 40000),
                           rng.uniform(0.02, 0.05, 40000)])  # fmt: skip
    far = far[np.linalg.norm(far[:, :2] - c[:2], axis=1) > 0.12]
    pole = np.column_stack([np.full(60, 0.7), np.full(60, 0.062), np.linspace(0.02, 0.21, 60)])
    scene = np.vstack([far, pole])
    obs = obstacle_points(scene, None, c, (0.06, 0.06, 0.12), n_max=500)
    assert len(obs) == 500
    d = np.linalg.norm(obs[:, :2] - c[:2], axis=1)
    assert d.min() == pytest.approx(0.062, abs=1e-9)  # the pole, nearest of all
    assert obs[np.argmin(d), 2] == pytest.approx(0.21)  # at its top height
    # each kept cell is a real point's plan position, and no cell lost its highest point
    cells = np.floor(scene[:, :2] / OBSTACLE_CELL_M).astype(int)
    kept = np.floor(obs[:, :2] / OBSTACLE_CELL_M).astype(int)
    for k, z in zip(kept[:50], obs[:50, 2], strict=True):
        assert z == scene[(cells == k).all(1), 2].max()
