"""A camera mounted on its side or upside down finds what an upright one finds: the Localizer
turns each view upright for the backbone and turns its outputs back (perception.upright)."""

from __future__ import annotations

import numpy as np
import pytest

from perception.capture import Capture, View
from perception.localizer import Localizer, LocalizerConfig
from sim.episodes.rig import capture_fixed
from sim.scene_yaml import load_scene
from sim.world import World


def _turned_view(v: View, k: int) -> View:
    """The same camera rolled about its optical axis so that its image is np.rot90(image, k)
    (counter-clockwise quarter turns): pixels, depth, intrinsics and pose, all consistent."""
    H, W = v.hw
    K, T = np.asarray(v.K, float), np.asarray(v.T_world_cam, float)
    for _ in range(k % 4):
        # a counter-clockwise turn: new x (right) = old y (down), new y = -old x; (H, W) swap
        K = np.array([[K[1, 1], 0, K[1, 2]], [0, K[0, 0], W - 1 - K[0, 2]], [0, 0, 1]])
        R = T[:3, :3]
        T = T.copy()
        T[:3, :3] = np.stack([R[:, 1], -R[:, 0], R[:, 2]], axis=1)
        H, W = W, H
    depth = None if v.depth_m is None else np.ascontiguousarray(np.rot90(v.depth_m, k))
    return View(v.name, np.ascontiguousarray(np.rot90(v.rgb, k)), depth, K, T)


@pytest.fixture(scope="module")
def capture():
    with World(load_scene(None), seed=0) as world:
        sc = capture_fixed(world)
        states = {s.name: s for s in world.object_states()}
    return sc.capture, states


def _uv(view: View, p: np.ndarray) -> np.ndarray:
    q = view.T_world_cam[:3, :3].T @ (p - view.T_world_cam[:3, 3])
    return np.array(
        [view.K[0, 0] * q[0] / q[2] + view.K[0, 2], view.K[1, 1] * q[1] / q[2] + view.K[1, 2]]
    )


def test_the_turned_view_is_the_same_camera(capture):
    cap, states = capture
    v = cap.views[0]
    p = states["bowl_0"].center_world
    u, r = _uv(v, p)
    assert np.allclose(_uv(_turned_view(v, 1), p), (r, v.hw[1] - 1 - u), atol=1e-6)  # np.rot90


@pytest.mark.parametrize("phrase", ["the bowl", "the red mug", "the box"])
def test_views_on_their_side_find_the_same_object(capture, phrase):
    cap, _ = capture
    turns = (1, 2, 3, 1)
    rolled = Capture(tuple(_turned_view(v, k) for v, k in zip(cap.views, turns, strict=True)),
                     cap.frame, dict(cap.meta))  # fmt: skip
    loc = Localizer.from_config(LocalizerConfig())
    a = loc.locate(cap, phrase)
    b = loc.locate(rolled, phrase)
    assert a.status == b.status == "found"
    assert np.linalg.norm(np.asarray(a.centroid_m) - np.asarray(b.centroid_m)) < 0.002
    assert loc.set_capture(rolled).turns == tuple((4 - k) % 4 for k in turns)
    assert sum(bool(m.any()) for m in a.masks) >= 2
    for m, r, k in zip(a.masks, b.masks, turns, strict=True):  # masks in each view's pixels
        want = np.rot90(m, k)  # (a view that sees nothing of it upright sees nothing turned)
        assert (want & r).sum() >= 0.9 * (want | r).sum()


def _crop_rows(v: View, r0: int, r1: int) -> View:
    """The view's rows r0:r1 (a 4:3 camera out of a square one)."""
    K = np.asarray(v.K, float).copy()
    K[1, 2] -= r0
    depth = None if v.depth_m is None else np.ascontiguousarray(v.depth_m[r0:r1])
    return View(v.name, np.ascontiguousarray(v.rgb[r0:r1]), depth, K, v.T_world_cam)


def test_rolled_four_by_three_views_are_padded_and_turned(capture):
    """Landscape views of cameras rolled by a quarter turn: padded to a square, turned, and
    the answers cropped back; the rolled cameras find what upright 4:3 cameras find."""
    cap, _ = capture
    up = Capture(tuple(_crop_rows(v, 16, 112) for v in cap.views), cap.frame, dict(cap.meta))
    turns = (1, 3, 1, 3)
    views = [_crop_rows(_turned_view(v, k), 16, 112) for v, k in zip(cap.views, turns, strict=True)]
    rolled = Capture(tuple(views), cap.frame, dict(cap.meta))
    loc = Localizer.from_config(LocalizerConfig())
    for phrase in ("the bowl", "the red mug"):
        a, b = loc.locate(up, phrase), loc.locate(rolled, phrase)
        assert a.status == b.status == "found", (phrase, a.message, b.message)
        assert np.linalg.norm(np.asarray(a.centroid_m) - np.asarray(b.centroid_m)) < 0.005
        assert b.masks.shape == (4, 96, 128)
    state = loc.set_capture(rolled)
    assert state.turns == (3, 1, 3, 1) and state.layout.pad == (16, 16, 0, 0)
