"""``triangulang bench-locate``: per-stage latency of whole localization queries.

Renders the default scene's fixed cameras (4 views at the scene's resolution), then times, for
each geometry provider, a first query on a fresh capture (geometry + image encoder + text +
decoder + instances + selection) and a second query on the same capture (cached features: text
+ decoder + instances + selection). Prints medians of what it measured.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

QUERIES = (
    "the red mug",
    "the leftmost object",
    "the cube left of the ball",
    "the purple giraffe",
    "the crimson cup",  # words the backbone was not trained on: through the lexicon
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default=None, help="scene YAML (default: packaged tabletop)")
    p.add_argument("--geometry", nargs="+", default=["calibrated", "posefree"])
    p.add_argument("--runs", type=int, default=5, help="fresh captures per provider")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", default=None, help="also write the numbers here")


def _median_ms(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if key in r]
    return 1000.0 * statistics.median(vals) if vals else None


def run(args: argparse.Namespace) -> int:
    import numpy as np
    import torch

    from perception.capture import Capture, View
    from perception.geometry import GeometryError
    from perception.localizer import Localizer, LocalizerConfig
    from sim.world import World

    torch.set_num_threads(args.threads)
    with World(args.scene, seed=0) as world:
        views = world.render(world.fixed_camera_names)
    load = os.getloadavg()[0]
    print(f"{len(views)} views {views[0].rgb.shape[1]}x{views[0].rgb.shape[0]}, "
          f"{args.threads} threads, load average {load:.2f}")  # fmt: skip
    report = {"views": len(views), "threads": args.threads, "load_avg": load, "providers": {}}
    stages = ("geometry", "image_encoder", "positions", "text", "decoder", "instances",
              "selection", "total")  # fmt: skip
    for geo in args.geometry:
        loc = Localizer.from_config(LocalizerConfig(geometry=geo))
        first, second, failures = [], [], []
        for r in range(args.runs + 1):
            # a fresh capture each run (a small pixel offset defeats every cache)
            caps = Capture(
                tuple(
                    View(v.name, np.clip(v.rgb.astype(int) + r, 0, 255).astype(np.uint8),
                         v.depth_m, v.K, None if geo == "posefree" else v.T_world_cam)
                    for v in views
                )
            )  # fmt: skip
            try:
                a = loc.locate(caps, QUERIES[0])
                b = loc.locate(caps, QUERIES[1 + r % (len(QUERIES) - 1)])
            except GeometryError as e:  # reported, not fatal: a benchmark counts failures
                failures.append(str(e))
                continue
            if r == 0:
                continue  # warm-up: first-call allocations, text encoder load
            first.append(a.timings_s)
            second.append(b.timings_s)
        rows = {s: (_median_ms(first, s), _median_ms(second, s)) for s in stages}
        report["providers"][geo] = {
            s: {"first_ms": f, "second_ms": g} for s, (f, g) in rows.items()
        }
        report["providers"][geo]["failures"] = failures
        print(f"\n{geo}: median over {len(first)} captures [ms], {len(failures)} failed")
        for f in failures[:3]:
            print(f"  failure: {f}")
        print(f"  {'stage':<14}{'first query':>12}{'second query':>14}")
        for s, (f, g) in rows.items():
            fs = "-" if f is None else f"{f:.1f}"
            gs = "-" if g is None else f"{g:.1f}"
            print(f"  {s:<14}{fs:>12}{gs:>14}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)
    return 0
