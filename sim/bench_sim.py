"""``triangulang bench-sim``: measure render speed, physics speed, geometry exactness, determinism.

Everything printed is measured on this machine when the command runs:
- views/s rendering RGB + depth + instance mask of the default scene's cameras at 128 and 256 px;
- the physics real-time factor with robot, gripper and 8 objects (no rendering);
- geometry: every object's masked pixels unprojected with depth, K and T_world_cam -> mean
  distance to that object's true (analytic) surface; and the projection of ball centres against
  the centre of the sphere's drawn silhouette (exact perspective ellipse centre) [px];
- determinism: two worlds built from one scene file and seed give bit-identical images.
"""

from __future__ import annotations

import math
import time

import numpy as np

from sim.cameras import RenderedView, project, unproject
from sim.objects import surface_distance


def object_surface_errors(world, view: RenderedView, min_px: int = 5) -> dict[str, tuple]:
    """name -> (mean, max distance [m], pixel count) of unprojected masked pixels to the surface."""
    mask = world.instance_mask(view)
    out = {}
    for oid, name in world.id_to_name.items():
        vv, uu = np.nonzero((mask == oid) & (view.depth_m > 0))
        if len(uu) < min_px:
            continue
        p = unproject(view.K, view.T_world_cam, np.stack([uu, vv], 1), view.depth_m[vv, uu])
        best = np.full(len(p), np.inf)
        for g, gid in zip(world._obj_geoms[name], world._obj_geom_ids[name], strict=True):
            R = world.data.geom_xmat[gid].reshape(3, 3)
            local = (p - world.data.geom_xpos[gid]) @ R
            best = np.minimum(best, np.abs(surface_distance(g.kind, np.asarray(g.size), local)))
        out[name] = (float(best.mean()), float(best.max()), len(p))
    return out


def sphere_silhouette_center(
    K: np.ndarray, T_world_cam: np.ndarray, c_world: np.ndarray, r_m: float
) -> np.ndarray:
    """Pixel (2,) of the centre of a sphere's perspective silhouette (an ellipse)."""
    T_cam_world = np.linalg.inv(T_world_cam)
    c = T_cam_world[:3, :3] @ c_world + T_cam_world[:3, 3]
    theta = math.atan2(math.hypot(c[0], c[1]), c[2])
    alpha = math.asin(r_m / np.linalg.norm(c))
    rho = 0.5 * (math.tan(theta - alpha) + math.tan(theta + alpha))
    radial = c[:2] / max(np.linalg.norm(c[:2]), 1e-12)
    return np.array([K[0, 2] + K[0, 0] * rho * radial[0], K[1, 2] + K[1, 1] * rho * radial[1]])


def ball_projection_errors(world, views) -> list[float]:
    """|mask centroid - expected silhouette centre| [px] for every fully visible ball, every view.

    Also checks the plain projection of the centre lies inside the mask."""
    errs = []
    for v in views:
        mask = world.instance_mask(v)
        h, w = mask.shape
        for oid, name in world.id_to_name.items():
            st = world.object_state(name)
            if st.cls != "ball":
                continue
            vv, uu = np.nonzero(mask == oid)
            if (
                len(uu) < 20
                or uu.min() == 0
                or vv.min() == 0
                or uu.max() == w - 1
                or vv.max() == h - 1
            ):
                continue
            r = 0.5 * float(st.size_m[0])
            exp = sphere_silhouette_center(v.K, v.T_world_cam, st.center_world, r)
            plain = project(v.K, v.T_world_cam, st.center_world[None])[0]
            if mask[int(round(plain[1])), int(round(plain[0]))] != oid:
                errs.append(float("inf"))
                continue
            errs.append(float(np.hypot(uu.mean() - exp[0], vv.mean() - exp[1])))
    return errs


def probe_scene():
    """Six balls spread over the pickable area, no robot: nothing occludes them."""
    from sim.scene import ObjectSpec
    from sim.scene_yaml import load_scene

    cfg = load_scene()
    xy = [(0.45, 0.3), (0.45, -0.3), (0.65, 0.0), (0.85, 0.3), (0.85, -0.3), (0.62, 0.25)]
    objs = tuple(ObjectSpec(f"ball_{i}", "ball", "red", p) for i, p in enumerate(xy))
    import dataclasses

    return dataclasses.replace(cfg, objects=objs, robot=False)


def measure_render(world, width: int, height: int, min_s: float = 1.5) -> tuple[float, float]:
    """(views per wall-clock second, views per CPU second of this process) rendering RGB +
    depth + instance mask of every rig camera at width x height. The CPU figure counts
    llvmpipe's threads too, so it ignores other users' load and is a lower bound of the
    wall-clock rate on idle cores."""
    names = world.camera_names
    world.render(names, width, height)  # warm-up (GL buffers)
    n, t0, c0 = 0, time.perf_counter(), time.process_time()
    while time.perf_counter() - t0 < min_s:
        for v in world.render(names, width, height):
            world.instance_mask(v)
            n += 1
    return n / (time.perf_counter() - t0), n / (time.process_time() - c0)


def measure_physics(world, sim_s: float = 4.0) -> tuple[float, float]:
    """Real-time factors (wall clock, CPU time of this process) stepping the world for sim_s
    [s] while the gripper opens and closes. The CPU-time figure ignores other users' load."""
    n = int(sim_s / world.model.opt.timestep)
    t0, c0 = time.perf_counter(), time.process_time()
    for k in range(0, n, 250):
        if world.has_robot:
            world.set_gripper(0.02 if (k // 250) % 2 else 0.085)
        world.step(min(250, n - k))
    return sim_s / (time.perf_counter() - t0), sim_s / (time.process_time() - c0)


def determinism(scene_path, seed: int) -> tuple[bool, bool]:
    """(same seed -> bit-identical images, different seed -> different images)."""
    from sim.world import World

    def shots(s):
        with World(scene_path, seed=s) as w:
            w.step(100)
            return [(v.rgb, v.depth_m, v.geom_id) for v in w.render()]

    a, b, c = shots(seed), shots(seed), shots(seed + 1)
    same = all(
        all(np.array_equal(x, y) for x, y in zip(p, q, strict=True))
        for p, q in zip(a, b, strict=True)
    )
    differ = any(not np.array_equal(p[0], q[0]) for p, q in zip(a, c, strict=True))
    return same, differ
