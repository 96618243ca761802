"""Fit recognition's probability threshold (perception/recognition.py) on TRAINING-RANGE scenes.

The fixed rig's captures of shifted worlds drawn on seeds from 72,100 (as
benchmarks/fit_class_margin.py: apart from every benchmark's seeds). In each capture every
trained class is asked plain and with each colour, present or not; recognition reads the
capture's objects once. For a threshold, a present query is recovered when a recognised
instance lies within 3 cm of a true object of that class (and colour); an absent query is
falsely found when any instance is recognised. Printed per threshold and world (and pooled):
the share of present queries recovered, of wrong picks among them, and of absent queries
falsely found. The shipped 0.5 (``LocalizerConfig.recognise_min_prob``) was chosen between
the candidates this table leaves (0.5, 0.7) on development episodes
(perception/training/README.md).

    MUJOCO_GL=egl python benchmarks/fit_recognition.py --worlds all none --scenes 60 60
"""

from __future__ import annotations

import argparse

import numpy as np
from fit_class_margin import MATCH_M, shifted_states

from perception.localizer import Localizer, LocalizerConfig
from perception.recognition import object_proposal, read_instances, recognised

GRID = np.round(np.arange(0.3, 0.96, 0.05), 2)


def world_queries(loc, captures, colours):
    """Per capture and query (class, colour or None): (present, [(p, true object?)]) of
    every instance recognised at the lowest threshold of the grid."""
    clf = loc.backbone.instance_classifier
    for cap, centers, cls, cols in captures:
        cap = loc.fit_capture(cap)
        state = loc.set_capture(cap)
        loc._class_maps(state)
        objs = object_proposal(state, loc.config.instances)
        readings = read_instances(objs.instances, objs.probs, state.rgb, state.geometry, clf,
                                  loc.config.instances.mask_threshold, state.turns)  # fmt: skip
        for c in loc.words.classes:
            for colour in (None, *colours):
                here = [(cl == c and (colour is None or co == colour)) for cl, co in
                        zip(cls, cols, strict=True)]  # fmt: skip
                found = recognised(objs.instances, readings, c, colour, float(GRID[0]))
                hits = []
                for inst in found:
                    d = np.linalg.norm(centers - inst.center_m, axis=1)
                    j = int(np.argmin(d))
                    hits.append((inst.score, bool(d[j] <= MATCH_M and here[j])))
                yield any(here), hits


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--worlds", nargs="+", default=["all", "none"])
    ap.add_argument("--scenes", nargs="+", type=int, default=[60, 60])
    args = ap.parse_args()
    from sim.shift import parse_axes

    loc = Localizer.from_config(LocalizerConfig())
    colours = tuple(loc.backbone.instance_classifier.colours)
    pooled = []
    for world, n in zip(args.worlds, args.scenes, strict=True):
        caps = (
            (cap, np.array([s.center_world for s in st]), [s.cls for s in st],
             [s.color for s in st])
            for cap, st in shifted_states(n, parse_axes([world]))
        )  # fmt: skip
        rows = list(world_queries(loc, caps, colours))
        pooled += rows
        report(world, rows)
    report("pooled", pooled)
    return 0


def report(name, rows) -> None:
    present = [h for here, h in rows if here]
    absent = [h for here, h in rows if not here]
    print(f"{name}: {len(present)} present queries, {len(absent)} absent")
    print("threshold | present recovered | wrong among them | absent falsely found")
    for t in GRID:
        rec = [max(((p, ok) for p, ok in h if p >= t), default=None) for h in present]
        got = [r for r in rec if r is not None]
        wrong = np.mean([not ok for _, ok in got]) if got else 0.0
        false = np.mean([any(p >= t for p, _ in h) for h in absent]) if absent else 0.0
        print(f"{t:.2f} | {len(got) / max(len(present), 1):.3f} | {wrong:.3f} | {false:.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
