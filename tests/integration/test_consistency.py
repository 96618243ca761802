"""Multi-view consistency of an instance's member masks (perception.consistency)."""

import numpy as np
import pytest

from perception.consistency import consistent_masks
from perception.instances import InstanceConfig, build_instances

H = W = 40
K = np.array([[60.0, 0, W / 2], [0, 60.0, H / 2], [0, 0, 1]])


def _wall(z_m=1.0):
    """(H, W, 3) points of a wall z_m in front of an identity camera [m]."""
    v, u = np.mgrid[0:H, 0:W].astype(float)
    return np.stack([(u - K[0, 2]) * z_m / K[0, 0], (v - K[1, 2]) * z_m / K[1, 1],
                     np.full((H, W), z_m)], -1)  # fmt: skip


def _box(r0, r1, c0, c1):
    m = np.zeros((H, W), bool)
    m[r0:r1, c0:c1] = True
    return m


def _views(n, walls=None):
    pts = np.stack([_wall() if walls is None else walls[i] for i in range(n)])
    return pts, np.ones((n, H, W), bool), np.stack([K] * n), np.stack([np.eye(4)] * n)


def test_a_mask_bleeding_past_what_another_view_sees_is_cut_back():
    pts, valid, Ks, Ts = _views(2)
    bleed, clean = _box(10, 20, 10, 30), _box(10, 20, 10, 20)
    a, b = consistent_masks([bleed, clean], [0, 1], pts, valid, Ks, Ts)
    # the other view's one-pixel dilation (cols up to 20) still agrees; the rest goes
    assert np.array_equal(a, _box(10, 20, 10, 21)) and np.array_equal(b, clean)


def test_a_view_that_cannot_see_the_points_casts_no_vote():
    walls = [_wall(), _wall()]
    walls[1][:, 21:] = _wall(0.5)[:, 21:]  # something in front hides that part from view 1
    pts, valid, Ks, Ts = _views(2, walls)
    a, _ = consistent_masks(
        [_box(10, 20, 10, 30), _box(10, 20, 10, 20)], [0, 1], pts, valid, Ks, Ts
    )
    assert np.array_equal(a, _box(10, 20, 10, 30))
    valid[1][:, 21:] = False  # a view without depth there is no witness either
    pts[1] = _wall()
    a, _ = consistent_masks(
        [_box(10, 20, 10, 30), _box(10, 20, 10, 20)], [0, 1], pts, valid, Ks, Ts
    )
    assert np.array_equal(a, _box(10, 20, 10, 30))


@pytest.mark.parametrize("agree,kept", [(1, False), (2, True)])
def test_pixels_go_only_when_more_views_contradict_than_confirm(agree, kept):
    pts, valid, Ks, Ts = _views(4)
    wide, narrow = _box(10, 20, 10, 30), _box(10, 20, 10, 20)
    masks = [wide] + [wide] * agree + [narrow] * (3 - agree)
    out = consistent_masks(masks, [0, 1, 2, 3], pts, valid, Ks, Ts)
    assert bool(out[0][15, 25]) is kept


def test_one_mask_is_left_alone_and_views_must_match():
    pts, valid, Ks, Ts = _views(2)
    m = _box(5, 9, 5, 9)
    assert consistent_masks([m], [0], pts, valid, Ks, Ts)[0] is m
    with pytest.raises(ValueError, match="distinct view"):
        consistent_masks([m, m], [0, 0], pts, valid, Ks, Ts)


def test_build_instances_fuses_the_cut_masks():
    pts, valid, Ks, Ts = _views(2)
    probs = np.stack([_box(10, 20, 10, 30), _box(10, 20, 10, 20)])[:, None].astype(np.float32)
    scores = np.ones((2, 1))

    def one(cfg):
        (inst,) = build_instances(probs.copy(), scores, pts, valid, None, cfg, Ks, Ts)
        return inst

    loose, cut = one(InstanceConfig(consistency_tol_m=0.0)), one(InstanceConfig())
    assert loose.n_pixels == 200 + 100 and cut.n_pixels == 110 + 100
    assert cut.extent_m[0] < 0.7 * loose.extent_m[0]  # the bleed no longer widens it
    # the members' probabilities are cut where their masks were (the result's masks)
    p = probs.copy()
    build_instances(p, scores, pts, valid, None, InstanceConfig(), Ks, Ts)
    assert p[0, 0, 15, 25] == 0.0 and p[0, 0, 15, 15] == 1.0
