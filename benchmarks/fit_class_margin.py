"""Fit the class-competition margin (perception/competition.py) on TRAINING scenes.

For each training scene of a wrist-viewpoint folder (``datagen --viewpoints wrist``, seeds
30M: training data, never a benchmark's) and each 4-view capture of it (views 0-3, 4-7), every
trained class word present in the capture is proposed by the shipped decoder-free Localizer;
each instance is matched to the nearest true object (within 3 cm of its centre). An instance of
the asked class is a true candidate, one of another class a confusion. Printed: the class
margin (own class score minus the best other's) of both kinds, and for candidate margins the
share of true candidates kept and of confusions dropped; the margin chosen keeps 99% of the
true candidates.

    MUJOCO_GL=egl python benchmarks/fit_class_margin.py --data data/wrist --scenes 60

``--scan``: the sim wrist rig's own scan instead (sim/episodes/rig.py, the SimBackend moving the
wrist camera), on training-range scene seeds from 70,000 (as benchmarks/fit_wrist_presence.py).

``--scan`` and ``--shift`` ask every trained class, present or not (below).

``--shift AXIS ...``: the fixed rig's captures of shifted worlds (sim/shift.py) drawn on
training-range seeds from 72,100 (apart from every benchmark's and from the 70,000 block), with
every trained class asked, present or not: a candidate of a class the capture does not hold
is a confusion too (the absent target the competition must refuse). Only classes whose
presence passes the threshold count, since the others are refused before the competition.
Also printed per query: the share of present classes whose true object survives, and of
found absent classes left with no candidate. The shipped margin (LocalizerConfig
class_margin) is the smallest on the 0.05 grid whose present classes keep their object
>= 99.5% of the time with ``--shift none``; the wrist camera uses it too (its ``--scan`` fit,
0.15, measured worse on development episodes once dropped candidates were looked at again).

    MUJOCO_GL=egl python benchmarks/fit_class_margin.py --shift all --scenes 120

``--class-scores classifier``: the margins of the backbone's instance classifier
(perception/backbones/instance_classes.py) instead of the class maps'.
"""

from __future__ import annotations

import argparse
from itertools import islice

import numpy as np

from perception.competition import class_maps, class_margin, instance_class_scores
from perception.localizer import Localizer, LocalizerConfig
from perception.recognition import read_instances
from perception.training.calibrate_localizer import FREE_VIEWS
from perception.training.data import ShardStore
from perception.training.eval_query import RIG_VIEWS, scene_capture

MATCH_M = 0.03


def _datagen(root, n):
    """(capture, true centres (O, 3) [m], classes) of each 4-view capture of n scenes."""
    for scene in islice(ShardStore(root).iter_scenes(), n):
        for views in (RIG_VIEWS, FREE_VIEWS):
            objs = scene.objects_in(views)
            vis = np.flatnonzero(objs.visible)
            yield scene_capture(scene, views), objs.center_m[vis], [objs.cls[i] for i in vis]


def _scan(n, seed=70_000):
    """The same from the sim wrist rig's scan of training-range scenes."""
    from importlib import resources

    from sim.backend import SimBackend
    from sim.episodes.rig import capture_wrist
    from sim.scene_yaml import load_scene
    from sim.world import World

    base = load_scene(str(resources.files("scenes") / "tabletop_random.yaml"))
    for k in range(n):
        with World(base, seed=seed + k) as w:
            b = SimBackend(w)
            b.connect()
            cap = capture_wrist(w, b).capture
            states = w.object_states()
        yield cap, np.array([s.center_world for s in states]), [s.cls for s in states]


def shifted_states(n, axes, seed=72_100):
    """(capture, true object states) of the fixed rig in n shifted scenes."""
    from importlib import resources

    from sim.objects import load_vocabulary
    from sim.scene_yaml import load_scene
    from sim.shift import shift_objects, shift_scene
    from sim.world import World

    vocab = load_vocabulary()
    base = load_scene(str(resources.files("scenes") / "tabletop_random.yaml"))
    for k in range(n):
        s = seed + k
        cfg = base.with_objects(shift_objects(base, axes, s, vocab))
        with World(shift_scene(cfg, axes, s), seed=s) as w:
            cap = w.capture_with_masks(w.fixed_camera_names).capture
            states = w.object_states()
        yield cap, states


def _shifted(n, axes, seed=72_100):
    """(capture, true centres, classes) of the fixed rig in n shifted scenes."""
    for cap, states in shifted_states(n, axes, seed):
        yield cap, np.array([s.center_world for s in states]), [s.cls for s in states]


def with_class_maps(loc, captures, classes):
    """(capture fitted to the backbone, true centres, classes, every class word's probability
    maps) per (capture, centres, classes) of ``captures``, the capture set in ``loc``."""
    for cap, centers, cls in captures:
        cap = loc.fit_capture(cap)
        state = loc.set_capture(cap)
        maps = class_maps(loc.backbone, state.image_feats, classes, state.geometry.hw,
                          state.layout)  # fmt: skip
        yield cap, centers, cls, maps


def _queries(loc, captures, classes, every_class: bool, classifier=None):
    """Per (capture, asked class) whose presence passes: [(margin, is_true)] per candidate;
    with ``classifier`` (an InstanceClassifier) its scores instead of the class maps'."""
    for cap, centers, cls, maps in with_class_maps(loc, captures, classes):
        asked = classes if every_class else sorted(set(cls) & set(classes))
        state = loc.set_capture(cap)
        for c in asked:
            prop = loc.propose(cap, c)
            if every_class and prop.presence < loc.presence_threshold_for(cap):
                continue
            scores = (
                [instance_class_scores(i, prop.probs, maps, 0.5) for i in prop.instances]
                if classifier is None
                else [
                    r.classes
                    for r in read_instances(
                        prop.instances,
                        prop.probs,
                        state.rgb,
                        state.geometry,
                        classifier,
                        0.5,
                        state.turns,
                    )
                ]
            )
            cands = []
            for inst, sc in zip(prop.instances, scores, strict=True):
                d = np.linalg.norm(centers - inst.center_m, axis=1)
                j = int(np.argmin(d))
                if d[j] > MATCH_M:
                    continue
                cands.append((class_margin(sc, c), cls[j] == c))
            yield c in cls, cands


def _drop(margin):
    """Drop every candidate whose class margin is below -margin."""
    return lambda cands: [(m, ok) for m, ok in cands if m >= -margin]


def _tie_break(fallback):
    """Keep the candidates their own class explains best; when none is, keep them all if the
    best is beaten by at most ``fallback``, else none."""

    def rule(cands):
        won = [(m, ok) for m, ok in cands if m >= 0.0]
        if won or not cands:
            return won
        return cands if max(m for m, _ in cands) >= -fallback else []

    return rule


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/wrist")
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--scan", action="store_true", help="the sim wrist rig's scan (seeds 70,000+)")
    ap.add_argument("--shift", nargs="+", default=None, help="shifted worlds, fixed rig")
    ap.add_argument(
        "--class-scores",
        choices=("maps", "classifier"),
        default="maps",
        help="what the competition reads: the class maps or the instance classifier",
    )
    args = ap.parse_args()
    loc = Localizer.from_config(LocalizerConfig())
    classes = loc.words.classes
    if args.shift:
        from sim.shift import parse_axes

        captures = _shifted(args.scenes, parse_axes(args.shift))
    else:
        captures = _scan(args.scenes) if args.scan else _datagen(args.data, args.scenes)
    clf = loc.backbone.instance_classifier if args.class_scores == "classifier" else None
    if args.class_scores == "classifier" and clf is None:
        ap.error(
            "the backbone has no instance classifier (perception/checkpoints/instance_classes.pt)"
        )
    queries = list(_queries(loc, captures, classes, bool(args.shift or args.scan), clf))
    true_m = [m for _, cands in queries for m, ok in cands if ok]
    conf_m = [m for _, cands in queries for m, ok in cands if not ok]
    t, f = np.array(true_m), np.array(conf_m)
    print(f"true candidates {len(t)}, confusions {len(f)}")
    print("true margin quantiles 1/5/50%:", np.quantile(t, [0.01, 0.05, 0.5]).round(3))
    if len(f):
        print("confusion margin quantiles 50/90/99%:", np.quantile(f, [0.5, 0.9, 0.99]).round(3))
    for mg in (0.0, 0.05, 0.1, 0.15, 0.2, 0.3):
        drop_f = float((f < -mg).mean()) if len(f) else float("nan")
        print(
            f"margin {mg:.2f}: true kept {(t >= -mg).mean():.3f}, confusions dropped {drop_f:.3f}"
        )
    print(f"chosen (keeps 99% of true candidates): {max(0.0, -float(np.quantile(t, 0.01))):.3f}")
    present = [c for here, c in queries if here]
    absent = [c for here, c in queries if not here]
    print(f"queries: {len(present)} present classes, {len(absent)} absent ones found present")
    rules = [("no competition", lambda c: c)]
    rules += [(f"drop below -{mg:.2f}", _drop(mg)) for mg in (0.0, 0.05, 0.1, 0.15, 0.2)]
    rules += [(f"tie-break, fall back above -{t:.2f}", _tie_break(t))
              for t in (0.0, 0.05, 0.1, 0.2, 0.3, 1.0)]  # fmt: skip
    print("rule | present: object kept | present: only true candidates | absent: none left")
    for name, rule in rules:
        res_p = [rule(c) for c in present]
        res_a = [rule(c) for c in absent]
        kept = np.mean([any(ok for _, ok in r) for r in res_p]) if present else 0.0
        clean = np.mean([bool(r) and all(ok for _, ok in r) for r in res_p]) if present else 0.0
        empty = np.mean([not r for r in res_a]) if absent else 0.0
        print(f"{name} | {kept:.3f} | {clean:.3f} | {empty:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
