"""Views turned upright for the backbone, outputs turned back (perception.upright)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
import torch

from perception.upright import (
    Layout,
    _turned,
    crop_grid,
    plan_layout,
    turn_back,
    turn_back_maps,
    turn_images,
    upright_turns,
)

UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class _Out:
    """The spatial fields of a BackboneOutput."""

    memory: torch.Tensor
    pixel_embed: torch.Tensor
    mask_logits: torch.Tensor | None
    grid_hw: tuple[int, int] = (0, 0)
    image_hw: tuple[int, int] = (0, 0)


def _look(eye, target, roll_deg: float = 0.0) -> np.ndarray:
    """T_world_cam (OpenCV axes) at eye looking at target, rolled about the optical axis."""
    z = np.asarray(target, float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, UP)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    a = np.deg2rad(roll_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1) @ Rz
    T[:3, 3] = eye
    return T


def _pixel(T, K, p):
    q = T[:3, :3].T @ (np.asarray(p, float) - T[:3, 3])
    return np.array([K[0, 0] * q[0] / q[2] + K[0, 2], K[1, 1] * q[1] / q[2] + K[1, 2]])


def _rot90_pixel(uv, k, hw):
    """Where pixel (u = col, v = row) of an (H, W) image lands after np.rot90(image, k)."""
    u, v = uv
    H, W = hw
    for _ in range(k % 4):
        u, v, H, W = v, W - 1 - u, W, H
    return np.array([u, v])


@pytest.mark.parametrize("roll", [0.0, 90.0, 180.0, 270.0])
def test_a_rolled_camera_is_turned_so_that_higher_points_are_higher_in_the_image(roll):
    K = np.array([[100.0, 0, 63.5], [0, 100.0, 63.5], [0, 0, 1]])
    T = _look(np.array([0.3, 0.1, 0.6]), [0.7, 0.0, 0.0], roll)
    (k,) = upright_turns(T[None], UP)
    low, high = [0.7, 0.0, 0.0], [0.7, 0.0, 0.2]
    a = _rot90_pixel(_pixel(T, K, low), k, (128, 128))
    b = _rot90_pixel(_pixel(T, K, high), k, (128, 128))
    assert b[1] < a[1] - 10 and abs(b[0] - a[0]) < 0.3 * abs(b[1] - a[1])
    assert k == {0.0: 0, 90.0: 3, 180.0: 2, 270.0: 1}[roll]  # a quarter turn undoes a roll


def test_straight_down_views_and_the_supports_side():
    down = _look(np.array([0.6, 0.0, 0.7]), [0.6001, 0.0, 0.0], 90.0)
    side = _look(np.array([0.3, 0.1, 0.6]), [0.7, 0.0, 0.0], 90.0)
    assert upright_turns(down[None], UP) == (0,)  # no down in its image
    assert upright_turns(side[None], UP) == (3,)
    assert upright_turns(side[None], -UP) == (1,)  # the support's side decides


def test_non_square_views_are_padded_to_a_square_for_a_quarter_turn():
    assert plan_layout((0, 2), (96, 128)) == Layout((0, 2), (96, 128))  # half turns fit
    lay = plan_layout((0, 1), (96, 128))
    assert lay.pad == (16, 16, 0, 0) and lay.padded_hw == (128, 128)
    assert crop_grid((16, 16), lay) == (12, 16) and crop_grid((64, 64), lay) == (48, 64)
    odd = plan_layout((1, 3), (90, 128))  # 38 px do not pad in 16 px steps: half turns
    assert odd.turns == (2, 0) and odd.pad == (0, 0, 0, 0)
    rgb = np.random.default_rng(1).integers(0, 255, (2, 96, 128, 3), dtype=np.uint8)
    seen = turn_images(rgb, lay)
    assert seen.shape == (2, 128, 128, 3) and (seen[0, :16] == 127).all()
    assert np.array_equal(seen[1], np.rot90(np.pad(rgb[1], ((16, 16), (0, 0), (0, 0)),
                                                   constant_values=127), 1))  # fmt: skip
    x = torch.from_numpy(seen.astype(np.float32))
    back = turn_back(_Out(x.reshape(2, -1, 3), x.permute(0, 3, 1, 2), x[..., 0]), lay, (128, 128))
    want = torch.from_numpy(rgb.astype(np.float32))
    assert torch.equal(back.pixel_embed, want.permute(0, 3, 1, 2))
    assert torch.equal(back.memory, want.reshape(2, -1, 3)) and back.grid_hw == (96, 128)
    assert back.image_hw == (96, 128) and torch.equal(back.mask_logits, want[..., 0])


def test_turned_directions_follow_np_rot90():
    img = np.zeros((5, 5))
    img[2, 3] = 1.0  # one pixel right of the centre: direction (+1, 0)
    for k in range(4):
        r, c = np.argwhere(np.rot90(img, k))[0]
        assert np.allclose(_turned(np.array([1.0, 0.0]), k), [c - 2, r - 2])


def test_turn_back_restores_each_views_pixels():
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (3, 8, 8, 3), dtype=np.uint8)
    turns = (0, 1, 3)
    lay = Layout(turns, (8, 8))
    seen = turn_images(rgb, lay)
    assert np.array_equal(seen[1], np.rot90(rgb[1], 1)) and np.array_equal(seen[0], rgb[0])
    x = torch.from_numpy(seen.astype(np.float32))  # a "backbone" whose outputs are its input
    out = _Out(x.reshape(3, 64, 3), x.permute(0, 3, 1, 2), x[..., 0])
    back = turn_back(out, lay, grid_hw=(8, 8))
    want = torch.from_numpy(rgb.astype(np.float32))
    assert torch.equal(back.memory, want.reshape(3, 64, 3))
    assert torch.equal(back.pixel_embed, want.permute(0, 3, 1, 2))
    assert torch.equal(back.mask_logits, want[..., 0])
    assert turn_back(out, Layout((0, 0, 0), (8, 8)), (8, 8)) is out


def test_turn_back_maps_turns_a_mask_alone_as_turn_back_does():
    rng = np.random.default_rng(1)
    lay = Layout((1, 0, 2), (6, 10), pad=(2, 2, 0, 0))  # 6 x 10 views padded to 10 x 10
    x = torch.from_numpy(rng.normal(size=(3, 10, 10)).astype(np.float32))
    out = _Out(torch.zeros(3, 100, 1), torch.zeros(3, 1, 10, 10), x)
    want = turn_back(out, lay, grid_hw=(10, 10)).mask_logits
    got = turn_back_maps(x, lay)
    assert got.shape == (3, 6, 10) and torch.equal(got, want)
    assert turn_back_maps(x, Layout((0, 0, 0), (10, 10))) is x
