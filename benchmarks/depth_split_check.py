"""How ``perception.proposals.split_by_depth`` treats true object masks of the val scenes (rig
views): a single object's mask should stay whole, and the union of two objects that touch in
the image should come apart into the two objects.

For every object with >= 30 visible pixels in a view: split its GT mask (share kept whole, by
class). For every pair of objects whose GT masks touch (8-connected) in a view: split their
union (share cut into exactly two pieces, each overlapping one object with IoU >= 0.8).
``--noise``: the views' depth through the D435 sensor model first (sim/sensor.py, seeded by
scene and view): noise growing with z^2, flying pixels on edges, holes. ``--free-space``:
the points the other rig views see through dropped first, as the Localizer does.

    .venv/bin/python benchmarks/depth_split_check.py [--scenes 40] [--noise] [--free-space]
"""

from __future__ import annotations

import argparse
import collections
from itertools import islice

import numpy as np

from perception.geometry.base import unproject
from perception.geometry.free_space import seen_through
from perception.proposals import split_by_depth
from perception.training.data import ShardStore
from perception.training.eval_query import RIG_VIEWS
from sim.sensor import DepthNoise, noisy_depth


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/val")
    ap.add_argument("--scenes", type=int, default=40)
    ap.add_argument("--noise", action="store_true", help="the D435 depth model on every view")
    ap.add_argument("--free-space", action="store_true",
                    help="drop the points other rig views see through first")  # fmt: skip
    args = ap.parse_args()
    import cv2

    whole, total = collections.Counter(), collections.Counter()
    pairs = parted = 0
    for i, sc in enumerate(islice(ShardStore(args.data).iter_scenes(), args.scenes)):
        views = list(RIG_VIEWS)
        depth = np.stack([sc.depth_m[v] for v in views]).astype(np.float32)
        if args.noise:
            for k, v in enumerate(views):
                z = np.nan_to_num(depth[k], nan=0.0)
                rng = np.random.default_rng([i, v])
                depth[k] = noisy_depth(z, sc.rgb[v], float(sc.K[v, 0, 0]), DepthNoise(), rng)
        depth[~(depth > 0)] = np.nan
        K, T = sc.K[views], sc.T_world_cam[views]
        Ps = unproject(depth, K, T)
        oks = np.isfinite(Ps).all(-1)
        Ps = np.nan_to_num(Ps)
        if args.free_space:  # as the Localizer reads a capture
            oks &= ~seen_through(Ps, oks, K, T)
        for n_v, v in enumerate(views):
            P, ok = Ps[n_v], oks[n_v]
            masks = [sc.mask[v] == j + 1 for j in range(len(sc.objects.cls))]
            for j, m in enumerate(masks):
                if m.sum() < 30:
                    continue
                c = sc.objects.cls[j]
                total[c] += 1
                whole[c] += len(split_by_depth(m, P, ok)) == 1
            grown = [cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0 for m in masks]
            for a in range(len(masks)):
                for b in range(a + 1, len(masks)):
                    if (
                        masks[a].sum() < 30
                        or masks[b].sum() < 30
                        or not (grown[a] & masks[b]).any()
                    ):
                        continue
                    pairs += 1
                    pieces = split_by_depth(masks[a] | masks[b], P, ok)
                    if len(pieces) == 2:
                        best = sorted(max(_iou(p, masks[k]) for p in pieces) for k in (a, b))
                        parted += best[0] >= 0.8
    for c in sorted(total):
        print(f"{c:7s} single-object masks kept whole: {whole[c]}/{total[c]}")
    n, w = sum(total.values()), sum(whole.values())
    print(f"all     kept whole: {w}/{n} ({100 * w / n:.1f}%)")
    share = 100 * parted / max(1, pairs)
    print(f"touching pairs cut into their two objects: {parted}/{pairs} ({share:.1f}%)")


if __name__ == "__main__":
    main()
