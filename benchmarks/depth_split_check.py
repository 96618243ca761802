"""How ``perception.proposals.split_by_depth`` treats true object masks of the val scenes (rig
views): a single object's mask should stay whole, and the union of two objects that touch in
the image should come apart into the two objects.

For every object with >= 30 visible pixels in a view: split its GT mask (share kept whole, by
class). For every pair of objects whose GT masks touch (8-connected) in a view: split their
union (share cut into exactly two pieces, each overlapping one object with IoU >= 0.8).

    .venv/bin/python benchmarks/depth_split_check.py [--scenes 40]
"""

from __future__ import annotations

import argparse
import collections
from itertools import islice

import numpy as np

from perception.geometry.base import unproject
from perception.proposals import split_by_depth
from perception.training.data import ShardStore
from perception.training.eval_query import RIG_VIEWS


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / max(1, (a | b).sum()))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/val")
    ap.add_argument("--scenes", type=int, default=40)
    args = ap.parse_args()
    import cv2

    whole, total = collections.Counter(), collections.Counter()
    pairs = parted = 0
    for sc in islice(ShardStore(args.data).iter_scenes(), args.scenes):
        for v in RIG_VIEWS:
            P = unproject(sc.depth_m[v : v + 1], sc.K[v : v + 1], sc.T_world_cam[v : v + 1])[0]
            ok = np.isfinite(P).all(-1) & (sc.depth_m[v] > 0)
            P = np.nan_to_num(P)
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
