"""``triangulang bench-world``: what the shifted world costs and whether it holds still.

Measured on this machine when the command runs, over ``n`` scenes of ``--shift all`` drawn from
``seed`` (the benchmark's own seeds):
- views/s rendering a D435-like 640x480 RGB-D view (RGB + depth + instance mask), and with the
  sensor model of sim/sensor.py applied to it (depth and colour noise), wall clock and per CPU
  second;
- the physics real-time factor of the densest cluttered scene (14 objects when drawn), robot
  and gripper included, no rendering;
- stability: every object's largest displacement [m] over the second after settling, with
  no robot motion (the issue's bar: under 1 mm), and the MuJoCo warnings seen.
"""

from __future__ import annotations

import dataclasses
import time
from importlib import resources
from typing import NamedTuple

import numpy as np

from sim.bench_sim import measure_physics
from sim.cameras import CameraSpec
from sim.objects import load_vocabulary
from sim.scene_yaml import load_scene
from sim.sensor import ColorNoise, DepthNoise, SensorSpec, sense
from sim.shift import AXES, shift_objects, shift_scene
from sim.world import World


class Stability(NamedTuple):
    """scenes: how many; objects: objects in all; max_drift_m: the largest displacement of any
    object in the second after settling; worst: (scene seed, object) of it; stacked: objects
    resting on another; warnings: MuJoCo warning counts summed."""

    scenes: int
    objects: int
    max_drift_m: float
    worst: tuple
    stacked: int
    warnings: dict


def shifted_scenes(n: int, seed: int, axes=AXES):
    """n (seed, SceneConfig) of the shifted world, as the benchmark draws them."""
    base = load_scene(str(resources.files("scenes") / "tabletop_random.yaml"))
    vocab = load_vocabulary()
    for k in range(n):
        s = seed + k
        cfg = base.with_objects(shift_objects(base, axes, s, vocab))
        yield s, shift_scene(cfg, axes, s)


def stability(n: int, seed: int, hold_s: float = 1.0) -> Stability:
    worst, where, objects, stacked, warnings = 0.0, (), 0, 0, {}
    for s, cfg in shifted_scenes(n, seed, ("clutter", "shapes")):
        with World(cfg, seed=s) as w:
            p0 = {o.name: w.object_state(o.name).center_world.copy() for o in w.objects}
            every = max(1, int(round(0.01 / w.model.opt.timestep)))
            for _ in range(int(round(hold_s / 0.01))):
                w.step(every)
                for name, p in p0.items():
                    d = float(np.linalg.norm(w.object_state(name).center_world - p))
                    if d > worst:
                        worst, where = d, (s, name)
            objects += len(w.objects)
            stacked += sum(o.on is not None for o in w.objects)
            for k, v in w.warnings().items():
                warnings[k] = warnings.get(k, 0) + v
    return Stability(n, objects, worst, where, stacked, warnings)


def render_rates(n: int, seed: int, min_s: float = 1.0) -> dict:
    """Views/s at 640x480 without and with the sensor model, over n shifted scenes."""
    sensor = SensorSpec(DepthNoise(), ColorNoise())
    plain = [0, 0.0, 0.0]
    noisy = [0, 0.0, 0.0]
    for s, cfg in shifted_scenes(n, seed):
        cams = tuple(
            dataclasses.replace(c, width=640, height=480) if isinstance(c, CameraSpec) else c
            for c in cfg.cameras
        )
        with World(dataclasses.replace(cfg, cameras=cams), seed=s) as w:
            names = w.fixed_camera_names
            w.render(names)  # warm-up
            t0, c0, k = time.perf_counter(), time.process_time(), 0
            while time.perf_counter() - t0 < min_s:
                for v in w.render(names):
                    w.instance_mask(v)
                    k += 1
            plain[0] += k
            plain[1] += time.perf_counter() - t0
            plain[2] += time.process_time() - c0
            t0, c0, k = time.perf_counter(), time.process_time(), 0
            while time.perf_counter() - t0 < min_s:
                for v in w.render(names):
                    w.instance_mask(v)
                    sense(v.rgb, v.depth_m, v.K, v.T_world_cam, sensor, s, k, v.name)
                    k += 1
            noisy[0] += k
            noisy[1] += time.perf_counter() - t0
            noisy[2] += time.process_time() - c0
    return {
        "views_per_s_640x480": plain[0] / plain[1],
        "views_per_cpu_s_640x480": plain[0] / plain[2],
        "views_per_s_640x480_sensor": noisy[0] / noisy[1],
        "views_per_cpu_s_640x480_sensor": noisy[0] / noisy[2],
    }


def densest_physics(n: int, seed: int) -> dict:
    """Real-time factor of the scene with the most objects among n cluttered ones."""
    best = max(shifted_scenes(n, seed, ("clutter", "shapes")), key=lambda sc: len(sc[1].objects))
    with World(best[1], seed=best[0]) as w:
        wall, cpu = measure_physics(w)
        return {"objects": len(w.objects), "physics_rtf": wall, "physics_rtf_cpu": cpu}
