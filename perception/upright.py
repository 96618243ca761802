"""Views turned upright for the backbone, and its outputs turned back (numpy / torch).

A backbone learns objects the right way up: the training views, like the fixed rig's, have
the table's far side at the top of the image. A camera on a wrist is rolled about its optical
axis wherever the arm's shortest move leaves it (the sim's scan picks among rolls of 0, 90,
180 and 270 deg), so a view can come upside down or on its side, and the sim backbone then
misses or misreads objects it finds in the upright view. Each view is therefore turned by a
multiple of 90 deg (exact: no resampling) so that the support plane's downward direction
points down the image, encoded, conditioned, and every spatial output turned back to the
view's own pixels, so geometry, masks and token positions never see the turn.

Turns follow ``np.rot90`` (k counter-clockwise quarter turns of the displayed image). A view
looking straight down has no down in its image: it is left as it is. Views that are not
square and need a quarter turn (a D435 on a wrist: 4:3) are padded to a square first, every
view of the capture alike (one batch), with grey borders of whole multiples of PAD_STEP_PX
pixels, so that every output grid crops back exactly.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

MIN_TILT = 0.25  # the down direction's share in the image plane below which a view is left
PAD_STEP_PX = 16  # pads are whole multiples of this (the backbone grids' strides divide it)
PAD_GREY = 127


def upright_turns(T_world_cam: np.ndarray, up: np.ndarray) -> tuple[int, ...]:
    """Per view the quarter turns k in {0, 1, 2, 3} (np.rot90) that bring the image of the
    direction -up (3,) in T_world_cam's (N, 4, 4) frame closest to the image's +y (down)."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    out = []
    for T in np.asarray(T_world_cam, float):
        d = T[:3, :3].T @ -up  # down, in the camera frame (x right, y down, z forward)
        if np.hypot(d[0], d[1]) < MIN_TILT:
            out.append(0)
            continue
        out.append(int(max(range(4), key=lambda k: _turned(d[:2], k)[1])))
    return tuple(out)


@dataclass(frozen=True)
class Layout:
    """How a capture's views were turned: turns (N,) quarter turns, hw the views' own (H, W),
    pad (top, bottom, left, right) [px] around every view before turning (zeros: none)."""

    turns: tuple[int, ...]
    hw: tuple[int, int]
    pad: tuple[int, int, int, int] = (0, 0, 0, 0)

    @property
    def padded_hw(self) -> tuple[int, int]:
        t, b, l, r = self.pad
        return self.hw[0] + t + b, self.hw[1] + l + r


def plan_layout(turns: tuple[int, ...], hw: tuple[int, int]) -> Layout:
    """The Layout for turning views of size hw: square views turn as they are; other views
    are padded to a square when any needs a quarter turn (to the half turn nearest otherwise,
    where the sizes cannot pad to a square in PAD_STEP_PX steps)."""
    H, W = hw
    if H == W or not any(k % 2 for k in turns):
        return Layout(tuple(turns), hw)
    gap = abs(H - W)
    if gap % PAD_STEP_PX:
        half = tuple(k if k % 2 == 0 else (k + 1) % 4 for k in turns)  # nearest even (down-ish)
        return Layout(half, hw)
    lo = PAD_STEP_PX * ((gap // PAD_STEP_PX) // 2)
    pad = (lo, gap - lo, 0, 0) if H < W else (0, 0, lo, gap - lo)
    return Layout(tuple(turns), hw, pad)


def _turned(v: np.ndarray, k: int) -> np.ndarray:
    """An image-plane direction (x right, y down) after np.rot90(image, k)."""
    x, y = float(v[0]), float(v[1])
    for _ in range(k % 4):
        x, y = y, -x  # a counter-clockwise quarter turn of the displayed image
    return np.array([x, y])


def turn_images(rgb: np.ndarray, layout: Layout) -> np.ndarray:
    """rgb (N, H, W, C): each view padded by layout.pad (grey) and turned by its quarter turns
    (np.rot90)."""
    if not any(layout.turns) and not any(layout.pad):
        return rgb
    t, b, l, r = layout.pad
    if any(layout.pad):
        rgb = np.pad(rgb, ((0, 0), (t, b), (l, r), (0, 0)), constant_values=PAD_GREY)
    return np.stack([np.rot90(im, k, axes=(0, 1)) for im, k in zip(rgb, layout.turns, strict=True)])


def _crop(x, layout: Layout, full: tuple[int, int]):
    """x (..., h, w), a map of a padded view of size ``full`` (H', W'): its part that covers
    the view itself."""
    t, b, l, r = layout.pad
    H, W = full
    h, w = x.shape[-2:]
    r0, r1 = t * h // H, (H - b) * h // H
    c0, c1 = l * w // W, (W - r) * w // W
    return x[..., r0:r1, c0:c1]


def crop_grid(grid_hw: tuple[int, int], layout: Layout) -> tuple[int, int]:
    """The grid (h, w) of the views themselves within a padded views' grid."""
    probe = np.zeros(grid_hw)
    return tuple(_crop(probe, layout, layout.padded_hw).shape)  # type: ignore[return-value]


def turn_back(out, layout: Layout, grid_hw: tuple[int, int]):
    """A BackboneOutput of turned (and padded) views with its spatial tensors (memory tokens
    on the grid_hw grid, pixel embeddings, mask logits) turned back to, and cropped to, the
    views' own pixels; its grid_hw and image_hw are then the views' own."""
    if not any(layout.turns) and not any(layout.pad):
        return out
    n = out.memory.shape[0]
    mem = out.memory.reshape(n, grid_hw[0], grid_hw[1], -1).permute(0, 3, 1, 2)
    mem = turn_back_maps(mem, layout)
    own_grid = tuple(mem.shape[-2:])
    mem = mem.permute(0, 2, 3, 1).reshape(n, own_grid[0] * own_grid[1], -1)
    mask = None if out.mask_logits is None else turn_back_maps(out.mask_logits, layout)
    return dataclasses.replace(
        out, memory=mem, pixel_embed=turn_back_maps(out.pixel_embed, layout), mask_logits=mask,
        grid_hw=own_grid, image_hw=layout.hw,
    )  # fmt: skip


def turn_back_maps(x, layout: Layout):
    """x (N, ..., h, w), maps of the turned (and padded) views -> turned back to, and cropped
    to, the views' own pixels."""
    import torch

    if not any(layout.turns) and not any(layout.pad):
        return x
    turned = torch.stack([torch.rot90(x[i], -k, (-2, -1)) for i, k in enumerate(layout.turns)])
    return _crop(turned, layout, layout.padded_hw)
