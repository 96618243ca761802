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
"""

from __future__ import annotations

import argparse
from itertools import islice

import numpy as np

from perception.competition import class_maps, class_margin, instance_class_scores
from perception.localizer import Localizer, LocalizerConfig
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


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--data", default="data/wrist")
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--scan", action="store_true", help="the sim wrist rig's scan (seeds 70,000+)")
    args = ap.parse_args()
    loc = Localizer.from_config(LocalizerConfig())
    classes = loc.words.classes
    true_m, conf_m = [], []
    for cap, centers, cls in _scan(args.scenes) if args.scan else _datagen(args.data, args.scenes):
        state = loc.set_capture(cap)
        maps = class_maps(loc.backbone, state.image_feats, classes, state.geometry.hw)
        for c in sorted(set(cls) & set(classes)):
            prop = loc.propose(cap, c)
            for inst in prop.instances:
                d = np.linalg.norm(centers - inst.center_m, axis=1)
                j = int(np.argmin(d))
                if d[j] > MATCH_M:
                    continue
                m = class_margin(instance_class_scores(inst, prop.probs, maps, 0.5), c)
                (true_m if cls[j] == c else conf_m).append(m)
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
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
