"""Could a decision rule recover the shifted world's misses? Measured on TRAINING-range scenes.

In the shifted world (`bench --shift all`) most failures are `not_found` and `ambiguous`. Two
rule changes look promising from the episode records and are measured here, apart from every
benchmark's seeds (fixed rig, seeds from 72,100 as benchmarks/fit_class_margin.py):

1. *Fall back when the class competition empties a proposal* (as a relation's reference
   already does, perception/localizer.py): in development episodes the true object was among
   the dropped (`contested`) candidates of 38 of 59 present-target `not_found` answers.
2. *Break near-ties with the class evidence*: a plain query is ambiguous when the runner-up
   instance scores within 0.1 of the best (perception/decision.py); the runner-up is often an
   object of another class (a can for "the bottle", an apple for "the ball").

For each scene every trained class word is proposed once through the shipped Localizer; for
each class whose presence passes, every instance gets its consensus score and its class margin
(perception/competition.py), and is matched to the nearest true object (3 cm). Printed: how
often the competition empties a present and an absent class's proposal, what each fallback
would bring back, and the outcome of plain queries (the class present once: right object,
wrong object, ambiguous, nothing) and of absent ones under each tie-break rule.

    MUJOCO_GL=egl python benchmarks/decision_rules_check.py --scenes 100

Measured 2026-12-25 (100 `all` scenes, 746 class queries passing presence; benchmarks/results/
decision_rules_2026-12-25.txt): the competition empties 12 present classes' proposals (9 with
the true object best) against 36 absent ones', and no fallback on the dropped candidates'
score or margin separates them (margin >= -0.1: 7 true back against 23 absent; score >= 0.9:
3 against 3), so emptied proposals stay `not_found`. No tie-break gains: the present classes'
right answers move 54 -> 54-58 while wrong ones move 32 -> 34-41 and absent classes' wrong
answers 232 -> 252-278. The rules stay as they are; the backbone is what misreads these scenes.
"""

from __future__ import annotations

import argparse
from collections import Counter

import numpy as np
from fit_class_margin import MATCH_M, _shifted, with_class_maps

from perception.competition import class_margin, instance_class_scores
from perception.localizer import Localizer, LocalizerConfig
from sim.shift import parse_axes

AMBIGUITY = 0.1  # LocalizerConfig.ambiguity_margin


def collect(loc: Localizer, world: str, n: int, seed: int = 72_100) -> list[dict]:
    """Per (scene, class) whose presence passes: its candidates' score, margin and truth."""
    classes, rows = loc.words.classes, []
    shifted = _shifted(n, parse_axes([world]), seed=seed)
    for cap, centers, cls, maps in with_class_maps(loc, shifted, classes):
        for c in classes:
            prop = loc.propose(cap, c)
            if prop.presence < loc.presence_threshold_for(cap):
                continue
            cands = []
            for inst in prop.instances:
                d = np.linalg.norm(centers - inst.center_m, axis=1)
                j = int(np.argmin(d))
                m = class_margin(instance_class_scores(inst, prop.probs, maps, 0.5), c)
                cands.append({"score": float(inst.score), "margin": float(m),
                              "ok": bool(d[j] <= MATCH_M and cls[j] == c)})  # fmt: skip
            rows.append({"present": c in cls, "n_true": cls.count(c), "cands": cands})
    return rows


def fallbacks(rows: list[dict], margin: float) -> None:
    emptied = [r for r in rows if r["cands"] and all(x["margin"] < -margin for x in r["cands"])]
    pres = [r for r in emptied if r["present"]]
    best = [max(r["cands"], key=lambda x: x["score"]) for r in emptied]
    n_ok = sum(b["ok"] for r, b in zip(emptied, best, strict=True) if r["present"])
    print(f"competition empties {len(pres)} present classes' proposals ({n_ok} with the true "
          f"object best) and {len(emptied) - len(pres)} absent ones'")  # fmt: skip
    print("fallback (the best dropped candidate, if) | present back (true) | absent back")
    for lo_m in (0.1, 0.15, 0.2, 1.0):
        for lo_s in (0.0, 0.8, 0.9):
            back = [(r, b) for r, b in zip(emptied, best, strict=True)
                    if b["margin"] >= -lo_m and b["score"] >= lo_s]  # fmt: skip
            p = [b for r, b in back if r["present"]]
            n_ok = sum(b["ok"] for b in p)
            print(f"margin >= {-lo_m:.2f}, score >= {lo_s:.1f} | {len(p)} ({n_ok}) | "
                  f"{len(back) - len(p)}")  # fmt: skip


def _outcome(kept, key, gap) -> str:
    if not kept:
        return "nothing"
    s = sorted(kept, key=key, reverse=True)
    if len(s) > 1 and gap(s[0], s[1]):
        return "ambiguous"
    return "right" if s[0]["ok"] else "wrong"


TIE_BREAKS = {
    "shipped: score, gap < 0.1": (
        lambda x: x["score"], lambda a, b: a["score"] - b["score"] < AMBIGUITY),
    "score, and margin gap < 0.05": (
        lambda x: x["score"],
        lambda a, b: a["score"] - b["score"] < AMBIGUITY and a["margin"] - b["margin"] < 0.05),
    "score, and margin gap < 0.1": (
        lambda x: x["score"],
        lambda a, b: a["score"] - b["score"] < AMBIGUITY and a["margin"] - b["margin"] < 0.1),
    "score + margin, gap < 0.1": (
        lambda x: x["score"] + x["margin"],
        lambda a, b: a["score"] + a["margin"] - b["score"] - b["margin"] < AMBIGUITY),
    "score + margin / 2, gap < 0.1": (
        lambda x: x["score"] + 0.5 * x["margin"],
        lambda a, b: a["score"] + 0.5 * (a["margin"] - b["margin"]) - b["score"] < AMBIGUITY),
}  # fmt: skip


def tie_breaks(rows: list[dict], margin: float) -> None:
    print(
        "tie-break | present once: right / wrong / ambiguous / nothing | absent: wrong / "
        "ambiguous / nothing"
    )
    for name, (key, gap) in TIE_BREAKS.items():
        p, a = Counter(), Counter()
        for r in rows:
            kept = [x for x in r["cands"] if x["margin"] >= -margin]
            if r["present"] and r["n_true"] == 1:
                p[_outcome(kept, key, gap)] += 1
            elif not r["present"]:
                a[_outcome(kept, key, gap)] += 1
        print(
            f"{name} | {p['right']} / {p['wrong']} / {p['ambiguous']} / {p['nothing']} | "
            f"{a['wrong']} / {a['ambiguous']} / {a['nothing']}"
        )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--world", default="all", help="the shift axes' world (sim/shift.py)")
    args = ap.parse_args()
    if args.scenes < 1:
        raise SystemExit("error: --scenes must be >= 1")
    loc = Localizer.from_config(LocalizerConfig())
    rows = collect(loc, args.world, args.scenes)
    print(f"{args.scenes} {args.world} scenes, {len(rows)} class queries passing presence "
          f"({sum(r['present'] for r in rows)} present)")  # fmt: skip
    margin = loc.config.class_margin
    fallbacks(rows, margin)
    tie_breaks(rows, margin)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
