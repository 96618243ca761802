"""Everything text-independent of one capture, computed once (the Localizer caches it by
content): scene geometry without free-space points, the support plane, the upright layout the
views are encoded at, the backbone's image features and, for a decoder, its token positions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from perception.backbones.base import ImageFeatures
from perception.capture import Capture, CaptureError
from perception.centroid import Plane, fit_support_plane
from perception.geometry.base import SceneGeometry
from perception.geometry.free_space import FREE_SPACE_TOL_M, without_free_space
from perception.keep_out import KEEP_OUT_MARGIN_M, without_keep_out
from perception.modeling.world_pe import token_positions
from perception.upright import Layout, crop_grid, plan_layout, turn_images, upright_turns

if TYPE_CHECKING:
    import torch

PLANE_SAMPLES = 6000  # points the support-plane RANSAC scores (a 128 px rig has ~60 000)


@dataclass
class CaptureState:
    """Everything text-independent of one capture (cached by content)."""

    key: str
    geometry: SceneGeometry
    image_feats: ImageFeatures
    plane: Plane | None
    points_m: np.ndarray  # (N, H, W, 3) geometry points with NaN as 0 [m]
    positions: torch.Tensor | None = None  # (1, N, L, 3) [m] token positions
    position_valid: torch.Tensor | None = None  # (1, N, L) bool
    position_encoding: torch.Tensor | None = None
    pixel_points: torch.Tensor | None = None  # (N, H, W, 3) [m], full resolution
    pixel_valid: torch.Tensor | None = None  # (N, H, W) bool
    timings_s: dict = field(default_factory=dict)
    class_maps: dict | None = None  # trained class word -> (N, H, W) its probability
    layout: Layout | None = None  # how the views were turned for the backbone (upright)
    rgb: np.ndarray | None = None  # (N, H, W, 3) uint8, the views as captured (not turned)
    objects: tuple | None = None  # perception.recognition: (object Proposal, its Readings)

    @property
    def turns(self) -> tuple[int, ...]:
        """Per view, the quarter turns it was encoded at."""
        return () if self.layout is None else self.layout.turns


def read_geometry(
    capture: Capture,
    geometry,
    free_space_tol_m: float = FREE_SPACE_TOL_M,
    keep_out_margin_m: float = KEEP_OUT_MARGIN_M,
) -> SceneGeometry:
    """The capture's geometry as perception reads it: provider ``geometry``'s estimate
    without each view's keep-out (the robot's own body) and without the points other views
    see through (perception.geometry.free_space)."""
    geo = without_keep_out(geometry.estimate(capture), [v.keep_out for v in capture.views],
                           capture.frame, keep_out_margin_m)  # fmt: skip
    return without_free_space(geo, free_space_tol_m)


def encode_capture(
    capture: Capture,
    key: str,
    geometry,
    backbone,
    with_positions: bool,
    free_space_tol_m: float,
    upright: bool,
    seed: int,
    keep_out_margin_m: float = KEEP_OUT_MARGIN_M,
) -> CaptureState:
    """The state of ``capture`` (whose ``content_key`` is ``key``): geometry (provider
    ``geometry``, read by ``read_geometry``), the support plane (RANSAC on a seeded
    subsample), the views turned upright when ``upright`` (a rolled camera's image as the
    backbone saw in training), the backbone's image features and, ``with_positions`` (a
    decoder), its tokens' and pixels' 3D positions. Timed per stage."""
    import torch

    hw = {v.hw for v in capture.views}
    if len(hw) != 1:
        raise CaptureError(f"all views must share one size; got {sorted(hw)}")
    t0 = time.perf_counter()
    geo = read_geometry(capture, geometry, free_space_tol_m, keep_out_margin_m)
    pts = geo.points_world[geo.valid]
    rng = np.random.default_rng(seed)
    n = min(len(pts), PLANE_SAMPLES)
    sub = pts[rng.choice(len(pts), n, replace=False)] if len(pts) else pts
    plane = fit_support_plane(sub, rng, viewpoints_m=geo.T_world_cam[:, :3, 3])
    turns = (0,) * geo.n_views
    if upright and plane is not None:
        turns = upright_turns(geo.T_world_cam, plane.normal)
    layout = plan_layout(turns, geo.hw)
    t1 = time.perf_counter()
    rgb = np.stack([v.rgb for v in capture.views])
    feats = backbone.encode_images(turn_images(rgb, layout))
    t2 = time.perf_counter()
    points = np.nan_to_num(geo.points_world, nan=0.0)
    state = CaptureState(key, geo, feats, plane, points, layout=layout, rgb=rgb)
    if with_positions:
        depth = torch.from_numpy(np.nan_to_num(geo.depth_m, nan=0.0)).float()[None]
        K = torch.from_numpy(geo.K).float()[None]
        T = torch.from_numpy(geo.T_world_cam).float()[None]
        pos, ok = token_positions(depth, K, T, crop_grid(feats.grid_hw, layout))
        state.positions, state.position_valid = pos, ok
        # full-resolution points for decoders with positional pixel channels
        state.pixel_points = torch.from_numpy(state.points_m)
        state.pixel_valid = torch.from_numpy(geo.valid)
    t3 = time.perf_counter()
    state.timings_s = {"geometry": t1 - t0, "image_encoder": t2 - t1, "positions": t3 - t2}
    return state
