import numpy as np
import pytest

from perception.centroid import TABLE_PLANE
from perception.instances import InstanceConfig, build_instances


def _box_skin(rng, c, half, side, n):
    """Points on a box's top face and on the vertical face facing ``side`` (+1/-1 along x)."""
    top = np.column_stack(
        [
            rng.uniform(-half[0], half[0], n),
            rng.uniform(-half[1], half[1], n),
            np.full(n, 2 * half[2]),
        ]
    )
    face = np.column_stack(
        [
            np.full(n, side * half[0]),
            rng.uniform(-half[1], half[1], n),
            rng.uniform(0, 2 * half[2], n),
        ]
    )
    return np.concatenate([top, face]) + np.array([c[0], c[1], 0.0])


def _views(clouds_per_view, hw=(40, 40)):
    """Pack per-view lists of point clouds into (N, Q, H, W) probs and (N, H, W, 3) points:
    query q of view v segments cloud q."""
    H, W = hw
    N, Q = len(clouds_per_view), max(len(c) for c in clouds_per_view)
    probs = np.zeros((N, Q, H, W), np.float32)
    points = np.zeros((N, H, W, 3))
    valid = np.zeros((N, H, W), bool)
    for v, clouds in enumerate(clouds_per_view):
        flat = 0
        for q, cloud in enumerate(clouds):
            idx = np.arange(flat, flat + len(cloud))
            r, col = np.divmod(idx, W)
            points[v, r, col] = cloud
            valid[v, r, col] = True
            probs[v, q, r, col] = 0.95
            flat += len(cloud)
    scores = np.full((N, Q), 0.9)
    return probs, scores, points, valid


def test_large_box_seen_from_opposite_sides_is_one_instance():
    rng = np.random.default_rng(0)
    c, half = (0.6, 0.0), np.array([0.068, 0.03, 0.034])  # a 136 mm box
    front = _box_skin(rng, c, half, -1, 300)
    back = _box_skin(rng, c, half, +1, 300)
    probs, scores, points, valid = _views([[front], [back]])
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, InstanceConfig())
    assert len(inst) == 1
    assert inst[0].views == (0, 1)
    np.testing.assert_allclose(inst[0].center_m, [0.6, 0.0, 0.034], atol=0.004)


def test_neighbouring_objects_stay_apart():
    rng = np.random.default_rng(1)
    half = np.array([0.025, 0.025, 0.025])
    a = [_box_skin(rng, (0.6, 0.0), half, s, 200) for s in (-1, 1)]
    b = [_box_skin(rng, (0.6, 0.075), half, s, 200) for s in (-1, 1)]  # 2.5 cm gap
    probs, scores, points, valid = _views([[a[0], b[0]], [a[1], b[1]]])
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, InstanceConfig())
    assert len(inst) == 2
    ys = sorted(float(i.center_m[1]) for i in inst)
    np.testing.assert_allclose(ys, [0.0, 0.075], atol=0.004)


def test_a_patch_of_floor_past_the_table_edge_is_no_instance():
    rng = np.random.default_rng(2)
    half = np.array([0.025, 0.025, 0.025])
    box = [_box_skin(rng, (0.6, 0.0), half, s, 200) for s in (-1, 1)]
    floor = [_box_skin(rng, (1.6, 0.5), half, s, 200) - [0.0, 0.0, 0.80] for s in (-1, 1)]
    probs, scores, points, valid = _views([[box[0], floor[0]], [box[1], floor[1]]])
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, InstanceConfig())
    assert len(inst) == 1 and inst[0].center_m[2] == pytest.approx(0.025, abs=0.004)
    # without a support plane both stay
    assert len(build_instances(probs, scores, points, valid, None, InstanceConfig())) == 2
    with pytest.raises(ValueError):
        InstanceConfig(below_support_m=-0.01)


def test_a_floor_patch_whose_mask_bleeds_onto_the_table_edge_is_still_no_instance():
    rng = np.random.default_rng(6)
    half = np.array([0.025, 0.025, 0.025])
    box = [_box_skin(rng, (0.6, 0.0), half, s, 200) for s in (-1, 1)]
    floor = [_box_skin(rng, (1.3, 0.5), half, s, 200) - [0.0, 0.0, 0.60] for s in (-1, 1)]
    # 4% of each floor mask on the table's edge, 20 cm nearer: the top of the raw cloud
    edge = [np.column_stack([np.full(16, 1.1), rng.uniform(0.45, 0.55, 16), np.zeros(16)])] * 2
    floor = [np.concatenate([f, e]) for f, e in zip(floor, edge, strict=True)]
    probs, scores, points, valid = _views([[box[0], floor[0]], [box[1], floor[1]]])
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, InstanceConfig())
    assert len(inst) == 1 and inst[0].center_m[0] == pytest.approx(0.6, abs=0.01)


@pytest.mark.parametrize("height_m, kept", [(0.004, False), (0.010, False), (0.024, True)])
def test_a_mark_flat_on_the_table_is_no_instance(height_m, kept):
    rng = np.random.default_rng(3)
    box = [_box_skin(rng, (0.6, 0.0), np.array([0.025, 0.025, 0.025]), s, 200) for s in (-1, 1)]
    # a shadow or a texture patch (or a plate-sized slab of the given height), 15 cm away
    mark = [_box_skin(rng, (0.6, 0.15), np.array([0.04, 0.04, height_m / 2]), s, 200)
            for s in (-1, 1)]  # fmt: skip
    probs, scores, points, valid = _views([[box[0], mark[0]], [box[1], mark[1]]])
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, InstanceConfig())
    assert len(inst) == (2 if kept else 1)
    assert any(abs(i.center_m[1]) < 0.01 for i in inst)  # the box always stays
    off = InstanceConfig(min_height_m=0.0)
    assert len(build_instances(probs, scores, points, valid, TABLE_PLANE, off)) == 2
    assert len(build_instances(probs, scores, points, valid, None, InstanceConfig())) == 2
    with pytest.raises(ValueError, match="min_height_m"):
        InstanceConfig(min_height_m=-0.01)


def test_split_components_turns_a_semantic_mask_into_one_proposal_per_blob():
    from perception.proposals import split_components

    probs = np.zeros((2, 1, 20, 20), np.float32)
    probs[0, 0, 2:6, 2:6] = 0.9  # two separated blobs in view 0
    probs[0, 0, 12:18, 12:18] = 0.7
    probs[0, 0, 0, 19] = 0.9  # a 1-pixel speck: noise
    probs[1, 0, 5:9, 5:9] = 0.8  # one blob in view 1
    out, scores = split_components(probs, np.array([1.0, 0.5]))
    assert out.shape == (2, 2, 20, 20) and scores.shape == (2, 2)
    # the components partition the thresholded mask, minus the speck
    assert not out[0, :, 0, 19].any()
    assert (out[0] > 0.5).sum() == 16 + 36
    assert np.allclose(sorted(scores[0]), [0.7, 0.9])
    assert np.isclose(scores[1, 0], 0.4) and scores[1, 1] == 0.0 and not out[1, 1].any()


def test_split_queries_cuts_each_confident_query_mask_into_its_blobs():
    from perception.proposals import split_queries

    probs = np.zeros((1, 3, 20, 20), np.float32)
    probs[0, 0, 2:6, 2:6] = 0.9  # query 0 spans two objects: two blobs
    probs[0, 0, 12:18, 12:18] = 0.8
    probs[0, 1, 8:11, 8:11] = 0.9  # query 1: one object
    probs[0, 2, 0:10, 0:10] = 0.9  # query 2: not confident, dropped
    scores = np.array([[0.7, 0.6, 0.1]], np.float32)
    out, out_scores = split_queries(probs, scores, score_threshold=0.3)
    assert out.shape == (1, 3, 20, 20)
    assert np.allclose(out_scores[0], [0.7, 0.7, 0.6])  # each piece keeps its query's score
    pieces = sorted(int((o > 0.5).sum()) for o in out[0])
    assert pieces == [9, 16, 36]
    # every piece lies inside its query's mask, and the pieces of query 0 are disjoint
    assert not np.logical_and(out[0, 0] > 0.5, out[0, 1] > 0.5).any()
    assert np.array_equal((out[0, 0] > 0.5) | (out[0, 1] > 0.5), probs[0, 0] > 0.5)
    with pytest.raises(ValueError, match="N, Q"):
        split_queries(probs[:, :2], scores)


def test_score_is_multi_view_consensus_and_one_view_detections_are_dropped():
    rng = np.random.default_rng(2)
    half = np.array([0.025, 0.025, 0.025])
    obj = [_box_skin(rng, (0.6, 0.0), half, s, 200) for s in (-1, 1, -1, 1)]
    ghost = _box_skin(rng, (0.5, 0.3), half, -1, 200)  # a false positive in view 2 only
    probs, scores, points, valid = _views([[obj[0]], [obj[1]], [obj[2], ghost], [obj[3]]])
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, InstanceConfig())
    assert len(inst) == 1 and inst[0].views == (0, 1, 2, 3)
    assert inst[0].score == pytest.approx(0.9)  # mean over the 4 views
    kept = build_instances(
        probs, scores, points, valid, TABLE_PLANE, InstanceConfig(min_relative_score=0.2)
    )
    assert len(kept) == 2 and kept[1].score == pytest.approx(0.9 / 4)


def _depth_scene(H=40, W=40, f=60.0):
    """A camera 1 m above a table (z = 0) looking straight down, pixel rays as (H, W, 3) unit
    directions: points at a given height are where the rays meet that plane."""
    u, v = np.meshgrid(np.arange(W) - W / 2 + 0.5, np.arange(H) - H / 2 + 0.5)
    return np.stack([u / f, v / f, np.ones_like(u)], -1)


def _points(heights_m, rays):
    """(H, W, 3) world points [m] (z up) of surfaces at ``heights_m`` (H, W) under the camera."""
    z = 1.0 - heights_m  # depth along the optical axis
    p = rays * z[..., None]
    return np.stack([p[..., 0], p[..., 1], heights_m], -1)


def test_split_by_depth_cuts_a_blob_that_spans_two_objects_at_different_heights():
    from perception.proposals import split_by_depth

    rays = _depth_scene()
    h = np.zeros((40, 40))
    h[8:30, 5:20] = 0.12  # a tall box ...
    h[8:30, 20:34] = 0.04  # ... that overlaps a low one in the image: one blob
    blob = h > 0
    pieces = split_by_depth(blob, _points(h, rays), np.ones_like(blob))
    assert len(pieces) == 2
    assert sum(p.sum() for p in pieces) == blob.sum()  # a partition of the blob
    tall = next(p for p in pieces if p[15, 10])
    assert (tall == (h == 0.12)).mean() > 0.99


def test_split_by_depth_keeps_one_continuous_surface_whole():
    from perception.proposals import split_by_depth

    rays = _depth_scene()
    yy, xx = np.mgrid[0:40, 0:40]
    r = np.hypot(yy - 20, xx - 20)
    h = np.where(r < 12, 0.08 - 0.004 * r, 0.0)  # a smooth dome, 8 cm down to 3 cm at its rim
    h[18:22, 32:35] = 0.05  # a handle, touching the rim
    blob = h > 0
    pieces = split_by_depth(blob, _points(h, rays), np.ones_like(blob))
    assert len(pieces) == 1 and (pieces[0] == blob).all()
    # the same blob without depth cannot be cut
    assert len(split_by_depth(blob, _points(h, rays), np.zeros_like(blob))) == 1


def test_split_by_depth_rejoins_a_hollow_whose_inside_meets_its_rim_on_one_side():
    from perception.proposals import split_by_depth

    rays = _depth_scene()
    yy, xx = np.mgrid[0:40, 0:40]
    r = np.hypot(yy - 20, xx - 20)
    inside = 0.08 - 0.06 * np.clip((xx - 10) / 20, 0, 1)  # level with the rim on the left
    h = np.where(r < 10, inside, np.where(r < 13, 0.08, 0.0))  # 6 cm below it on the right
    blob = h > 0
    pieces = split_by_depth(blob, _points(h, rays), np.ones_like(blob))
    assert len(pieces) == 1 and (pieces[0] == blob).all()


def _disk_below_camera():
    """A 5 cm tall disk (radius 5 px) on the table under the ``_depth_scene`` camera, in its
    camera frame (world = camera: depth along z, the disk's top at z = 0.95 m): (on_obj (H, W)
    bool, points (H, W, 3) [m], K (3, 3))."""
    yy, xx = np.mgrid[0:40, 0:40]
    on_obj = np.hypot(yy - 20, xx - 20) < 5
    p = _points(np.where(on_obj, 0.05, 0.0), _depth_scene())
    pts_cam = np.stack([p[..., 0], p[..., 1], 1.0 - p[..., 2]], -1)
    return on_obj, pts_cam, np.array([[60.0, 0, 20], [0, 60.0, 20], [0, 0, 1]])


def test_a_view_sees_an_object_only_in_frame_and_unoccluded():
    from perception.instances import sees

    on_obj, pts_cam, K = _disk_below_camera()
    cloud = pts_cam[on_obj]
    centre, ext = cloud.mean(0) + [0, 0, 0.02], np.array([0.16, 0.16, 0.05])
    T = np.eye(4)
    valid = np.ones((40, 40), bool)
    assert sees(cloud, centre, ext, K, T, pts_cam, valid)
    away = T.copy()
    away[0, 3] = 2.0  # the camera 2 m to the side: the object is out of frame
    assert not sees(cloud, centre, ext, K, away, pts_cam, valid)
    hidden = pts_cam.copy()
    hidden[on_obj, 2] = 0.4  # something 55 cm in front of it covers it
    assert not sees(cloud, centre, ext, K, T, hidden, valid)
    assert not sees(cloud, centre, ext, K, T, pts_cam, np.zeros_like(valid))  # no depth


def test_consensus_counts_only_the_views_that_could_see_the_object():
    from perception.instances import InstanceConfig, build_instances

    on_obj, pts_cam, K1 = _disk_below_camera()
    K = np.repeat(K1[None], 3, 0)
    T = np.repeat(np.eye(4)[None], 3, 0)
    T[2, 0, 3] = 2.0  # view 2 looks elsewhere (its points are shifted with it)
    points = np.stack([pts_cam, pts_cam, pts_cam + [2.0, 0, 0]])
    valid = np.ones((3, 40, 40), bool)
    probs = np.zeros((3, 1, 40, 40), np.float32)
    probs[0, 0][on_obj] = 0.95  # found in view 0 only; view 1 sees it, view 2 cannot
    scores = np.array([[0.9], [0.0], [0.0]])
    inst = build_instances(probs, scores, points, valid, None, InstanceConfig(), K, T)
    assert len(inst) == 1 and inst[0].seeing_views == (0, 1)
    assert inst[0].score == pytest.approx(0.9 / 2)
    blind = build_instances(probs, scores, points, valid, None, InstanceConfig())
    assert blind[0].score == pytest.approx(0.9 / 3)  # without cameras: all views vote


def test_split_queries_cuts_a_query_mask_at_a_depth_gap():
    from perception.proposals import split_queries

    rays = _depth_scene()
    h = np.zeros((40, 40))
    h[8:30, 5:20] = 0.12  # one query's mask spans a tall box and a low one that it overlaps
    h[8:30, 20:34] = 0.04
    probs = np.where(h > 0, 0.9, 0.0).astype(np.float32)[None, None]
    score = np.array([[0.8]], np.float32)
    points, valid = _points(h, rays)[None], np.ones((1, 40, 40), bool)
    out, scores = split_queries(probs, score, points=points, valid=valid)
    assert out.shape[1] == 2 and np.allclose(scores, 0.8)
    whole, _ = split_queries(probs, score)  # without depth: one connected blob
    assert whole.shape[1] == 1


@pytest.mark.parametrize("cover, same_m, expected", [(0.8, 0.0, 1), (1.0, 0.03, 1), (1.0, 0.0, 2)])
def test_a_partial_mask_inside_a_whole_one_is_no_second_instance(cover, same_m, expected):
    # a 16 cm box in two views: query 0 its whole skin, query 1 a third of it (a decoder's
    # partial mask, IoU 0.33 with the whole: under duplicate_iou); one mask per view and
    # object, so without the cover rule (or the centres' rule: the partial's centre is the
    # whole's) the partial becomes an instance of its own
    rng = np.random.default_rng(3)
    half = np.array([0.08, 0.03, 0.03])
    skins = [_box_skin(rng, (0.6, 0.0), half, s, 300) for s in (-1, 1)]
    probs, scores, points, valid = _views([[skins[0]], [skins[1]]])
    part = np.zeros_like(probs[:, :1])
    for v in range(2):
        idx = np.flatnonzero(probs[v, 0].ravel() > 0)[:200]  # the first third of the cloud
        part[v, 0].ravel()[idx] = 0.95
    probs = np.concatenate([probs, part], axis=1)
    scores = np.array([[0.9, 0.85], [0.9, 0.85]])
    cfg = InstanceConfig(duplicate_cover=cover, same_object_m=same_m, min_relative_score=0.0)
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, cfg)
    assert len(inst) == expected
    np.testing.assert_allclose(inst[0].center_m[:2], [0.6, 0.0], atol=0.01)


def test_one_views_mask_cut_in_two_is_still_one_object():
    rng = np.random.default_rng(7)
    half = np.array([0.03, 0.03, 0.045])  # a mug-sized box
    skins = [_box_skin(rng, (0.6, 0.0), half, s, 300) for s in (-1, 1, -1, 1)]
    x = skins[0][:, 1]  # view 0: cut along y by a thin thing standing in front of it
    left, right = skins[0][x < -0.006], skins[0][x > 0.006]
    probs, scores, points, valid = _views([[left, right], [skins[1]], [skins[2]], [skins[3]]])
    scores[0] = (0.95, 0.9)
    assert len(build_instances(probs.copy(), scores, points, valid, TABLE_PLANE)) == 2  # off
    united = InstanceConfig(same_object_m=0.03)
    inst = build_instances(probs, scores, points, valid, TABLE_PLANE, united)
    assert len(inst) == 1 and inst[0].views == (0, 1, 2, 3)
    np.testing.assert_allclose(inst[0].center_m, [0.6, 0.0, 0.045], atol=0.006)
    (q0,) = [q for v, q in inst[0].members if v == 0]
    assert (probs[0, q0] > 0.5).sum() == len(left) + len(right)  # both halves in its mask


def test_neighbours_a_few_centimetres_apart_stay_two():
    rng = np.random.default_rng(8)
    half = np.array([0.02, 0.02, 0.04])  # two shakers, 4 cm across, side by side
    a = [_box_skin(rng, (0.6, 0.0), half, s, 200) for s in (-1, 1)]
    b = [_box_skin(rng, (0.6, 0.041), half, s, 200) for s in (-1, 1)]
    probs, scores, points, valid = _views([[a[0], b[0]], [a[1], b[1]]])
    at_3cm = InstanceConfig(same_object_m=0.03)
    inst = build_instances(probs.copy(), scores, points, valid, TABLE_PLANE, at_3cm)
    assert len(inst) == 2
    wide = InstanceConfig(same_object_m=0.05)  # wider than the shakers' spacing: one blob
    assert len(build_instances(probs, scores, points, valid, TABLE_PLANE, wide)) == 1
