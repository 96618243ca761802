"""Geometry providers: pure projection maths, calibrated and pose-free RGB-D on a MuJoCo scene."""

from __future__ import annotations

import cv2
import mujoco
import numpy as np
import pytest

from perception.capture import Capture, View
from perception.geometry import (
    PROVIDERS,
    CalibratedProvider,
    GeometryError,
    InsufficientOverlapError,
    PoseFreeProvider,
    SceneGeometry,
    UnknownProviderError,
    build_provider,
    invert_se3,
    pool_points,
    pose_error,
    project,
    unproject,
)
from perception.geometry.base import pixel_grid
from perception.geometry.posefree import PoseFreeConfig

# ---- a small textured MuJoCo scene: table plane + boxes, cameras around it ------------------


def _noise_texture(rng: np.random.Generator, size: int = 512) -> np.ndarray:
    """A speckle texture: random coloured discs of 0.5-2.5 cm over a blurred-noise ground.
    High-contrast blobs a few pixels wide at 128 px are what SIFT localises well."""
    ground = cv2.GaussianBlur(rng.standard_normal((size, size, 3)).astype(np.float32), (0, 0), 20)
    img = ((ground / ground.std() * 40) + 128).clip(0, 255).astype(np.uint8)
    for _ in range(2500):
        c = tuple(int(x) for x in rng.integers(0, 256, 3))
        center = tuple(int(x) for x in rng.integers(0, size, 2))
        cv2.circle(img, center, int(rng.integers(3, 13)), c, -1, cv2.LINE_AA)
    return img


def _xyaxes(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    z = (target - eye) / np.linalg.norm(target - eye)  # OpenCV forward
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    R_mj = np.c_[x, np.cross(z, x), z] @ np.diag([1.0, -1.0, -1.0])
    return np.r_[R_mj[:, 0], R_mj[:, 1]]


def render_scene(
    seed: int, cams: list[tuple], size: int = 128, fovy: float = 60.0
) -> tuple[list[View], list[np.ndarray]]:
    """cams: (eye, target) pairs. Returns views (rgb, depth, K, true T_world_cam) and seg ids."""
    rng = np.random.default_rng(seed)
    _, png = cv2.imencode(".png", _noise_texture(rng)[..., ::-1])
    geoms = ""
    for _ in range(4):
        p, s = rng.uniform(-0.25, 0.25, 2), rng.uniform(0.03, 0.07, 3)
        geoms += (
            f'<geom type="box" pos="{p[0]} {p[1]} {s[2]}" size="{s[0]} {s[1]} {s[2]}" '
            f'material="tex" euler="0 0 {rng.uniform(0, 90)}"/>'
        )
    for k, (eye, target) in enumerate(cams):
        xy = " ".join(f"{a:.6f}" for a in _xyaxes(np.array(eye, float), np.array(target, float)))
        pos = " ".join(str(a) for a in eye)
        geoms += f'<camera name="cam{k}" pos="{pos}" xyaxes="{xy}" fovy="{fovy}"/>'
    xml = f"""<mujoco><asset><texture name="tex" type="2d" file="tex.png"/>
      <material name="tex" texture="tex" texrepeat="1 1" texuniform="true"/></asset>
      <visual><quality shadowsize="0"/><global offwidth="{size}" offheight="{size}"/></visual>
      <worldbody><light directional="true" pos="0 0 3" dir="0 0 -1" castshadow="false"/>
      <geom type="plane" size="0.6 0.5 0.01" material="tex"/>{geoms}</worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml, assets={"tex.png": png.tobytes()})
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert all(data.warning[i].number == 0 for i in range(len(data.warning)))
    views, segs = [], []
    with mujoco.Renderer(model, size, size) as r:
        for k in range(model.ncam):
            r.update_scene(data, camera=k)
            rgb = r.render().copy()
            r.enable_depth_rendering()
            depth = r.render().copy()
            r.disable_depth_rendering()
            r.enable_segmentation_rendering()
            segs.append(r.render()[..., 0].copy())
            r.disable_segmentation_rendering()
            f = 0.5 * size / np.tan(np.radians(model.cam_fovy[k]) / 2)
            c = (size - 1) / 2  # MuJoCo's principal point in integer-pixel-centre coordinates
            K = np.array([[f, 0, c], [0, f, c], [0, 0, 1.0]])
            T = np.eye(4)
            T[:3, :3] = data.cam_xmat[k].reshape(3, 3) @ np.diag([1.0, -1.0, -1.0])
            T[:3, 3] = data.cam_xpos[k]
            views.append(View(f"cam{k}", rgb, depth, K, T))
    return views, segs


RIG = [
    ((0.9, 0.0, 0.7), (0, 0, 0.05)),
    ((0.7, 0.55, 0.7), (0, 0, 0.05)),
    ((0.6, -0.6, 0.75), (0, 0, 0.05)),
    ((0.1, 0.8, 0.8), (0, 0, 0.05)),
]


@pytest.fixture(scope="module")
def rig_scene() -> tuple[list[View], list[np.ndarray]]:
    return render_scene(0, RIG)


def _strip(views: list[View], keep_pose: bool = False) -> Capture:
    return Capture(
        tuple(
            View(v.name, v.rgb, v.depth_m, v.K, v.T_world_cam if keep_pose else None) for v in views
        )
    )


def _assert_poses(geo: SceneGeometry, views: list[View], tol_m=0.01, tol_deg=0.5) -> None:
    T0_inv = invert_se3(views[0].T_world_cam)
    for k, v in enumerate(views):
        dt, dr = pose_error(geo.T_world_cam[k], T0_inv @ v.T_world_cam)
        assert dt < tol_m and dr < tol_deg, (v.name, dt, dr)


# ---- pure maths -------------------------------------------------------------------------------


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    T = np.eye(4)
    T[:3, :3] = q * np.sign(np.linalg.det(q))
    T[:3, 3] = rng.uniform(-2, 2, 3)
    return T


@pytest.mark.parametrize("seed", range(5))
def test_project_unproject_round_trip(seed: int) -> None:
    rng = np.random.default_rng(seed)
    h, w = rng.integers(8, 40, 2)
    f = rng.uniform(50, 500)
    K = np.array([[f, 0, rng.uniform(0, w)], [0, f * rng.uniform(0.9, 1.1), rng.uniform(0, h)]])
    K = np.r_[K, [[0, 0, 1]]]
    T = _random_pose(rng)
    depth = rng.uniform(0.1, 5.0, (h, w))
    pts = unproject(depth, K, T)
    uv, z = project(pts, K, T)
    np.testing.assert_allclose(uv, pixel_grid(h, w), atol=1e-6)
    np.testing.assert_allclose(z, depth, rtol=1e-9)
    # Batched form agrees with the single-view form.
    both = unproject(np.stack([depth, depth * 2]), np.stack([K, K]), np.stack([T, T]))
    np.testing.assert_allclose(both[0], pts)


def test_invalid_depth_is_masked_not_propagated() -> None:
    K = np.array([[100.0, 0, 7.5], [0, 100, 7.5], [0, 0, 1]])
    depth = np.full((16, 16), 1.0)
    depth[0, 0], depth[1, 1], depth[2, 2], depth[3, 3] = np.nan, 0.0, -1.0, np.inf
    pts = unproject(depth, K, np.eye(4))
    bad = np.zeros((16, 16), bool)
    bad[[0, 1, 2, 3], [0, 1, 2, 3]] = True
    assert np.isnan(pts[bad]).all() and np.isfinite(pts[~bad]).all()
    views = [View("a", np.zeros((16, 16, 3), np.uint8), depth.astype(np.float32), K, np.eye(4))]
    geo = CalibratedProvider().estimate(Capture(tuple(views)))
    np.testing.assert_array_equal(geo.valid[0], ~bad)
    assert np.isnan(geo.points_world[0][bad]).all()
    pooled, ok = pool_points(geo.points_world, geo.valid, (4, 4))
    assert ok.all() and np.isfinite(pooled).all()
    # Points behind the camera do not project.
    assert np.isnan(project(np.array([[0.0, 0.0, -1.0]]), K, np.eye(4)).uv).all()


def test_invert_and_pose_error() -> None:
    rng = np.random.default_rng(1)
    T = _random_pose(rng)
    np.testing.assert_allclose(invert_se3(T) @ T, np.eye(4), atol=1e-12)
    dT = np.eye(4)
    dT[:3, :3] = cv2.Rodrigues(np.array([0.0, 0.0, np.radians(2.0)]))[0]
    dT[:3, 3] = [0.03, 0.0, 0.0]
    t_err, r_err = pose_error(T @ dT, T)
    assert r_err == pytest.approx(2.0, abs=1e-6) and t_err > 0.0


def test_registry_lists_valid_names() -> None:
    assert {"calibrated", "posefree", "da3"} <= set(PROVIDERS)
    with pytest.raises(UnknownProviderError, match="calibrated"):
        build_provider("colmap")
    assert isinstance(build_provider("posefree", detector="sift"), PoseFreeProvider)


# ---- calibrated -------------------------------------------------------------------------------


def test_calibrated_reproduces_capture(rig_scene) -> None:
    views, segs = rig_scene
    geo = CalibratedProvider().estimate(Capture(tuple(views)))
    assert geo.frame == "world" and geo.points_world.shape == (4, 128, 128, 3)
    for k, v in enumerate(views):
        np.testing.assert_array_equal(geo.T_world_cam[k], v.T_world_cam)
        plane = (segs[k] == 0) & geo.valid[k]  # geom 0 is the table plane at z = 0
        assert plane.sum() > 1000
        assert np.abs(geo.points_world[k][plane][:, 2]).max() < 1e-3
    # A table point seen by view 0 projects into view 1 where view 1 sees the same depth.
    uv, z = project(geo.points_world[0][64, 64], geo.K[1], geo.T_world_cam[1])
    u, v = np.round(uv).astype(int)
    assert abs(geo.depth_m[1][v, u] - z) < 0.02


def test_calibrated_errors_name_the_view(rig_scene) -> None:
    views, _ = rig_scene
    no_pose = [views[0], View("x", views[1].rgb, views[1].depth_m, views[1].K, None)]
    with pytest.raises(GeometryError, match="'x'.*T_world_cam|T_world_cam.*'x'"):
        CalibratedProvider().estimate(Capture(tuple(no_pose)))
    small = View("small", np.zeros((64, 64, 3), np.uint8), np.ones((64, 64), np.float32))
    for provider in (CalibratedProvider(), PoseFreeProvider()):
        with pytest.raises(GeometryError, match="small"):
            provider.estimate(Capture((views[0], small)))


# ---- pose-free RGB-D -----------------------------------------------------------------------


def test_posefree_recovers_rig_poses(rig_scene) -> None:
    views, _ = rig_scene
    geo = PoseFreeProvider().estimate(_strip(views))
    assert geo.frame == "cam:cam0"
    _assert_poses(geo, views)
    assert all(q.n_inliers >= 25 and q.reproj_rmse_px < 1.0 for q in geo.quality[1:])
    # Pointmaps of two views agree in view 0's frame (same table point, same coordinates).
    p0 = geo.points_world[0][64, 64]
    uv, _ = project(p0, geo.K[1], geo.T_world_cam[1])
    u, v = np.round(uv).astype(int)
    assert np.linalg.norm(geo.points_world[1][v, u] - p0) < 0.02


def test_posefree_wide_baseline_rig_uses_plane_features() -> None:
    # Four cameras 90 degrees apart around the table, as in the sim's default rig; plane-
    # rectified features alone suffice (on the sim rig, image features alone do not).
    cams = [
        ((0.55 * np.cos(a), 0.55 * np.sin(a), 0.5), (0.0, 0.0, 0.0))
        for a in np.radians([180.0, 90.0, -90.0, 0.0])
    ]
    views, _ = render_scene(11, cams, fovy=55.0)
    plane_only = PoseFreeProvider(features="plane").estimate(_strip(views))
    _assert_poses(plane_only, views)


def test_posefree_world_frame_from_view0_pose(rig_scene) -> None:
    views, _ = rig_scene
    cap = Capture(tuple([views[0]] + [View(v.name, v.rgb, v.depth_m, v.K) for v in views[1:]]))
    geo = PoseFreeProvider(use_view0_pose=True).estimate(cap)
    assert geo.frame == "world"
    for k, v in enumerate(views):
        dt, dr = pose_error(geo.T_world_cam[k], v.T_world_cam)
        assert dt < 0.01 and dr < 0.5


def test_posefree_chains_through_intermediate_views() -> None:
    # A strip of views: cam0 and cam2 look at opposite ends of the table and share nothing.
    cams = [((0.5, y, 0.45), (0.0, y, 0.0)) for y in (-0.3, 0.0, 0.3)]
    views, _ = render_scene(3, cams, fovy=45.0)
    geo = PoseFreeProvider().estimate(_strip(views))
    assert (0, 2) not in geo.meta["pairs"] and geo.quality[2].ref_view == "cam1"
    _assert_poses(geo, views)


def test_posefree_non_overlapping_view_raises(rig_scene) -> None:
    views, _ = rig_scene
    other, _ = render_scene(7, [((0.3, 0.0, 0.9), (0.0, 0.0, 0.0))])  # another texture
    alien = View("alien", other[0].rgb, other[0].depth_m, other[0].K)
    with pytest.raises(InsufficientOverlapError, match="alien") as err:
        PoseFreeProvider().estimate(_strip(views[:2] + [alien]))
    req = PoseFreeConfig().min_inliers
    assert err.value.view == "alien" and err.value.required == req and err.value.best_inliers < req


def test_posefree_tolerates_nan_depth(rig_scene) -> None:
    views, _ = rig_scene
    holed = []
    for v in views:
        d = v.depth_m.copy()
        d[:40, :40] = np.nan
        d[100:, 100:] = 0.0
        holed.append(View(v.name, v.rgb, d, v.K, None))
    geo = PoseFreeProvider().estimate(Capture(tuple(holed)))
    _assert_poses(geo, views)
    assert not geo.valid[:, :40, :40].any() and np.isnan(geo.points_world[:, :40, :40]).all()
    assert np.isfinite(geo.points_world[geo.valid]).all()


def test_posefree_needs_depth_and_intrinsics(rig_scene) -> None:
    views, _ = rig_scene
    cap = Capture((views[0], View("nok", views[1].rgb, views[1].depth_m, None)))
    with pytest.raises(GeometryError, match="nok"):
        PoseFreeProvider().estimate(cap)
    with pytest.raises(ValueError, match="detector"):
        PoseFreeProvider(detector="surf")


# ---- Depth-Anything-3 ------------------------------------------------------------------------


def test_da3_conversions() -> None:
    from perception.geometry.da3 import fit_scale, network_size, rescale_intrinsics, to_view0_frame

    assert network_size(128, 128, 504) == (504, 504)
    hp, wp = network_size(480, 640, 504)
    assert hp % 14 == 0 and wp % 14 == 0 and wp == 504
    # A centred DA3 camera (cx = W'/2, edge coordinates) is centred at the capture resolution.
    K = rescale_intrinsics(
        np.array([[300.0, 0, 70], [0, 300, 56], [0, 0, 1]]), (112, 140), (64, 80)
    )
    np.testing.assert_allclose(K[0, 2], (80 - 1) / 2)
    np.testing.assert_allclose(K[1, 2], (64 - 1) / 2)
    np.testing.assert_allclose(K[0, 0], 300 * 80 / 140)
    rng = np.random.default_rng(0)
    T_world = np.stack([_random_pose(rng) for _ in range(3)])
    T = to_view0_frame(invert_se3(T_world)[:, :3, :])
    np.testing.assert_allclose(T[0], np.eye(4), atol=1e-12)
    np.testing.assert_allclose(T[2], invert_se3(T_world[0]) @ T_world[2], atol=1e-12)
    pred = rng.uniform(0.5, 2.0, (2, 20, 20))
    meas = 1.7 * pred
    meas[0, 0, 0] = np.nan
    assert fit_scale(pred, meas) == pytest.approx(1.7)
    with pytest.raises(GeometryError, match="pixels"):
        fit_scale(pred[:, :5, :5], meas[:, :5, :5])


def test_da3_needs_weights_or_explicit_random_init() -> None:
    from perception.geometry.da3 import DA3Config

    with pytest.raises(ValueError, match="random_init"):
        DA3Config()
    with pytest.raises(ValueError, match="scale"):
        DA3Config(random_init=True, scale="guess")


@pytest.mark.heavy
@pytest.mark.slow
def test_da3_small_random_init(rig_scene) -> None:
    pytest.importorskip("depth_anything_3")
    pytest.importorskip("omegaconf")
    from perception.geometry.da3 import DA3Provider

    views, _ = rig_scene
    cap = _strip(views[:2])
    provider = DA3Provider(model_name="da3-small", random_init=True, process_res=112)
    geo = provider.estimate(cap)  # RGB-D capture: scale fitted to the measured depth
    assert geo.depth_m.shape == (2, 128, 128) and geo.points_world.shape == (2, 128, 128, 3)
    assert geo.frame == "cam:cam0" and geo.meta["metric"] and geo.meta["net_hw"] == (112, 112)
    np.testing.assert_allclose(geo.T_world_cam[0], np.eye(4), atol=1e-6)
    R = geo.T_world_cam[1, :3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-4)
    assert geo.valid.mean() > 0.5 and np.isfinite(geo.points_world[geo.valid]).all()
    rgb_only = Capture(tuple(View(v.name, v.rgb) for v in views[:2]))
    with pytest.raises(GeometryError, match="not metric"):
        provider.estimate(rgb_only)


@pytest.mark.parametrize("grid", [(4, 4), (3, 5), (16, 16)])
def test_pool_points_averages_valid_pixels(grid) -> None:
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, (2, 16, 16, 3))
    valid = rng.uniform(size=(2, 16, 16)) > 0.3
    pts[~valid] = np.nan
    pooled, ok = pool_points(pts, valid, grid)
    assert pooled.shape == (2, *grid, 3) and np.isfinite(pooled).all()
    if grid == (4, 4):  # divisible: each cell is the mean of its valid pixels
        cell = pts[0, :4, :4][valid[0, :4, :4]]
        np.testing.assert_allclose(pooled[0, 0, 0], cell.mean(0), atol=1e-5)
    flat = np.full((1, 16, 16, 3), 0.25)
    p1, _ = pool_points(flat, np.ones((1, 16, 16), bool), grid)
    np.testing.assert_allclose(p1, 0.25, atol=1e-6)


def test_posegraph_jacobian_matches_finite_differences() -> None:
    from perception.geometry.features import IMAGE, Features
    from perception.geometry.posegraph import Edge, jacobian, residuals, unpack_poses

    rng = np.random.default_rng(0)
    n, m = 3, 25
    K = np.array([[200.0, 0, 64], [0, 210.0, 60], [0, 0, 1]])
    Ks = np.repeat(K[None], n, axis=0)
    x = np.r_[rng.normal(0, 0.1, 3), 0.2, 0.0, 0.05, rng.normal(0, 0.1, 3), -0.1, 0.15, 0.0]
    feats = []
    for _ in range(n):
        p = np.c_[rng.uniform(-0.2, 0.2, (m, 2)), rng.uniform(0.8, 1.2, m)]
        p[0] = np.nan  # a keypoint without depth is skipped in both directions
        feats.append(
            Features(
                rng.uniform(0, 128, (m, 2)), np.zeros((m, 8)), p, rng.uniform(0.5, 2, m),
                np.full(m, IMAGE),
            )
        )  # fmt: skip
    idx = np.arange(m)
    edges = [Edge(0, 1, np.eye(4), idx, idx), Edge(1, 2, np.eye(4), idx, idx[::-1])]

    def fun(v):
        return np.concatenate(residuals(unpack_poses(v, n)[0], edges, feats, Ks))

    J = jacobian(*unpack_poses(x, n), edges, feats, Ks)
    eps = 1e-6
    J_num = np.stack(
        [(fun(x + eps * np.eye(len(x))[i]) - fun(x - eps * np.eye(len(x))[i])) / (2 * eps)
         for i in range(len(x))], axis=1,
    )  # fmt: skip
    assert J.shape == J_num.shape == (fun(x).size, 12)
    np.testing.assert_allclose(J, J_num, rtol=1e-5, atol=1e-5 * np.abs(J_num).max())
