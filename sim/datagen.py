"""``triangulang datagen``: multi-view training samples in compressed, resumable shards.

Scene i (0-based) is built from the scene file with seed ``S + i`` (sampled objects, default
``scenes/tabletop_random.yaml``) and rendered from V views: the rig's fixed cameras first (at most
V of them, in rig order), then ``V - n_fixed`` random viewpoints 0.55-0.95 m from a random table
point in the pickable area, 25-80 deg elevation, any azimuth, fovy 45-65 deg, looking at it.
``--viewpoints wrist`` draws every view the way a wrist camera sees the table instead (no rig
camera; 0.28-0.70 m, 35-85 deg elevation, fovy 40-75 deg: the wrist scan's 0.55 m and the
look-again's 0.36 m, a D435's 42 deg and the sim wrist camera's 75 deg).
Everything about scene i depends only on ``S + i``: reruns are bit-identical. ``--shift AXIS``
draws the scenes from a shifted world (sim/shift.py, with seed ``S + i``); with the ``noise`` or
``calibration`` axes the stored images, depth and camera parameters are what the modelled sensor
reports (masks and object truth stay exact).

Layout of ``--out DIR``:
- ``manifest.json``: the generation parameters (a resumed run must match them) and shard list.
- ``shard_{k:05d}.npz`` (``np.savez_compressed``; written to a tmp file, then renamed, so a
  shard file is always complete; a rerun skips the shards that exist). Scenes k*B .. k*B+B-1.
  With S scenes in the shard, V views, H x W pixels and O = MAX_OBJECTS:
  - ``rgb`` uint8 (S, V, H, W, 3)
  - ``depth_u16`` uint16 (S, V, H, W): z-depth = depth_u16 * ``depth_scale_m`` (1e-4 m); 0 = none
  - ``mask`` uint8 (S, V, H, W): 0 background (table, robot, floor); j = object j (1-based)
  - ``K`` float32 (S, V, 3, 3); ``T_world_cam`` float64 (S, V, 4, 4) (OpenCV camera frame)
  - ``view_names`` str (V,); ``seeds`` int64 (S,) (``skipped_seeds``: scenes MuJoCo could not
    simulate, recorded and left out); ``n_objects`` int32 (S,)
  - ``obj_class``, ``obj_color`` int16 (S, O): indices into ``classes`` / ``colors`` (-1 = pad)
  - ``obj_center_world``, ``obj_aabb_min_world``, ``obj_aabb_max_world``, ``obj_size_m``,
    ``obj_pos_world`` float32 (S, O, 3); ``obj_quat_wxyz`` float32 (S, O, 4) (NaN = pad) [m]
  - ``objects_json`` str (S,): per scene, the JSON list of ObjectState.to_json() (names too)
  - ``classes``, ``colors`` str: the vocabulary order used by the index arrays
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sim.executors import map_unordered

MAX_OBJECTS = 20
DEPTH_SCALE_M = 1e-4
FORMAT_VERSION = 1
MAX_VIEW_TRIES = 10
MAX_ROBOT_FRACTION = 0.25


class Viewpoints(NamedTuple):
    """How a scene's views are drawn: rig (the scene's fixed cameras first), then random
    viewpoints dist_m [m] from a table point, elev_deg above the table, fovy_deg [deg]."""

    rig: bool
    dist_m: tuple[float, float]
    elev_deg: tuple[float, float]
    fovy_deg: tuple[float, float]


VIEWPOINTS = {
    "default": Viewpoints(True, (0.55, 0.95), (25.0, 80.0), (45.0, 65.0)),
    "wrist": Viewpoints(False, (0.28, 0.70), (35.0, 85.0), (40.0, 75.0)),
}


def _scene_views(
    world, rng: np.random.Generator, n_views: int, vp: Viewpoints = VIEWPOINTS["default"]
):
    """Rendered views of one scene: fixed rig cameras (when vp.rig), then random viewpoints."""
    from sim.cameras import look_at_rotation, random_view_pose
    from sim.scene import PICK_X_M, PICK_Y_M

    w, h = world.config.render.width, world.config.render.height
    fixed = world.fixed_camera_names[:n_views] if vp.rig else []
    views = list(world.render(fixed, w, h))
    for k in range(n_views - len(fixed)):
        for _try in range(MAX_VIEW_TRIES):
            p, target = random_view_pose(
                rng,
                (PICK_X_M[0] + 0.05, PICK_Y_M[0] + 0.1),
                (PICK_X_M[1] - 0.05, PICK_Y_M[1] - 0.1),
                dist_m=vp.dist_m,
                elev_deg=vp.elev_deg,
            )
            T = np.eye(4)
            T[:3, :3] = look_at_rotation(p, target)
            T[:3, 3] = p
            v = world.render_pose(f"rand{k}", T, float(rng.uniform(*vp.fovy_deg)), w, h)
            # a viewpoint inside or right behind the arm sees mostly robot: draw another
            robot_px = world.robot_geom_mask[np.clip(v.geom_id, 0, None)] & (v.geom_id >= 0)
            if robot_px.mean() < MAX_ROBOT_FRACTION:
                break
        views.append(v)
    return views


def class_order(vocab) -> list[str]:
    """The index order of ``obj_class``: the trained classes sorted, then the others sorted
    (so the trained classes keep the indices they always had)."""
    return [*vocab.of_kind("base"), *vocab.of_kind("novel", "distractor")]


def render_scene(scene_path: str | None, seed: int, n_views: int, shift=(),
                 viewpoints: str = "default") -> dict:  # fmt: skip
    """One scene's arrays (no leading scene axis)."""
    from sim.objects import load_vocabulary
    from sim.scene_yaml import load_scene
    from sim.shift import shift_objects, shift_scene
    from sim.world import World

    vocab = load_vocabulary()
    classes, colors = class_order(vocab), sorted(vocab.colors)
    scene = scene_path
    if shift:
        cfg = load_scene(scene_path)
        scene = shift_scene(cfg.with_objects(shift_objects(cfg, shift, seed, vocab)), shift, seed)
    with World(scene, seed=seed) as world:
        rng = np.random.default_rng([seed, 0x5EED])
        rendered = _scene_views(world, rng, n_views, VIEWPOINTS[viewpoints])
        views = [world.sensed(v) for v in rendered]  # exact unless the scene has a sensor
        states = world.object_states()
        if len(states) > MAX_OBJECTS:
            raise ValueError(f"scene seed {seed}: {len(states)} objects > {MAX_OBJECTS}")
        o = {
            k: np.full((MAX_OBJECTS, 3), np.nan, np.float32)
            for k in (
                "obj_center_world",
                "obj_aabb_min_world",
                "obj_aabb_max_world",
                "obj_size_m",
                "obj_pos_world",
            )
        }
        o["obj_quat_wxyz"] = np.full((MAX_OBJECTS, 4), np.nan, np.float32)
        o["obj_class"] = np.full(MAX_OBJECTS, -1, np.int16)
        o["obj_color"] = np.full(MAX_OBJECTS, -1, np.int16)
        for j, s in enumerate(states):
            o["obj_center_world"][j], o["obj_size_m"][j] = s.center_world, s.size_m
            o["obj_aabb_min_world"][j], o["obj_aabb_max_world"][j] = (
                s.aabb_min_world,
                s.aabb_max_world,
            )
            o["obj_pos_world"][j], o["obj_quat_wxyz"][j] = s.pos_world, s.quat_wxyz
            o["obj_class"][j], o["obj_color"][j] = classes.index(s.cls), colors.index(s.color)
        depth = np.stack([v.depth_m for v in views])
        return {
            "rgb": np.stack([v.rgb for v in views]),
            "depth_u16": np.clip(np.round(depth / DEPTH_SCALE_M), 0, 65535).astype(np.uint16),
            "mask": np.stack([world.instance_mask(v) for v in rendered]).astype(np.uint8),
            "K": np.stack([v.K for v in views]).astype(np.float32),
            "T_world_cam": np.stack([v.T_world_cam for v in views]),
            "view_names": np.array([v.name for v in views]),
            "n_objects": np.int32(len(states)),
            "objects_json": json.dumps([s.to_json() for s in states]),
            **o,
        }


def shard_path(out: Path, k: int) -> Path:
    return out / f"shard_{k:05d}.npz"


def write_shard(out: Path, k: int, scene_path: str | None, seeds: list[int], n_views: int,
                progress=None, shift=(), viewpoints: str = "default") -> Path:  # fmt: skip
    """Render the scenes of shard k and write it atomically (tmp file + rename)."""
    import mujoco

    from sim.objects import load_vocabulary

    per, kept, skipped = [], [], []
    for s in seeds:
        try:
            per.append(render_scene(scene_path, s, n_views, shift, viewpoints))
            kept.append(s)
        except mujoco.FatalError as e:
            # a rare sampled layout overflows MuJoCo's constraint arena: record it, go on
            skipped.append(s)
            print(f"datagen: scene seed {s} skipped ({str(e).splitlines()[0][:100]})")
        if progress is not None:
            progress(1)
    if not per:
        raise RuntimeError(f"shard {k}: every scene failed (seeds {seeds[0]}..{seeds[-1]})")
    arrays = {
        key: np.stack([p[key] for p in per])
        for key in per[0]
        if key not in ("view_names", "objects_json")
    }
    vocab = load_vocabulary()
    arrays.update(
        view_names=per[0]["view_names"],
        objects_json=np.array([p["objects_json"] for p in per]),
        seeds=np.array(kept, np.int64),
        skipped_seeds=np.array(skipped, np.int64),
        classes=np.array(class_order(vocab)),
        colors=np.array(sorted(vocab.colors)),
        depth_scale_m=np.float64(DEPTH_SCALE_M),
        format_version=np.int32(FORMAT_VERSION),
    )
    final = shard_path(out, k)
    tmp = final.with_name(f".{final.stem}.{os.getpid()}.tmp.npz")
    np.savez_compressed(tmp, **arrays)
    os.replace(tmp, final)
    return final


def _worker(job) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    out, k, scene_path, seeds, n_views, shift, viewpoints = job
    write_shard(Path(out), k, scene_path, seeds, n_views, shift=shift, viewpoints=viewpoints)
    return len(seeds)


def generate(
    out: str | Path,
    n_scenes: int,
    n_views: int,
    seed: int,
    scene: str | None = None,
    shard_size: int = 100,
    workers: int = 1,
    show_progress: bool = True,
    use_ray: bool = False,
    ray_address: str | None = None,
    shift: tuple[str, ...] = (),
    viewpoints: str = "default",
) -> list[Path]:
    """Write (or complete) a dataset; returns the shard paths. See the module docstring."""
    from tqdm import tqdm

    from sim.scene_yaml import load_scene

    if n_scenes < 1 or n_views < 1 or shard_size < 1 or workers < 1:
        raise ValueError("--scenes, --views, --shard-size and --workers must be >= 1")
    if viewpoints not in VIEWPOINTS:
        raise ValueError(f"--viewpoints {viewpoints!r}: one of {', '.join(VIEWPOINTS)}")
    scene_path = str(Path(scene).resolve()) if scene else str(_default_scene())
    load_scene(scene_path)  # fail early on a bad scene file
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    n_shards = math.ceil(n_scenes / shard_size)
    params = {
        "format_version": FORMAT_VERSION,
        "scene": scene_path,
        "scenes": n_scenes,
        "views": n_views,
        "seed": seed,
        "shard_size": shard_size,
    }
    if shift:  # absent for in-distribution data, so earlier manifests still resume
        params["shift"] = list(shift)
    if viewpoints != "default":  # likewise
        params["viewpoints"] = viewpoints
    man = out / "manifest.json"
    if man.exists():
        old = json.loads(man.read_text())
        keys = [*params, *(k for k in ("shift", "viewpoints") if k not in params)]
        diff = {k: (old.get(k), params.get(k)) for k in keys if old.get(k) != params.get(k)}
        if diff:
            raise ValueError(
                f"{man}: existing dataset was made with other parameters "
                f"(field: (old, new)) {diff}; use another --out"
            )
    shards = [shard_path(out, k).name for k in range(n_shards)]
    man.write_text(json.dumps({**params, "shards": shards}, indent=1))
    jobs = []
    for k in range(n_shards):
        if not shard_path(out, k).exists():
            seeds = [seed + i for i in range(k * shard_size, min(n_scenes, (k + 1) * shard_size))]
            jobs.append((str(out), k, scene_path, seeds, n_views, tuple(shift), viewpoints))
    todo = sum(len(j[3]) for j in jobs)
    bar = tqdm(total=n_scenes, initial=n_scenes - todo, unit="scene", disable=not show_progress)
    try:
        if workers == 1 and not use_ray:
            for job in jobs:
                write_shard(Path(job[0]), job[1], job[2], job[3], job[4], progress=bar.update,
                            shift=job[5], viewpoints=job[6])  # fmt: skip
        else:  # a shard per task: a process pool, or Ray tasks (sim.executors)
            for _, n in map_unordered(
                _worker, jobs, workers, ray_address=ray_address, use_ray=use_ray
            ):
                bar.update(n)
    finally:
        bar.close()
    return [out / s for s in shards]


def _default_scene() -> Path:
    from sim.scene import default_scene_path

    return default_scene_path().with_name("tabletop_random.yaml")
