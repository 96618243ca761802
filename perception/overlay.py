"""Pictures of a LocateResult on its capture (for the operator and the docs)."""

from __future__ import annotations

import cv2
import numpy as np


def overlay_image(capture, result) -> np.ndarray:
    """(H, N*W, 3) uint8: every view with the chosen mask tinted green and its view boxed."""
    tiles = []
    for i, v in enumerate(capture.views):
        img = v.rgb.astype(np.float32)
        m = result.masks[i]
        img[m] = 0.45 * img[m] + 0.55 * np.array([0, 255, 0])
        tile = np.ascontiguousarray(img.clip(0, 255).astype(np.uint8))
        if result.chosen_view == i:
            cv2.rectangle(tile, (0, 0), (tile.shape[1] - 1, tile.shape[0] - 1), (255, 255, 0), 2)
        tiles.append(tile)
    return np.concatenate(tiles, axis=1)
