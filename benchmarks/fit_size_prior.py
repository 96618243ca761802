"""Fit the class competition's size prior on TRAINING-range scenes, and write it into a backbone
checkpoint (perception/size_prior.py).

For each scene (fixed rig, seeds from 72,100: apart from every benchmark's) and world, every
trained class word is asked once through the Localizer (without the size prior); each
candidate instance within 3 cm of a true object's centre gives a sample (its measured extent,
its class scores, the object's class), one per instance. Per class a Gaussian over the log
extents is fitted, and the weight is chosen on a grid by a two-fold cross-validation over
scenes (fit on the even seeds, score the odd ones, and back). What the competition must do is
keep a true target (its own class's adjusted score within the Localizer's margin, 0.05, of
the best other class's) and drop a lookalike (an instance asked for by another class word
whose raw score on it is >= 0.5). Chosen: the largest weight at which no class of any world
(with >= 20 samples) keeps fewer of its true targets than without the prior, less
``MAX_LOSS``. Printed per weight and world: targets kept, lookalikes dropped, and instances
whose best adjusted class is their own. (A first rule, the best mean of that last share,
chose 0.1 and cost in-distribution balls to the apple: development episodes 97 -> 92%.)

Then the gate (``SizePrior.max_z``: an instance whose size feature lies more than max_z
standard deviations above its class mean is no instance of it), at the chosen weight and by
the same cross-validation: the smallest max_z of ``GATE_GRID`` at which no class of any world
(with >= 20 samples) loses more than ``MAX_LOSS`` of the true targets the competition keeps.
Printed per max_z and world: targets lost, and the lookalikes the competition kept that the
gate drops. ``--write`` stores the gate only with ``--gate``: on development episodes it
changed 5 of 500 (3 won, 2 lost), so the shipped prior has none.

    MUJOCO_GL=egl python benchmarks/fit_size_prior.py --worlds all none --scenes 160 80 \\
        [--checkpoint perception/checkpoints/sim_backbone.pt] [--write]
"""

from __future__ import annotations

import argparse
import math
import pickle
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch
from fit_class_margin import MATCH_M, _shifted, with_class_maps

from perception.competition import class_margin, instance_class_scores
from perception.localizer import DEFAULT_BACKBONE_CKPT, Localizer, LocalizerConfig
from perception.size_prior import fit_size_prior
from sim.shift import parse_axes

GRID = (0.0, 0.01, 0.02, 0.03, 0.05, 0.1, 0.2, 0.3)
GATE_GRID = (2.0, 2.5, 3.0, 3.5, 4.0, 5.0, 6.0, math.inf)
MAX_LOSS = 0.02  # the share of its true targets a class may lose to the prior
MARGIN = LocalizerConfig().class_margin  # the Localizer's, for fixed cameras
MIN_CLASS = 20


def samples(loc: Localizer, world: str, n: int, seed: int = 72_100) -> list[dict]:
    """One sample per matched candidate instance: scene, world, extent, scores, true class."""
    classes = loc.words.classes
    out, seen = [], set()
    shifted = _shifted(n, parse_axes([world]), seed=seed)
    for k, (cap, centers, cls, maps) in enumerate(with_class_maps(loc, shifted, classes)):
        for c in classes:
            prop = loc.propose(cap, c)
            for inst in prop.instances:
                d = np.linalg.norm(centers - inst.center_m, axis=1)
                j = int(np.argmin(d))
                key = (k, tuple(np.round(inst.center_m, 2)))
                if d[j] > MATCH_M or cls[j] not in classes or key in seen:
                    continue
                seen.add(key)
                scores = instance_class_scores(inst, prop.probs, maps, 0.5)
                extent = np.asarray(inst.extent_m, float)
                out.append({"scene": seed + k, "world": world, "true": cls[j],
                            "extent": extent, "scores": scores})  # fmt: skip
    return out


def score_fold(rows: list[dict], prior) -> dict:
    """kept: class -> [bool] true targets kept; dropped: [bool] lookalikes dropped; named:
    [bool] best adjusted class is the true one."""
    kept, dropped, named = defaultdict(list), [], []
    for r in rows:
        s = prior.adjust(r["scores"], r["extent"])
        t = r["true"]
        kept[t].append(class_margin(s, t) >= -MARGIN)
        named.append(max(s, key=s.get) == t)
        lookalikes = [c for c, v in r["scores"].items() if c != t and v >= 0.5]
        dropped += [class_margin(s, c) < -MARGIN for c in lookalikes]
    return {"kept": kept, "dropped": dropped, "named": named}


def cross_validate(rows: list[dict], worlds: list[str]) -> dict[float, dict[str, dict]]:
    """weight -> world -> the pooled ``score_fold`` of both folds."""
    res = {}
    for w in GRID:
        res[w] = {}
        for world in worlds:
            agg = {"kept": defaultdict(list), "dropped": [], "named": []}
            for fit_parity in (0, 1):
                train = [r for r in rows if r["scene"] % 2 == fit_parity]
                test = [r for r in rows if r["scene"] % 2 != fit_parity and r["world"] == world]
                got = score_fold(test, fit_size_prior([(r["extent"], r["true"]) for r in train], w))
                for c, v in got["kept"].items():
                    agg["kept"][c] += v
                agg["dropped"] += got["dropped"]
                agg["named"] += got["named"]
            res[w][world] = agg
    return res


def holds(res: dict, w: float) -> bool:
    """No class of any world keeps MAX_LOSS fewer of its true targets at w than at 0."""
    for world, agg in res[w].items():
        for c, v in agg["kept"].items():
            if len(v) >= MIN_CLASS and np.mean(v) < np.mean(res[0.0][world]["kept"][c]) - MAX_LOSS:
                return False
    return True


def cross_validate_gate(rows: list[dict], worlds: list[str], weight: float) -> dict:
    """max_z -> world -> {"lost": class -> [bool] kept true targets the gate drops,
    "dropped": [bool] kept lookalikes (raw score >= 0.5) it drops}, both folds pooled."""
    res = {z: {w: {"lost": defaultdict(list), "dropped": []} for w in worlds} for z in GATE_GRID}
    for fit_parity in (0, 1):
        train = [(r["extent"], r["true"]) for r in rows if r["scene"] % 2 == fit_parity]
        prior = fit_size_prior(train, weight)
        for r in rows:
            if r["scene"] % 2 == fit_parity or r["world"] not in worlds:
                continue
            s = prior.adjust(r["scores"], r["extent"])
            for c, v in r["scores"].items():
                is_true = c == r["true"]
                if (not is_true and v < 0.5) or class_margin(s, c) < -MARGIN:
                    continue  # not a candidate of c, or the competition drops it already
                excess = prior.excess(r["extent"], c)
                for z in GATE_GRID:
                    drop = excess > z  # SizePrior.too_large at max_z = z
                    agg = res[z][r["world"]]
                    if is_true:
                        agg["lost"][c].append(drop)
                    else:
                        agg["dropped"].append(drop)
    return res


def gate_holds(res: dict, z: float) -> bool:
    """No class of any world loses more than MAX_LOSS of its kept true targets to the gate."""
    return all(np.mean(v) <= MAX_LOSS for agg in res[z].values()
               for v in agg["lost"].values() if len(v) >= MIN_CLASS)  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--worlds", nargs="+", default=["all", "none"])
    ap.add_argument("--scenes", nargs="+", type=int, default=[160, 80])
    ap.add_argument("--checkpoint", default=str(DEFAULT_BACKBONE_CKPT))
    ap.add_argument("--write", action="store_true", help="store the prior in --checkpoint")
    ap.add_argument("--gate", action="store_true",
                    help="also store the chosen gate (max_z); without it none (measured on "
                         "development episodes: no gain, so not shipped)")  # fmt: skip
    ap.add_argument("--samples", help="a pickle of the samples: read if it exists, else written")
    args = ap.parse_args()
    if len(args.scenes) != len(args.worlds):
        raise SystemExit("error: give one --scenes count per --worlds entry")
    if not Path(args.checkpoint).is_file():
        raise SystemExit(f"error: no checkpoint {args.checkpoint}")
    cache = Path(args.samples) if args.samples else None
    if cache is not None and cache.is_file():
        rows = pickle.loads(cache.read_bytes())
    else:
        cfg = LocalizerConfig(backbone_weights=args.checkpoint, size_prior=False)
        loc = Localizer.from_config(cfg)
        rows = [r for w, n in zip(args.worlds, args.scenes, strict=True)
                for r in samples(loc, w, n)]  # fmt: skip
        if cache is not None:
            cache.write_bytes(pickle.dumps(rows))
    print(f"{len(rows)} matched instances: " + ", ".join(
        f"{w} {sum(r['world'] == w for r in rows)}" for w in args.worlds))  # fmt: skip
    res = cross_validate(rows, args.worlds)
    print("weight  world  targets kept  lookalikes dropped  named  holds")
    for w, by_world in res.items():
        for world, agg in by_world.items():
            kept = np.mean([x for v in agg["kept"].values() for x in v])
            dropped, named = np.mean(agg["dropped"]), np.mean(agg["named"])
            print(f"{w:6.2f}  {world:5s}  {100 * kept:11.1f}%  {100 * dropped:17.1f}%"
                  f"  {100 * named:4.1f}%  {holds(res, w)}")  # fmt: skip
    best = max(w for w in GRID if holds(res, w))
    gates = cross_validate_gate(rows, args.worlds, best)
    print(f"at weight {best}: max_z  world  targets lost  kept lookalikes dropped  holds")
    for z, by_world in gates.items():
        for world, agg in by_world.items():
            lost = np.mean([x for v in agg["lost"].values() for x in v])
            dropped = np.mean(agg["dropped"])
            print(f"{z:5.1f}  {world:5s}  {100 * lost:11.1f}%  {100 * dropped:22.1f}%"
                  f"  {gate_holds(gates, z)}")  # fmt: skip
    max_z = min(z for z in GATE_GRID if gate_holds(gates, z))
    stored = max_z if args.gate else math.inf
    prior = fit_size_prior([(r["extent"], r["true"]) for r in rows], best, max_z=stored)
    print(f"chosen weight {best}, max_z {max_z} ({'stored' if args.gate else 'not stored'}); "
          "per class (height, long, short) [cm]:")  # fmt: skip
    for c in prior.mean:
        print(f"  {c:10s} " + " ".join(f"{100 * np.exp(m):5.1f}" for m in prior.mean[c]))
    if args.write:
        blob = torch.load(args.checkpoint, map_location="cpu", weights_only=True)
        blob["size_prior"] = prior.to_dict()
        torch.save(blob, args.checkpoint)
        print(f"wrote size_prior into {args.checkpoint}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
