"""The sensor model (sim/sensor.py): D435 depth statistics, invalid pixels, colour, calibration."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sim.sensor import (
    D435_FOCAL_PX,
    CalibrationError,
    ColorNoise,
    DepthNoise,
    motion_blur,
    noisy_color,
    noisy_depth,
    perturb_calibration,
    stereo_occluded,
)

GREY = np.full((96, 128, 3), 128, np.uint8)


def test_the_d435_figures_give_the_published_rms_error():
    # Intel's formula with B = 50 mm, 848 px over 87 deg, subpixel 0.08: 3.6 mm at 1 m
    assert D435_FOCAL_PX == pytest.approx(446.8, abs=0.5)
    m = DepthNoise()
    assert m.sigma_m(1.0) == pytest.approx(1.0 * 0.08 / (446.8 * 0.05), rel=1e-3)
    assert m.sigma_m(2.0) / m.sigma_m(1.0) == pytest.approx(4.0)


@pytest.mark.parametrize("z_m", [0.6, 1.2])
def test_depth_error_on_a_flat_wall_matches_sigma_and_is_quantised(z_m):
    m = DepthNoise(flying_p=0.0)
    z = np.full((96, 128), z_m, np.float32)
    d = noisy_depth(z, GREY, 100.0, m, np.random.default_rng(1))
    ok = d > 0
    band = int(math.ceil(100.0 * m.baseline_m / z_m))
    assert not ok[:, : band - 1].any() and ok[:, band + 1 :].all()  # the left band only
    err = d[ok] - z_m
    assert np.std(err) == pytest.approx(m.sigma_m(z_m), rel=0.25)
    assert abs(np.mean(err)) < 0.5 * m.sigma_m(z_m) + 5e-4
    assert np.allclose(d[ok] / 0.001, np.round(d[ok] / 0.001), atol=1e-3)  # z16, 1 mm


def test_part_of_the_error_is_spatially_correlated():
    z = np.full((96, 128), 1.0, np.float32)
    smooth = noisy_depth(z, GREY, 1.0, DepthNoise(correlated=0.95, flying_p=0, unit_m=1e-6),
                         np.random.default_rng(2))  # fmt: skip
    white = noisy_depth(z, GREY, 1.0, DepthNoise(correlated=0.0, flying_p=0, unit_m=1e-6),
                        np.random.default_rng(2))  # fmt: skip

    def neighbour_corr(d):
        a, b = d[:, 10:-1] - 1.0, d[:, 11:] - 1.0
        return float(np.corrcoef(a.ravel(), b.ravel())[0, 1])

    assert neighbour_corr(smooth) > 0.8 and abs(neighbour_corr(white)) < 0.1


def test_stereo_occlusion_hides_the_background_left_of_a_near_object():
    z = np.full((40, 100), 2.0)
    z[:, 50:70] = 0.5  # a near object
    occ = stereo_occluded(z, 100.0, 0.05)
    width = 100.0 * 0.05 * (1 / 0.5 - 1 / 2.0)  # disparity difference: 7.5 px
    row = occ[20]
    assert row[50 - int(width) + 1 : 50].all() and not row[: 50 - int(width) - 1].any()
    assert not row[50:].any()


def test_dark_glossy_out_of_range_and_flying_pixels():
    m = DepthNoise()
    z = np.full((64, 128), 1.0, np.float32)
    z[:, 80:] = 1.5
    rgb = GREY.copy()[:64]
    rgb[:20, 30:60] = 3  # black surface
    rgb[40:, 30:40] = 255  # a highlight
    glossy = np.zeros((64, 128), bool)
    glossy[40:, 30:40] = True
    z[30:35, 100:110] = 0.1  # closer than min-z
    d = noisy_depth(z, rgb, 100.0, m, np.random.default_rng(3), glossy)
    assert (d[:20, 30:60] == 0).mean() > 0.4  # dark: mostly invalid
    assert (d[40:, 30:40] == 0).all()  # glossy highlight
    assert (d[30:35, 100:110] == 0).all()
    edge = d[:, 79:81][d[:, 79:81] > 0]
    assert ((edge > 1.05) & (edge < 1.45)).any()  # a flying pixel between the surfaces
    same = noisy_depth(z, rgb, 100.0, m, np.random.default_rng(3), glossy)
    assert np.array_equal(d, same)


def test_colour_noise_is_seeded_and_bounded_and_blur_smooths():
    rgb = np.random.default_rng(0).integers(0, 256, (64, 64, 3), dtype=np.uint8)
    a = noisy_color(rgb, ColorNoise(), np.random.default_rng(5))
    assert np.array_equal(a, noisy_color(rgb, ColorNoise(), np.random.default_rng(5)))
    assert not np.array_equal(a, noisy_color(rgb, ColorNoise(), np.random.default_rng(6)))
    assert a.dtype == np.uint8 and 0 < np.abs(a.astype(int) - rgb).mean() < 60
    b = motion_blur(rgb.astype(np.float32), 7.0, 0.0)
    assert (
        np.abs(np.diff(b, axis=1)).mean() < 0.5 * np.abs(np.diff(rgb.astype(float), axis=1)).mean()
    )


def test_the_calibration_error_has_the_asked_spread():
    K = np.array([[100.0, 0, 63.5], [0, 100.0, 47.5], [0, 0, 1]])
    T = np.eye(4)
    err = CalibrationError()
    dt, ang, f = [], [], []
    rng = np.random.default_rng(7)
    for _ in range(400):
        K2, T2 = perturb_calibration(K, T, err, rng)
        R = T2[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)
        dt.append(T2[:3, 3])
        ang.append(math.degrees(math.acos(min(1.0, (np.trace(R) - 1) / 2))))
        f.append(K2[0, 0] / 100.0 - 1)
    assert np.std(np.array(dt), axis=0) == pytest.approx([0.003] * 3, rel=0.2)
    assert np.sqrt(np.mean(np.square(ang))) == pytest.approx(0.3, rel=0.2)
    assert np.std(f) == pytest.approx(0.003, rel=0.2)


def test_a_scene_file_asks_for_the_sensor_and_bad_fields_are_named(tmp_path):
    from sim.scene import SceneError
    from sim.scene_yaml import load_scene

    good = tmp_path / "s.yaml"
    sensor = "sensor: {depth: true, color: {blur_px: 2}, calibration: {rot_deg: 0.5}}\n"
    good.write_text("base: " + str(load_scene(None).source) + "\n" + sensor)
    cfg = load_scene(good)
    assert cfg.sensor.depth == DepthNoise() and cfg.sensor.color.blur_px == 2
    assert cfg.sensor.calibration.rot_deg == 0.5 and cfg.sensor.calibration.trans_m == 0.003
    bad = tmp_path / "b.yaml"
    bad.write_text("base: " + str(load_scene(None).source) + "\nsensor: {depth: {sigma: 1}}\n")
    with pytest.raises(SceneError, match=r"b\.yaml: sensor\.depth\.sigma: unknown key"):
        load_scene(bad)
