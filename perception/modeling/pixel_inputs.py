"""The decoder's pixel inputs: the contract between a backbone's pixel embeddings and a GASA
decoder's mask head, shared by training (the feature cache) and inference (the Localizer).

A decoder is built for one of three pixel inputs, told apart by its ``pix_dim`` against the
backbone's ``d_pix`` (``pixel_input_mode``): 0 the embeddings alone; 1 plus the positional
channels below; 2 plus the backbone's own mask logit (a text-conditioned mask prior the
queries can refine) and the positional channels. Points are sampled at the centres of the
embedding cells (stride s, offset s // 2), as the training cache does.

Positional channels, and why: the mask head scores pixels by <MLP(query), pixel embedding>. The
sim backbone's pixel embeddings come from a conv net and encode appearance, so two identical red
mugs get the same embedding and no query could segment one without the other. Appending a
low-frequency encoding of each pixel's 3D point lets a query's mask concentrate around its own
instance (its anchor), which is what the Localizer's object-aware selection needs.

Encoding: p' = p - mean of the sample's valid points (all its views; invariant to where the frame
origin is), then NeRF-style Fourier features with ``bands`` octaves starting at ``base_freq``
(periods 2 m .. 25 cm at the defaults), zero where there is no depth. Channel count
``pixel_channels(bands) = 3 + 6 * bands``; the decoder's ``pix_dim`` = backbone d_pix + that.
"""

from __future__ import annotations

import math

import torch

PIXEL_POS_BANDS = 4
BASE_FREQ = math.pi  # rad/m: period 2 m for the lowest band


def pixel_channels(bands: int = PIXEL_POS_BANDS) -> int:
    return 3 + 6 * bands


def pixel_position_features(
    points_m: torch.Tensor, valid: torch.Tensor, bands: int = PIXEL_POS_BANDS
) -> torch.Tensor:
    """points_m (N, h, w, 3) [m] at pixel-embedding resolution, valid (N, h, w) bool ->
    (N, 3 + 6 * bands, h, w) float32."""
    if points_m.ndim != 4 or points_m.shape[-1] != 3 or valid.shape != points_m.shape[:3]:
        raise ValueError(
            f"points_m must be (N, h, w, 3) with valid (N, h, w); got {tuple(points_m.shape)}, "
            f"{tuple(valid.shape)}"
        )
    p = points_m.float()
    v = valid.unsqueeze(-1).float()
    mean = (p * v).sum((0, 1, 2)) / v.sum().clamp_min(1.0)
    c = (p - mean) * v
    freqs = BASE_FREQ * 2.0 ** torch.arange(bands, dtype=torch.float32)
    x = c.unsqueeze(-1) * freqs  # (N, h, w, 3, bands)
    enc = torch.cat([c, x.sin().flatten(-2), x.cos().flatten(-2)], dim=-1) * v
    return enc.permute(0, 3, 1, 2).contiguous()


def pixel_input_mode(pix_dim: int, d_pix: int) -> int:
    """Which pixel inputs (0, 1, 2: see the module docstring) a decoder with ``pix_dim`` takes
    from a backbone with ``d_pix`` pixel channels; ValueError when it fits none."""
    modes = {0: 0, pixel_channels(): 1, pixel_channels() + 1: 2}
    extra = pix_dim - d_pix
    if extra not in modes:
        raise ValueError(
            f"decoder pix_dim {pix_dim} must be the backbone's d_pix {d_pix} + 0, "
            f"{pixel_channels()} (positional) or {pixel_channels() + 1} (mask prior + "
            "positional) channels"
        )
    return modes[extra]


def pixel_inputs(pix: torch.Tensor, points_m, valid, mode: int, mask_logits=None):
    """The decoder's pixel embeddings (N, pix_dim, h, w) from the backbone's (N, Dp, h, w):
    mode 0: unchanged; 1: + the positional channels (points_m (N, h, w, 3), valid (N, h, w), at
    the embeddings' resolution); 2: + the mask logit (mask_logits (N, h, w)) + them."""
    if not mode:
        return pix
    feats = pixel_position_features(torch.as_tensor(points_m), torch.as_tensor(valid))
    if mode == 2:
        return torch.cat([pix, mask_logits[:, None].to(pix.dtype), feats], dim=1)
    return torch.cat([pix, feats], dim=1)


def cell_centres(points_m: torch.Tensor, valid: torch.Tensor, hw: tuple[int, int]):
    """Full-resolution points_m (N, H, W, 3) [m] (NaN or 0 where invalid) and valid (N, H, W)
    sampled at the centres of an (h, w) embedding grid: ((N, h, w, 3) float32, (N, h, w))."""
    pts = torch.nan_to_num(torch.as_tensor(points_m))
    ok = torch.as_tensor(valid)
    s = pts.shape[1] // hw[0]
    pts, ok = pts[:, s // 2 :: s, s // 2 :: s].float(), ok[:, s // 2 :: s, s // 2 :: s]
    if tuple(pts.shape[1:3]) != tuple(hw):
        raise ValueError(f"pixel points {tuple(pts.shape)} do not tile embeddings of {hw}")
    return pts, ok
