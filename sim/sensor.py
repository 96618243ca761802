"""A seeded sensor model for rendered RGB-D views: an active-stereo depth camera like the D435.

The renderer gives exact colour and z-depth; a real camera does not. ``apply_sensor`` turns one
rendered view into what a RealSense-like camera would report, and ``perturb_calibration`` turns
the true intrinsics and extrinsics into what a slightly wrong calibration would report (the
images stay true). Pure numpy (and OpenCV for the filters); every draw comes from the given
``numpy.random.Generator``, so one seed gives one noisy image.

Depth, from Intel's published D400 figures (the figures are named where they are used):
- RMS error of a stereo camera grows with z^2: ``sigma_z = z^2 * subpixel / (f_px * B)``
  (Intel, "Tuning depth cameras for best performance", eq. 1), with the D435's baseline
  B = 50 mm (D400 datasheet), its depth imager at 848 px across an 87 deg field of view
  (f_px = 424 / tan(43.5 deg) = 447 px) and a subpixel RMS of 0.08 (the white paper's typical
  0.05-0.1 on a textured scene). At 0.9 m: 2.9 mm.
- part of that error is spatially correlated (smooth bumps over many pixels, from the matching
  window), the rest per pixel;
- invalid pixels (reported as 0): the left band the right imager does not see (D400 depth is in
  the left imager's frame; the band is ``f_px * B / z`` pixels wide), stereo occlusion behind the
  left edges of near objects, dark surfaces that return neither texture nor projector pattern,
  glossy surfaces (the highlights, and some of the rest: mirror-like reflection of the
  projector), and ranges below min-z (0.28 m at 848x480, datasheet);
- flying pixels: some pixels on a depth edge get a depth between the two surfaces;
- z16 output: depth quantised to the 1 mm depth unit.

Colour: exposure gain, white-balance error, shot plus read noise, 8-bit quantisation, and an
optional linear motion blur (a camera moving during the exposure, e.g. on the wrist).
"""

from __future__ import annotations

import dataclasses
import math
import zlib
from dataclasses import dataclass

import cv2
import numpy as np

D435_BASELINE_M = 0.050  # stereo baseline, D400 series datasheet
D435_DEPTH_HFOV_DEG = 87.0  # depth field of view (horizontal), datasheet
D435_DEPTH_WIDTH_PX = 848  # native depth resolution across
D435_FOCAL_PX = 0.5 * D435_DEPTH_WIDTH_PX / math.tan(math.radians(D435_DEPTH_HFOV_DEG / 2))
D435_SUBPIXEL_RMS = 0.08  # Intel tuning white paper: 0.05-0.1 typical
D435_MIN_Z_M = 0.28  # min-z at 848x480, datasheet
D435_MAX_Z_M = 10.0
DEPTH_UNIT_M = 0.001  # z16 depth unit (the SDK default)
D435_COLOR_HFOV_DEG = 69.0  # RGB camera field of view (horizontal), datasheet


@dataclass(frozen=True)
class DepthNoise:
    """Depth model of an active stereo camera (defaults: the D435 figures above).

    correlated: share of the error variance that is spatially smooth; corr_px: its length scale
    [px of a 128 px image, scaled with the image]; dark_luma / dark_invalid_p: below this
    luminance (0-1) a pixel is invalid with up to this probability; on a glossy surface, a
    pixel brighter than ``highlight`` (0-1) is invalid, any other with glossy_invalid_p;
    flying_p: probability that
    a depth-edge pixel flies; edge_m: the depth jump [m] that makes an edge.
    """

    baseline_m: float = D435_BASELINE_M
    focal_px: float = D435_FOCAL_PX
    subpixel: float = D435_SUBPIXEL_RMS
    correlated: float = 0.5
    corr_px: float = 8.0
    min_z_m: float = D435_MIN_Z_M
    max_z_m: float = D435_MAX_Z_M
    dark_luma: float = 0.06
    dark_invalid_p: float = 0.6
    highlight: float = 0.85
    glossy_invalid_p: float = 0.15
    flying_p: float = 0.5
    edge_m: float = 0.03
    unit_m: float = DEPTH_UNIT_M

    def sigma_m(self, z_m: np.ndarray | float) -> np.ndarray:
        """RMS depth error [m] at z-depth z_m [m]."""
        z = np.asarray(z_m, float)
        return z * z * self.subpixel / (self.focal_px * self.baseline_m)


@dataclass(frozen=True)
class ColorNoise:
    """exposure_sd: sd of log exposure gain; wb_sd: sd of the red/blue white-balance gains;
    shot: variance per unit intensity (0-1 scale); read_sd: read noise sd (0-1 scale);
    blur_px: linear motion-blur length [px] (0 = none)."""

    exposure_sd: float = 0.15
    wb_sd: float = 0.04
    shot: float = 0.0015
    read_sd: float = 0.006
    blur_px: float = 0.0


@dataclass(frozen=True)
class CalibrationError:
    """What a slightly wrong calibration reports: sd of the camera position [m], of its
    rotation [deg] about a random axis, of the focal length (fraction) and principal point [px]."""

    trans_m: float = 0.003
    rot_deg: float = 0.3
    focal_frac: float = 0.003
    pp_px: float = 0.5


@dataclass(frozen=True)
class SensorSpec:
    """Which parts of the sensor model a capture uses (None = exact). mounted_blur_px: the
    colour noise's motion blur [px] on a camera mounted on the arm (the wrist camera shoots
    as the arm settles at each viewpoint), fixed cameras keep ``color.blur_px``."""

    depth: DepthNoise | None = None
    color: ColorNoise | None = None
    calibration: CalibrationError | None = None
    mounted_blur_px: float = 2.5

    @property
    def exact(self) -> bool:
        return self.depth is None and self.color is None and self.calibration is None


def _smooth_field(rng: np.random.Generator, hw: tuple[int, int], scale_px: float) -> np.ndarray:
    """Unit-variance noise correlated over about scale_px pixels (white noise, upsampled)."""
    h, w = hw
    gh, gw = max(2, int(round(h / scale_px))), max(2, int(round(w / scale_px)))
    g = rng.standard_normal((gh, gw)).astype(np.float32)
    f = cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC)
    return f / max(float(f.std()), 1e-6)


def stereo_occluded(depth_m: np.ndarray, fx_px: float, baseline_m: float) -> np.ndarray:
    """(H, W) bool: pixels of the left imager the right imager (baseline_m to the right)
    cannot see. A pixel lands at u - d in the right image (d = fx B / z); it is hidden when a
    pixel to its right lands at or left of that spot."""
    z = np.where(depth_m > 0, depth_m, np.inf)
    u = np.arange(depth_m.shape[1], dtype=np.float64)[None, :]
    x_r = u - fx_px * baseline_m / z
    # minimum of x_r over the pixels strictly to the right
    rev_min = np.minimum.accumulate(x_r[:, ::-1], axis=1)[:, ::-1]
    right_min = np.concatenate([rev_min[:, 1:], np.full((z.shape[0], 1), np.inf)], axis=1)
    return (right_min <= x_r - 0.5) & np.isfinite(z)


def noisy_depth(depth_m: np.ndarray, rgb: np.ndarray, fx_px: float, model: DepthNoise,
                rng: np.random.Generator,
                glossy: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """What the camera reports for a true z-depth (H, W) [m] (0 = nothing hit), its colour
    image (H, W, 3) uint8, the render's focal length fx_px and which pixels show a glossy
    surface (H, W) bool: (H, W) float32, 0 = invalid."""
    z = np.asarray(depth_m, np.float64)
    h, w = z.shape
    valid = z > 0
    scale = w / 128.0
    sigma = model.sigma_m(np.where(valid, z, 0.0))
    c = model.correlated
    err = math.sqrt(c) * _smooth_field(rng, (h, w), model.corr_px * scale)
    err = err + math.sqrt(1.0 - c) * rng.standard_normal((h, w))
    out = z + sigma * err
    # flying pixels: on a depth edge, a mix of the two surfaces
    zf = np.where(valid, z, model.max_z_m)
    jump = np.zeros((h, w), bool)
    near = np.full((h, w), np.inf)
    far = np.zeros((h, w))
    for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        nb = np.roll(zf, (dy, dx), axis=(0, 1))
        e = np.abs(nb - zf) > model.edge_m
        jump |= e
        near = np.where(e, np.minimum(near, np.minimum(nb, zf)), near)
        far = np.where(e, np.maximum(far, np.maximum(nb, zf)), far)
    fly = jump & valid & (rng.random((h, w)) < model.flying_p)
    t = rng.random((h, w))
    out = np.where(fly, np.where(jump, near, 0.0) + t * np.where(jump, far - near, 0.0), out)
    # invalid pixels
    luma = rgb.astype(np.float64).mean(axis=2) / 255.0
    p_dark = np.clip((model.dark_luma - luma) / model.dark_luma, 0.0, 1.0) * model.dark_invalid_p
    bad = ~valid | (rng.random((h, w)) < p_dark)
    if glossy is not None:
        shiny = rgb.max(axis=2) >= 255 * model.highlight
        bad |= glossy & (shiny | (rng.random((h, w)) < model.glossy_invalid_p))
    u = np.arange(w)[None, :]
    bad |= u < fx_px * model.baseline_m / np.where(valid, z, np.inf)  # the left band
    bad |= stereo_occluded(np.where(valid, z, 0.0), fx_px, model.baseline_m)
    bad |= (z < model.min_z_m) | (out < model.min_z_m) | (out > model.max_z_m)
    out = np.round(out / model.unit_m) * model.unit_m  # z16
    return np.where(bad, 0.0, out).astype(np.float32)


def motion_blur(rgb: np.ndarray, length_px: float, angle_rad: float) -> np.ndarray:
    """A linear motion blur of length_px [px] along angle_rad (image x towards y)."""
    n = int(math.ceil(length_px)) | 1
    if n <= 1:
        return rgb
    k = np.zeros((n, n), np.float32)
    c = (n - 1) / 2.0
    for t in np.linspace(-length_px / 2, length_px / 2, 4 * n):
        x, y = c + t * math.cos(angle_rad), c + t * math.sin(angle_rad)
        k[int(round(y)), int(round(x))] += 1.0
    return cv2.filter2D(rgb, -1, k / k.sum(), borderType=cv2.BORDER_REFLECT)


def noisy_color(rgb: np.ndarray, model: ColorNoise, rng: np.random.Generator) -> np.ndarray:
    """(H, W, 3) uint8 as the camera reports it: gain, white balance, blur, noise, 8 bits."""
    img = rgb.astype(np.float32) / 255.0
    gain = math.exp(rng.normal(0.0, model.exposure_sd))
    wb = np.array([1.0 + rng.normal(0.0, model.wb_sd), 1.0, 1.0 + rng.normal(0.0, model.wb_sd)])
    img = img * np.float32(gain) * wb.astype(np.float32)
    if model.blur_px > 0:
        img = motion_blur(img, model.blur_px, float(rng.uniform(0, math.pi)))
    sd = np.sqrt(np.clip(img, 0, 1) * model.shot + model.read_sd**2)
    img = img + sd * rng.standard_normal(img.shape).astype(np.float32)
    return np.clip(np.round(img * 255.0), 0, 255).astype(np.uint8)


def perturb_calibration(K: np.ndarray, T_world_cam: np.ndarray, err: CalibrationError,
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The (K (3, 3), T_world_cam (4, 4)) a calibration with error ``err`` reports."""
    K2 = np.array(K, float)
    f = 1.0 + rng.normal(0.0, err.focal_frac)
    K2[0, 0] *= f
    K2[1, 1] *= f
    K2[0, 2] += rng.normal(0.0, err.pp_px)
    K2[1, 2] += rng.normal(0.0, err.pp_px)
    axis = rng.standard_normal(3)
    axis /= np.linalg.norm(axis)
    angle = math.radians(rng.normal(0.0, err.rot_deg))
    R, _ = cv2.Rodrigues(axis * angle)
    T2 = np.array(T_world_cam, float)
    T2[:3, :3] = T2[:3, :3] @ R
    T2[:3, 3] += rng.normal(0.0, err.trans_m, 3)
    return K2, T2


def apply_sensor(rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
                 spec: SensorSpec, rng: np.random.Generator,
                 glossy: np.ndarray | None = None):  # fmt: skip
    """(rgb, depth_m, K, T_world_cam) of one view as the modelled camera reports them
    (glossy: (H, W) bool, the pixels on glossy surfaces)."""
    if spec.depth is not None:
        depth_m = noisy_depth(depth_m, rgb, float(K[0, 0]), spec.depth, rng, glossy)
    if spec.color is not None:
        rgb = noisy_color(rgb, spec.color, rng)
    if spec.calibration is not None:
        K, T_world_cam = perturb_calibration(K, T_world_cam, spec.calibration, rng)
    return rgb, depth_m, K, T_world_cam


def sense(rgb: np.ndarray, depth_m: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray,
          spec: SensorSpec, seed: int, capture_index: int, camera: str,
          glossy: np.ndarray | None = None, mounted: bool = False):  # fmt: skip
    """``apply_sensor`` with the draws of one camera of one world: noise drawn anew for every
    capture (``capture_index``), the calibration error once per (seed, camera); a ``mounted``
    camera's colour gets the motion blur of ``spec.mounted_blur_px``."""
    key = zlib.crc32(camera.encode())
    noise = np.random.default_rng([seed, capture_index, key])
    exact_calib = dataclasses.replace(spec, calibration=None)
    if mounted and spec.color is not None:
        blurred = dataclasses.replace(spec.color, blur_px=spec.mounted_blur_px)
        exact_calib = dataclasses.replace(exact_calib, color=blurred)
    rgb, depth_m, K, T_world_cam = apply_sensor(
        rgb, depth_m, K, T_world_cam, exact_calib, noise, glossy
    )
    if spec.calibration is not None:
        calib = np.random.default_rng([seed, 0, key])
        K, T_world_cam = perturb_calibration(K, T_world_cam, spec.calibration, calib)
    return rgb, depth_m, K, T_world_cam
