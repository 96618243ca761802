"""Would a presence threshold per class beat the pooled one? Measured on TRAINING-range scenes.

For each scene (fixed rig, seeds from 72,100: apart from every benchmark's) every trained
class word is asked once through the shipped Localizer, and its presence (the calibrated
rule) is recorded with whether the class is on the table. Printed: per class, the share of
present classes passing the pooled threshold (TPR) and of absent ones refused (TNR), and the
threshold on a 0.05 grid that maximises TPR + w x TNR; then a two-fold cross-validation over
scenes (fit on the even seeds, score the odd ones, and back) of per-class thresholds against
the pooled one, per world. Classes with fewer than 15 present or absent queries keep the
pooled threshold.

    MUJOCO_GL=egl python benchmarks/fit_class_presence.py --scenes 120 80 --worlds all none

Measured 2026-12-24 (120 `all` + 80 `none` scenes, benchmarks/results/
rim_wrist_2026-12-24/fit_class_presence.txt): per-class thresholds do not generalise (`all`,
cross-validated: TPR 0.643 -> 0.699 but TNR 0.623 -> 0.582 at w = 1; w = 1.5 trades 16 points
of TPR for 12 of TNR; `none`: both slightly worse), so the pooled threshold stays. In the
shifted world the presence signal is near chance for several classes (sponge, canister,
shaker: TPR + TNR near 1 at the pooled threshold).
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np
from fit_class_margin import _shifted

from perception.localizer import Localizer, LocalizerConfig
from sim.shift import parse_axes

GRID = np.round(np.arange(0.10, 0.951, 0.05), 2)
MIN_QUERIES = 15


def presence_rows(loc: Localizer, world: str, n: int, seed: int = 72_100) -> list[dict]:
    """One row per (scene, class): presence, and whether the class is on the table."""
    rows = []
    for k, (cap, _, cls) in enumerate(_shifted(n, parse_axes([world]), seed=seed)):
        cap = loc.fit_capture(cap)
        for c in loc.words.classes:
            p = loc.propose(cap, c).presence
            rows.append({"scene": seed + k, "world": world, "cls": c, "present": c in cls,
                         "presence": float(p)})  # fmt: skip
    return rows


def fit(rows: list[dict], pooled: float, w_tnr: float) -> dict[str, float]:
    """Per class, the grid threshold maximising TPR + w_tnr x TNR (pooled where data is thin)."""
    by = defaultdict(list)
    for r in rows:
        by[r["cls"]].append(r)
    out = {}
    for c, rs in by.items():
        p = np.array([r["presence"] for r in rs if r["present"]])
        a = np.array([r["presence"] for r in rs if not r["present"]])
        if min(len(p), len(a)) < MIN_QUERIES:
            out[c] = pooled
            continue
        score = [(p >= t).mean() + w_tnr * (a < t).mean() for t in GRID]
        out[c] = float(GRID[int(np.argmax(score))])
    return out


def rates(rows: list[dict], th: dict[str, float], pooled: float) -> tuple[float, float]:
    """(TPR, TNR) of thresholds th (pooled for a class th lacks)."""
    t = [r["presence"] >= th.get(r["cls"], pooled) for r in rows if r["present"]]
    f = [r["presence"] < th.get(r["cls"], pooled) for r in rows if not r["present"]]
    return float(np.mean(t)) if t else float("nan"), float(np.mean(f)) if f else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", nargs="+", default=["all", "none"])
    ap.add_argument("--scenes", nargs="+", type=int, default=[120, 80])
    args = ap.parse_args()
    if len(args.scenes) != len(args.worlds):
        raise SystemExit("error: give one --scenes count per --worlds entry")
    loc = Localizer.from_config(LocalizerConfig())
    pooled = loc.presence_threshold
    rows = [r for w, n in zip(args.worlds, args.scenes, strict=True)
            for r in presence_rows(loc, w, n)]  # fmt: skip
    print(f"pooled threshold {pooled:.3f}; {len(rows)} queries")
    for w in args.worlds:
        sub = [r for r in rows if r["world"] == w]
        tpr, tnr = rates(sub, {}, pooled)
        print(f"world {w}: pooled TPR {tpr:.3f} TNR {tnr:.3f}")
        for c in loc.words.classes:
            cs = [r for r in sub if r["cls"] == c]
            n_p = sum(r["present"] for r in cs)
            if n_p:
                tpr, tnr = rates(cs, {}, pooled)
                print(f"  {c:10s} present {n_p:4d} absent {len(cs) - n_p:4d} "
                      f"TPR {tpr:.3f} TNR {tnr:.3f}")  # fmt: skip
    for w_tnr in (1.0, 1.5, 2.0):
        th = {c: round(t, 2) for c, t in fit(rows, pooled, w_tnr).items()}
        print(f"w = {w_tnr}: thresholds fitted on all scenes {th}")
        for w in args.worlds:
            per, base = [], []
            for half in (0, 1):
                train = [r for r in rows if r["scene"] % 2 == half]
                test = [r for r in rows if r["scene"] % 2 != half and r["world"] == w]
                per.append(rates(test, fit(train, pooled, w_tnr), pooled))
                base.append(rates(test, {}, pooled))
            p, b = np.mean(per, axis=0), np.mean(base, axis=0)
            print(f"  cross-validated, world {w}: per-class TPR {p[0]:.3f} TNR {p[1]:.3f} | "
                  f"pooled TPR {b[0]:.3f} TNR {b[1]:.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
