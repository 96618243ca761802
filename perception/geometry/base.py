"""Scene geometry: per-view metric depth, intrinsics, poses and pointmaps, and the provider ABC.

Pixel convention (OpenCV): pixel (u, v) is column u, row v, and its centre is at the integer
coordinate (u, v); ``K`` maps camera-frame points to those coordinates. Depth is z-depth [m]
along the optical axis. Invalid depth (0, negative, NaN, inf) is masked: ``valid`` is False
there and ``depth_m`` / ``points_world`` hold NaN, so an unmasked use fails loudly instead of
silently placing points at the camera centre.
"""

from __future__ import annotations

import dataclasses
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from perception.capture import Capture


class GeometryError(ValueError):
    """A provider cannot produce geometry for this capture (the message names view and field)."""


class ViewQuality(NamedTuple):
    """Per-view diagnostics of a geometry estimate.

    valid_fraction: share of pixels with valid depth [0, 1].
    n_inliers: feature inliers that fixed the pose (-1 when the pose was given, not estimated).
    reproj_rmse_px: RMS reprojection error of those inliers [px] (NaN when not estimated).
    ref_view: the view the pose was estimated against (None for given poses / the reference).
    source: how the pose was obtained ("calibrated", "reference", "pnp", "da3", ...).
    """

    valid_fraction: float
    n_inliers: int = -1
    reproj_rmse_px: float = float("nan")
    ref_view: str | None = None
    source: str = "calibrated"


@dataclass(frozen=True)
class SceneGeometry:
    """Metric geometry of N equally sized views in one frame.

    depth_m: (N, H, W) float32 z-depth [m], NaN where invalid.
    valid: (N, H, W) bool, True where depth (and hence points_world) is usable.
    K: (N, 3, 3) float64 intrinsics [px].
    T_world_cam: (N, 4, 4) float64, maps camera (OpenCV) to ``frame`` coordinates.
    points_world: (N, H, W, 3) float32 [m] in ``frame``, NaN where invalid.
    frame: name of the frame of T_world_cam / points_world ("world", or "cam:<view0>").
    view_names: N view names, in capture order.
    quality: N ViewQuality entries.
    provider: registry name of the provider that produced it.
    """

    depth_m: np.ndarray
    valid: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    points_world: np.ndarray
    frame: str
    view_names: tuple[str, ...]
    quality: tuple[ViewQuality, ...]
    provider: str
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        n, h, w = np.shape(self.depth_m)
        expect = {
            "valid": (n, h, w),
            "K": (n, 3, 3),
            "T_world_cam": (n, 4, 4),
            "points_world": (n, h, w, 3),
        }
        for name, shape in expect.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise GeometryError(f"SceneGeometry.{name} has shape {got}, expected {shape}")
        if len(self.view_names) != n or len(self.quality) != n:
            raise GeometryError(
                f"SceneGeometry: {n} views but {len(self.view_names)} names and "
                f"{len(self.quality)} quality entries"
            )

    @property
    def n_views(self) -> int:
        return int(self.depth_m.shape[0])

    @property
    def hw(self) -> tuple[int, int]:
        return int(self.depth_m.shape[1]), int(self.depth_m.shape[2])

    def without_points(self, gone: np.ndarray, count_key: str) -> SceneGeometry:
        """This geometry with the pixels of gone (N, H, W) bool made invalid (NaN depth and
        points); ``meta[count_key]`` counts them per view. Unchanged when gone is empty."""
        if not gone.any():
            return self
        depth = np.where(gone, np.nan, self.depth_m).astype(self.depth_m.dtype)
        points = np.where(gone[..., None], np.nan, self.points_world)
        meta = dict(self.meta, **{count_key: [int(n) for n in gone.sum(axis=(1, 2))]})
        return dataclasses.replace(self, depth_m=depth, valid=self.valid & ~gone,
                                   points_world=points.astype(self.points_world.dtype),
                                   meta=meta)  # fmt: skip


# ---- pure geometry ------------------------------------------------------------------------


def valid_depth_mask(depth_m: np.ndarray) -> np.ndarray:
    """True where depth is finite and positive. depth_m: (..., H, W) [m]."""
    d = np.asarray(depth_m)
    with np.errstate(invalid="ignore"):
        return np.isfinite(d) & (d > 0)


def pixel_grid(h: int, w: int) -> np.ndarray:
    """(H, W, 2) float64 pixel centres (u, v) in the OpenCV integer-centre convention."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.stack([u, v], axis=-1)


def _batch_mats(K: np.ndarray, T: np.ndarray, lead: tuple[int, ...]) -> tuple[np.ndarray, ...]:
    K = np.asarray(K, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    if K.shape[-2:] != (3, 3) or T.shape[-2:] != (4, 4):
        raise GeometryError(f"K must be (..., 3, 3) and T (..., 4, 4); got {K.shape}, {T.shape}")
    if K.shape[:-2] not in ((), lead) or T.shape[:-2] not in ((), lead):
        raise GeometryError(
            f"K {K.shape} / T {T.shape} leading dims must be () or {lead} (the depth's)"
        )
    return K, T


def unproject(depth_m: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """Pointmaps from depth: P = T_world_cam @ (d * K^-1 [u, v, 1]).

    depth_m: (H, W) or (N, H, W) z-depth [m]; invalid entries (<=0, NaN, inf) give NaN points.
    K: (3, 3) or (N, 3, 3) [px]. T_world_cam: (4, 4) or (N, 4, 4).
    Returns (..., H, W, 3) float64 points [m] in the frame of T_world_cam.
    """
    d = np.asarray(depth_m, dtype=np.float64)
    if d.ndim not in (2, 3):
        raise GeometryError(f"depth_m must be (H, W) or (N, H, W), got {d.shape}")
    lead = d.shape[:-2]
    K, T = _batch_mats(K, T_world_cam, lead)
    h, w = d.shape[-2:]
    uv1 = np.concatenate([pixel_grid(h, w), np.ones((h, w, 1))], axis=-1)  # (H, W, 3)
    # 3x3 products by broadcasting (einsum here took 30 ms for 4 views of 128 x 128; a BLAS
    # matmul leaves OpenBLAS threads spinning into the image encoder that runs next)
    rays = _apply3(np.linalg.inv(K), uv1)  # z = 1 rays
    d = np.where(valid_depth_mask(d), d, np.nan)
    p_cam = rays * d[..., None]
    R, t = T[..., :3, :3], T[..., :3, 3]
    return _apply3(R, p_cam) + t[..., None, None, :]


def _apply3(M: np.ndarray, x: np.ndarray) -> np.ndarray:
    """M (..., 3, 3) times every vector of x (..., H, W, 3) or (H, W, 3): (..., H, W, 3)."""
    M = M[..., None, None, :, :]
    return M[..., 0] * x[..., :1] + M[..., 1] * x[..., 1:2] + M[..., 2] * x[..., 2:]


class Projection(NamedTuple):
    """uv: (..., 2) pixel coordinates [px]; z_cam_m: (...,) camera-frame depth [m].

    Points behind the camera (z <= 0) or non-finite get NaN uv.
    """

    uv: np.ndarray
    z_cam_m: np.ndarray


def project(points: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> Projection:
    """Project frame points into a camera. points: (..., 3) [m]; K (3, 3); T_world_cam (4, 4)."""
    p = np.asarray(points, dtype=np.float64)
    if p.shape[-1] != 3:
        raise GeometryError(f"points must be (..., 3), got {p.shape}")
    K, T = _batch_mats(K, T_world_cam, ())
    T_cam_world = invert_se3(T)
    p_cam = p @ T_cam_world[:3, :3].T + T_cam_world[:3, 3]
    z = p_cam[..., 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        front = np.isfinite(z) & (z > 0)
        uvw = p_cam @ K.T
        uv = uvw[..., :2] / uvw[..., 2:3]
    uv = np.where(front[..., None], uv, np.nan)
    return Projection(uv, z)


def project_to_pixels(
    points: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    hw: tuple[int, int],
    min_z_m: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Which of points (M, 3) [m] land in an (H, W) image, and on which pixel (rounded):
    (idx, rows, cols) for the points in front of the camera (z > min_z_m) and inside it."""
    proj = project(points, K, T_world_cam)
    with np.errstate(invalid="ignore"):
        idx = np.flatnonzero(np.isfinite(proj.uv[:, 0]) & (proj.z_cam_m > min_z_m))
    cols = np.round(proj.uv[idx, 0]).astype(int)
    rows = np.round(proj.uv[idx, 1]).astype(int)
    inside = (cols >= 0) & (cols < hw[1]) & (rows >= 0) & (rows < hw[0])
    return idx[inside], rows[inside], cols[inside]


def invert_se3(T: np.ndarray) -> np.ndarray:
    """Inverse of a rigid transform (..., 4, 4) without a general matrix inverse."""
    T = np.asarray(T, dtype=np.float64)
    R, t = T[..., :3, :3], T[..., :3, 3]
    out = np.zeros_like(T)
    Rt = np.swapaxes(R, -1, -2)
    out[..., :3, :3] = Rt
    out[..., :3, 3] = -np.einsum("...ij,...j->...i", Rt, t)
    out[..., 3, 3] = 1.0
    return out


def pose_error(T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(translation error [m], rotation error [deg]) between two 4x4 poses."""
    dT = invert_se3(T_true) @ np.asarray(T_est, dtype=np.float64)
    cos = np.clip((np.trace(dT[:3, :3]) - 1.0) / 2.0, -1.0, 1.0)
    return float(np.linalg.norm(T_est[:3, 3] - T_true[:3, 3])), float(np.degrees(np.arccos(cos)))


def pool_points(
    points: np.ndarray, valid: np.ndarray, grid_hw: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Area-average pointmaps onto a token grid using only valid pixels (any grid size).

    points: (N, H, W, 3); valid: (N, H, W); grid_hw: (h, w) token grid.
    Returns (points (N, h, w, 3) float32, 0 where a cell saw no valid pixel; valid (N, h, w)).
    """
    import cv2

    n, H, W = valid.shape
    h, w = grid_hw
    if h < 1 or w < 1:
        raise GeometryError(f"token grid must be positive, got {grid_hw}")
    m = valid.astype(np.float32)
    p = np.where(valid[..., None], points, 0.0).astype(np.float32)
    out = np.zeros((n, h, w, 3), np.float32)
    ok = np.zeros((n, h, w), bool)
    for k in range(n):
        cnt = cv2.resize(m[k], (w, h), interpolation=cv2.INTER_AREA)
        s = cv2.resize(p[k], (w, h), interpolation=cv2.INTER_AREA).reshape(h, w, 3)
        ok[k] = cnt > 1e-6
        out[k] = np.where(ok[k][..., None], s / np.maximum(cnt, 1e-6)[..., None], 0.0)
    return out, ok


# ---- providers ----------------------------------------------------------------------------


def check_same_size(capture: Capture) -> tuple[int, int]:
    """All views must share one (H, W); returns it or raises GeometryError naming the view."""
    h, w = capture[0].hw
    for v in capture:
        if v.hw != (h, w):
            raise GeometryError(
                f"view {v.name!r} is {v.hw[0]}x{v.hw[1]} but view {capture[0].name!r} is "
                f"{h}x{w}; geometry providers need equally sized views (resize first)"
            )
    return h, w


def require(capture: Capture, field_name: str, provider: str) -> None:
    """Raise GeometryError naming the first view that lacks ``field_name``."""
    for v in capture:
        if getattr(v, field_name) is None:
            raise GeometryError(
                f"{provider} provider needs {field_name} for every view; view {v.name!r} has none"
            )


def assemble(
    capture: Capture,
    depth_m: np.ndarray,
    K: np.ndarray,
    T_world_cam: np.ndarray,
    frame: str,
    quality: list[ViewQuality] | None,
    provider: str,
    meta: dict | None = None,
) -> SceneGeometry:
    """Build a SceneGeometry: mask invalid depth, unproject, fill default quality."""
    depth = np.asarray(depth_m, dtype=np.float32)
    valid = valid_depth_mask(depth)
    depth = np.where(valid, depth, np.float32(np.nan)).astype(np.float32)
    pts = unproject(depth, K, T_world_cam).astype(np.float32)
    if quality is None:
        quality = [ViewQuality(float(v.mean())) for v in valid]
    return SceneGeometry(
        depth_m=depth,
        valid=valid,
        K=np.asarray(K, dtype=np.float64),
        T_world_cam=np.asarray(T_world_cam, dtype=np.float64),
        points_world=pts,
        frame=frame,
        view_names=tuple(capture.names),
        quality=tuple(quality),
        provider=provider,
        meta=dict(meta or {}),
    )


class GeometryProvider(ABC):
    """Turns a capture into metric SceneGeometry (one frame for all views)."""

    name: str = "base"
    needs_depth: bool = False  # every view must carry depth_m (checked before a robot moves)

    @abstractmethod
    def estimate(self, capture: Capture) -> SceneGeometry:
        """capture: N equally sized views. Returns SceneGeometry or raises GeometryError."""
