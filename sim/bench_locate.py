"""Per-stage latency of whole localization queries (``triangulang bench-locate``).

Renders the default scene's fixed cameras (4 views at the scene's resolution, or at
``width x height`` and then fitted to the backbone's trained size as the pick pipeline does),
then times, for each geometry provider, a first query on a fresh capture (fit + geometry +
image encoder + text + decoder + instances + selection) and each kind of later query on the
same capture (cached image features: text + decoder + instances + selection). A later query's
cost depends on how many phrases it asks the backbone for, so each kind is reported apart:
medians of what was measured.
"""

from __future__ import annotations

import os
import statistics
import time

import numpy as np

from manipulation.robot_body import body_capsules
from perception.capture import Capture, View
from perception.geometry import GeometryError
from perception.localizer import Localizer, LocalizerConfig
from sim.world import World

FIRST_QUERY = "the red mug"
LATER_QUERIES = (  # (kind, command): how many phrases the backbone is asked for
    ("one phrase", "the blue bottle"),
    ("lexicon", "the crimson cup"),  # words the backbone was not trained on
    ("relation", "the cube left of the ball"),  # two phrases
    ("refused", "the purple giraffe"),  # not understood: refused before perception
    ("every class", "the leftmost object"),  # a generic head: one phrase per trained class
)
STAGES = ("fit", "geometry", "image_encoder", "positions", "text", "decoder", "instances",
          "competition", "selection", "total")  # fmt: skip


def _median_ms(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if key in r]
    return 1000.0 * statistics.median(vals) if vals else None


def _capture(views, offset: int, posefree: bool, keep_out=()) -> Capture:
    """A fresh capture: a small pixel offset defeats every cache. keep_out: each view's (the
    arm's body, as the episodes' captures carry it)."""
    return Capture(
        tuple(
            View(v.name, np.clip(v.rgb.astype(int) + offset, 0, 255).astype(np.uint8),
                 v.depth_m, v.K, None if posefree else v.T_world_cam, keep_out)
            for v in views
        )
    )  # fmt: skip


def measure_locate(
    scene: str | None, geometries, runs: int, threads: int, size: tuple[int, int] | None = None
) -> dict:
    """{"views", "threads", "load_avg", "size", "fitted", "queries": {kind: command},
    "providers": {geometry: {"first": {stage: ms}, kind: {stage: ms}, ..., "failures": [...],
    "captures": n}}}: medians over ``runs`` fresh captures (after one warm-up capture) of the
    first query's and each later query's stage times. size: (width, height) to render at."""
    import torch

    torch.set_num_threads(threads)
    with World(scene, seed=0) as world:
        w, h = size if size is not None else (None, None)
        views = world.render(world.fixed_camera_names, width=w, height=h)
        keep_out = body_capsules(world.arm_q()) if world.has_robot else ()
    queries = {"first": FIRST_QUERY, **dict(LATER_QUERIES)}
    report = {"views": len(views), "threads": threads, "load_avg": os.getloadavg()[0],
              "size": [views[0].rgb.shape[1], views[0].rgb.shape[0]], "queries": queries,
              "providers": {}}  # fmt: skip
    for geo in geometries:
        loc = Localizer.from_config(LocalizerConfig(geometry=geo))
        rows: dict[str, list[dict]] = {kind: [] for kind in queries}
        failures = []
        for r in range(runs + 1):
            cap = _capture(views, r, geo == "posefree", keep_out)
            try:
                t0 = time.perf_counter()
                fitted = loc.fit_capture(cap)
                fit_s = time.perf_counter() - t0
                first = loc.locate(fitted, FIRST_QUERY).timings_s
                later = {k: loc.locate(fitted, q).timings_s for k, q in LATER_QUERIES}
            except GeometryError as e:  # reported, not fatal: a benchmark counts failures
                failures.append(str(e))
                continue
            report["fitted"] = list(fitted.views[0].hw[::-1])
            if r == 0:
                continue  # warm-up: first-call allocations
            rows["first"].append({**first, "fit": fit_s, "total": first["total"] + fit_s})
            for k, t in later.items():
                rows[k].append(t)
        prov = {kind: {s: _median_ms(rs, s) for s in STAGES} for kind, rs in rows.items()}
        report["providers"][geo] = {**prov, "failures": failures, "captures": len(rows["first"])}
    return report
