"""Per-stage latency of whole localization queries (``triangulang bench-locate``).

Renders the default scene's fixed cameras (4 views at the scene's resolution), then times, for
each geometry provider, a first query on a fresh capture (geometry + image encoder + text +
decoder + instances + selection) and a second query on the same capture (cached features: text
+ decoder + instances + selection). Reports medians of what it measured.
"""

from __future__ import annotations

import os
import statistics

import numpy as np

from perception.capture import Capture, View
from perception.geometry import GeometryError
from perception.localizer import Localizer, LocalizerConfig
from sim.world import World

QUERIES = (
    "the red mug",
    "the leftmost object",
    "the cube left of the ball",
    "the purple giraffe",  # not understood: refused before perception
    "the crimson cup",  # words the backbone was not trained on: through the lexicon
)
STAGES = ("geometry", "image_encoder", "positions", "text", "decoder", "instances", "selection",
          "total")  # fmt: skip


def _median_ms(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if key in r]
    return 1000.0 * statistics.median(vals) if vals else None


def measure_locate(scene: str | None, geometries, runs: int, threads: int) -> dict:
    """{"views", "threads", "load_avg", "providers": {geometry: {stage: {"first_ms",
    "second_ms"}, "failures": [...], "captures": n}}}: medians over ``runs`` fresh captures
    (after one warm-up capture) of the first and the second query's stage times."""
    import torch

    torch.set_num_threads(threads)
    with World(scene, seed=0) as world:
        views = world.render(world.fixed_camera_names)
    report = {"views": len(views), "threads": threads, "load_avg": os.getloadavg()[0],
              "size": [views[0].rgb.shape[1], views[0].rgb.shape[0]], "providers": {}}  # fmt: skip
    for geo in geometries:
        loc = Localizer.from_config(LocalizerConfig(geometry=geo))
        first, second, failures = [], [], []
        for r in range(runs + 1):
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
                continue  # warm-up: first-call allocations
            first.append(a.timings_s)
            second.append(b.timings_s)
        prov = {s: {"first_ms": _median_ms(first, s), "second_ms": _median_ms(second, s)}
                for s in STAGES}  # fmt: skip
        report["providers"][geo] = {**prov, "failures": failures, "captures": len(first)}
    return report
