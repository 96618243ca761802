"""``triangulang bench-sim``: render speed, physics speed and geometry checks
(library: sim/bench_sim.py).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from sim.bench_sim import (
    ball_projection_errors,
    determinism,
    measure_physics,
    measure_render,
    object_surface_errors,
    probe_scene,
)


def add_arguments(parser) -> None:
    parser.add_argument("--scene", default=None, help="scene file (default: scenes/tabletop.yaml)")
    parser.add_argument("--json", default=None, help="also write the results to this JSON file")
    parser.add_argument("--seconds", type=float, default=1.5, help="time per render measurement")


def run(args) -> int:
    from sim.scene import default_scene_path
    from sim.world import World

    res: dict = {"load_avg_1min": os.getloadavg()[0], "cpus": os.cpu_count()}
    print(
        f"machine: {res['cpus']} CPUs, load average {res['load_avg_1min']:.2f} (other users "
        "slow every wall-clock figure below)"
    )
    with World(args.scene) as w:
        n_obj = len(w.objects)
        for px in (128, 256):
            wall, cpu = measure_render(w, px, px, args.seconds)
            res[f"views_per_s_{px}"], res[f"views_per_cpu_s_{px}"] = wall, cpu
            print(
                f"render RGB+depth+mask {px}x{px}: {wall:.0f} views/s wall clock, "
                f"{cpu:.0f} views per CPU second ({len(w.camera_names)} cameras)"
            )
        res["physics_rtf"], res["physics_rtf_cpu"] = measure_physics(w)
        print(
            f"physics: {res['physics_rtf']:.1f}x real time wall clock, "
            f"{res['physics_rtf_cpu']:.1f}x per CPU second (robot={w.has_robot}, "
            f"{n_obj} objects, dt={w.model.opt.timestep} s)"
        )
        errs = []
        for v in w.render(width=256, height=256):
            errs += [e for e in object_surface_errors(w, v).values()]
    means = np.array([e[0] for e in errs])
    res["surface_mean_m"] = float(np.mean(means))
    res["surface_worst_object_mean_m"] = float(np.max(means))
    res["surface_max_m"] = float(max(e[1] for e in errs))
    print(
        f"unprojection -> surface: mean {1e3 * res['surface_mean_m']:.3f} mm, worst object mean "
        f"{1e3 * res['surface_worst_object_mean_m']:.3f} mm, max {1e3 * res['surface_max_m']:.3f}"
        f" mm ({len(errs)} object-views, 256 px)"
    )
    with World(probe_scene()) as w:
        pe = ball_projection_errors(w, w.render(width=256, height=256))
    res["projection_px_mean"], res["projection_px_max"] = float(np.mean(pe)), float(np.max(pe))
    print(
        f"projection of ball centres vs drawn silhouette: mean {res['projection_px_mean']:.3f}"
        f" px, max {res['projection_px_max']:.3f} px ({len(pe)} ball-views, 256 px)"
    )
    rnd = Path(str(default_scene_path())).with_name("tabletop_random.yaml")
    same, differ = determinism(rnd if rnd.exists() else args.scene, seed=7)
    res["deterministic"], res["seed_changes_images"] = same, differ
    print(f"determinism: same seed bit-identical={same}, other seed differs={differ}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=1))
    ok = res["surface_worst_object_mean_m"] < 1e-3 and res["projection_px_max"] < 0.5 and same
    return 0 if ok else 1
