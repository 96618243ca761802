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
square only get half turns (a quarter turn would change their size).
"""

from __future__ import annotations

import dataclasses

import numpy as np

MIN_TILT = 0.25  # the down direction's share in the image plane below which a view is left


def upright_turns(T_world_cam: np.ndarray, up: np.ndarray, hw: tuple[int, int]) -> tuple[int, ...]:
    """Per view the quarter turns k in {0, 1, 2, 3} (np.rot90) that bring the image of the
    direction -up (3,) in T_world_cam's (N, 4, 4) frame closest to the image's +y (down).
    hw: the views' (H, W) [px]; not square: k in {0, 2} only."""
    up = np.asarray(up, float) / np.linalg.norm(up)
    allowed = (0, 1, 2, 3) if hw[0] == hw[1] else (0, 2)
    out = []
    for T in np.asarray(T_world_cam, float):
        d = T[:3, :3].T @ -up  # down, in the camera frame (x right, y down, z forward)
        if np.hypot(d[0], d[1]) < MIN_TILT:
            out.append(0)
            continue
        best = max(allowed, key=lambda k: _turned(d[:2], k)[1])
        out.append(int(best))
    return tuple(out)


def _turned(v: np.ndarray, k: int) -> np.ndarray:
    """An image-plane direction (x right, y down) after np.rot90(image, k)."""
    x, y = float(v[0]), float(v[1])
    for _ in range(k % 4):
        x, y = y, -x  # a counter-clockwise quarter turn of the displayed image
    return np.array([x, y])


def turn_images(rgb: np.ndarray, turns: tuple[int, ...]) -> np.ndarray:
    """rgb (N, H, W, C) with view i turned by turns[i] quarter turns (np.rot90)."""
    if not any(turns):
        return rgb
    return np.stack([np.rot90(im, k, axes=(0, 1)) for im, k in zip(rgb, turns, strict=True)])


def turn_back(out, turns: tuple[int, ...], grid_hw: tuple[int, int]):
    """A BackboneOutput of turned views with its spatial tensors (memory tokens on the
    grid_hw grid, pixel embeddings, mask logits) turned back to the views' own pixels."""
    import torch

    if not any(turns):
        return out

    def back(x: torch.Tensor, channels_last: bool) -> torch.Tensor:  # x: (N, ..., h, w)
        dims = (-3, -2) if channels_last else (-2, -1)
        return torch.stack([torch.rot90(x[i], -k, dims) for i, k in enumerate(turns)])

    h, w = grid_hw
    mem = out.memory
    mem = back(mem.reshape(mem.shape[0], h, w, -1), True).reshape(mem.shape)
    mask = None if out.mask_logits is None else back(out.mask_logits, False)
    return dataclasses.replace(
        out, memory=mem, pixel_embed=back(out.pixel_embed, False), mask_logits=mask
    )
