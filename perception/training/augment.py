"""Image augmentations for backbone training that stand in for what the sim's rig views lack.

- ``zoom``: a closer camera. A window 1/z of the view's side around the first target's centre
  is resized back to the full side (image bilinear, labels nearest), so objects appear up to z
  times larger, as a wrist camera sees them from 0.3 m instead of the rig's 0.6-1 m.
- ``sensor_jitter``: what a real colour sensor adds to a rendered image (per-channel white
  balance gain, exposure, read and shot noise, and sometimes defocus or motion blur), on a
  batch (B, 3, H, W) in [0, 1].
Pure functions of their inputs and the generator given.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn.functional as F


def zoom(img: np.ndarray, lab: np.ndarray, tgt: np.ndarray, z: float, rng: np.random.Generator):
    """img (H, W, 3) uint8, lab (H, W) instance ids, tgt (k, H, W) float32; z >= 1 -> the same
    arrays for a camera z times closer (a centred window when the first target is empty)."""
    if z <= 1.0:
        return img, lab, tgt
    H, W = lab.shape
    h, w = max(8, round(H / z)), max(8, round(W / z))
    ys, xs = np.nonzero(tgt[0]) if len(tgt) else ((), ())
    cy = int(np.mean(ys)) if len(ys) else H // 2
    cx = int(np.mean(xs)) if len(xs) else W // 2
    # the window holds the target's centre somewhere inside its middle half
    y0 = int(np.clip(cy - h // 2 + rng.integers(-(h // 4), h // 4 + 1), 0, H - h))
    x0 = int(np.clip(cx - w // 2 + rng.integers(-(w // 4), w // 4 + 1), 0, W - w))
    win = (slice(y0, y0 + h), slice(x0, x0 + w))
    out_img = cv2.resize(img[win], (W, H), interpolation=cv2.INTER_LINEAR)
    out_lab = cv2.resize(lab[win], (W, H), interpolation=cv2.INTER_NEAREST)
    out_tgt = np.stack(
        [cv2.resize(t[win], (W, H), interpolation=cv2.INTER_NEAREST) for t in tgt]
    ).astype(np.float32)
    return out_img, out_lab, out_tgt


_BLUR = torch.tensor([1.0, 2.0, 1.0])


def sensor_jitter(x: torch.Tensor, rng: np.random.Generator, p_blur: float = 0.2) -> torch.Tensor:
    """x (B, 3, H, W) in [0, 1] -> a sensor's version of it, each image drawn independently:
    white balance gain 0.85-1.15 per channel, exposure 0.8-1.2, additive read noise (sd up to
    0.02) and signal-dependent shot noise (sd up to 0.03 at full scale), a 3 x 3 binomial blur
    with probability p_blur."""
    B = x.shape[0]
    gain = rng.uniform(0.85, 1.15, (B, 3, 1, 1)) * rng.uniform(0.8, 1.2, (B, 1, 1, 1))
    x = x * torch.from_numpy(gain).float()
    blur = rng.random(B) < p_blur
    if blur.any():
        k = (_BLUR[:, None] * _BLUR[None, :]) / 16.0
        k = k.expand(3, 1, 3, 3).to(x.dtype)
        idx = torch.from_numpy(np.flatnonzero(blur))
        x[idx] = F.conv2d(F.pad(x[idx], (1, 1, 1, 1), mode="replicate"), k, groups=3)
    g = torch.Generator().manual_seed(int(rng.integers(2**31)))
    read = torch.from_numpy(rng.uniform(0.0, 0.02, (B, 1, 1, 1))).float()
    shot = torch.from_numpy(rng.uniform(0.0, 0.03, (B, 1, 1, 1))).float()
    noise = torch.randn(x.shape, generator=g) * (read + shot * x.clamp(0, 1).sqrt())
    return (x + noise).clamp_(0.0, 1.0)
