"""Fit the wrist rig's candidate rule on TRAINING scenes seen through the real wrist scan.

A moving camera sees each object in fewer views than a fixed rig, so a true object's consensus
(mean member confidence over the views that could see it) often falls under the presence
threshold although several views found it; spatial selection ("the bowl farthest from you")
then never sees it. The rule fitted here lets such an instance stay a candidate: it is one when
its consensus reaches the presence threshold, or reaches ``threshold`` with at least
``min_views`` member views (presence of the phrase itself is unchanged).

For each training-range scene (seeds from --seed, inside datagen's training range) the
SimBackend moves the wrist camera through its viewpoints; for every class word and every
"colour class" phrase on the table, each 3D instance the shipped decoder-free Localizer
proposes is labelled true when its centre lies within 3 cm of an object the phrase names.
Instances under the presence threshold are the ones the rule decides on; (threshold,
min_views) of best balanced accuracy on half the scenes is scored on the other half and
printed; --write stores it in the backbone checkpoint (``candidate_rules["wrist"]``).

    MUJOCO_GL=egl python benchmarks/fit_wrist_candidates.py --scenes 60 [--write]
"""

from __future__ import annotations

import argparse
import json
import time
from importlib import resources

import numpy as np
import torch

from perception.localizer import DEFAULT_BACKBONE_CKPT, Localizer, LocalizerConfig
from sim.backend import SimBackend
from sim.episodes.rig import capture_wrist
from sim.scene_yaml import load_scene
from sim.world import World

TRAIN_SEEDS = (0, 100_000)  # datagen's training range (perception/training/configs/sim.yaml)
MATCH_M = 0.03


def collect(loc: Localizer, scenes: int, seed: int):
    """Rows (scene, score, member views, true) of every proposed instance."""
    base = load_scene(str(resources.files("scenes") / "tabletop_random.yaml"))
    rows = []
    for k in range(scenes):
        with World(base, seed=seed + k) as w:
            b = SimBackend(w)
            b.connect()
            cap = capture_wrist(w, b).capture
            states = w.object_states()
        phrases = {s.cls: [] for s in states}
        for s in states:
            phrases[s.cls].append(s.center_world)
            phrases.setdefault(f"{s.color} {s.cls}", []).append(s.center_world)
        for phrase, centres in phrases.items():
            c = np.asarray(centres, float)
            for inst in loc.propose(cap, phrase).instances:
                d = np.linalg.norm(c - np.asarray(inst.center_m), axis=1).min()
                rows.append((k, float(inst.score), len(inst.members), bool(d <= MATCH_M)))
    return np.array(rows, dtype=float)


def balanced(acc_true: np.ndarray, acc_false: np.ndarray) -> float:
    return 0.5 * (float(np.mean(acc_true)) + float(np.mean(~acc_false)))


def fit(rows: np.ndarray, presence_thr: float, train: np.ndarray):
    """(threshold, min_views, held-out balanced accuracy, table) over the sub-threshold rows."""
    score, views, true = rows[:, 1], rows[:, 2], rows[:, 3].astype(bool)
    under = score < presence_thr
    best = None
    table = []
    for m in (2, 3, 4, 5):
        for t in np.round(np.arange(0.30, presence_thr, 0.01), 2):
            ok = (score >= t) & (views >= m)
            sel = under & train
            acc = balanced(ok[sel & true], ok[sel & ~true])
            table.append((float(t), m, acc))
            if best is None or acc > best[2]:
                best = (float(t), m, acc)
    t, m, _ = best
    ok = (score >= t) & (views >= m)
    held = under & ~train
    return t, m, balanced(ok[held & true], ok[held & ~true]), table


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=72_000, help="first training-range scene seed")
    ap.add_argument("--write", action="store_true", help="store the rule in the checkpoint")
    args = ap.parse_args()
    if not (TRAIN_SEEDS[0] <= args.seed and args.seed + args.scenes <= TRAIN_SEEDS[1]):
        raise SystemExit(f"seeds must lie in the training range {TRAIN_SEEDS}")
    t0 = time.perf_counter()
    loc = Localizer.from_config(LocalizerConfig())
    thr = loc.calibration.threshold_for("wrist")
    rows = collect(loc, args.scenes, args.seed)
    train = rows[:, 0] % 2 == 0  # even scenes fit, odd scenes score
    t, m, held, _ = fit(rows, thr, train)
    under = rows[:, 1] < thr
    true = rows[:, 3].astype(bool)
    print(json.dumps({
        "scenes": args.scenes, "instances": len(rows), "true": int(true.sum()),
        "under_presence_threshold": int(under.sum()), "of_them_true": int((under & true).sum()),
        "presence_threshold": thr, "threshold": t, "min_views": m,
        "heldout_balanced_acc": held, "seconds": round(time.perf_counter() - t0, 1),
    }, indent=1))  # fmt: skip
    if args.write:
        blob = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)
        blob["candidate_rules"] = {**dict(blob.get("candidate_rules", {})), "wrist": [t, m]}
        torch.save(blob, DEFAULT_BACKBONE_CKPT)
        print(f"wrote candidate_rules['wrist'] = [{t}, {m}] into {DEFAULT_BACKBONE_CKPT}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
