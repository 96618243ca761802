"""The geometric pipeline on the D435 sensor model (issue 18): cluttered scenes (touching,
stacked, duplicate objects) rendered through sim/sensor.py, each class's true masks united
into one semantic mask per view (what a backbone gives), then the Localizer's own steps:
free-space vote, components cut at depth gaps, instances merged across views with masks
made consistent, fused centres. Also with holes in the depth and objects seen in two views.

Not held here: two touching objects of one class under the sensor's noise are cut apart in
only 66% of the views where they touch (95.9% with exact depth; `python
benchmarks/depth_split_check.py --noise --free-space`), and where every view sees them as one
blob they fuse into one instance between them. So a share of objects, not all, must have an
instance centred on them."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest

from perception.centroid import fit_support_plane
from perception.geometry import build_provider
from perception.geometry.free_space import without_free_space
from perception.instances import InstanceConfig, build_instances
from perception.proposals import split_components
from sim.episodes.generate import RANDOM_SCENE
from sim.episodes.rig import capture_fixed
from sim.objects import load_vocabulary
from sim.scene_yaml import load_scene
from sim.shift import shift_objects, shift_scene
from sim.world import World

AXES = ("clutter", "noise")
SEEDS = (200, 201, 202)  # shift seeds of the test scenes (benchmarks draw 2,000,000 and up)


@pytest.fixture(scope="module")
def scenes():
    base = load_scene(str(resources.files("scenes") / RANDOM_SCENE))
    out = []
    for s in SEEDS:
        cfg = base.with_objects(shift_objects(base, AXES, s, load_vocabulary()))
        with World(shift_scene(cfg, AXES, s), seed=s) as world:
            out.append((capture_fixed(world), world.object_states()))
    return out


def _locate_classes(sc, states, holes: float = 0.0, views_per_object: int | None = None, ic=None):
    """Per object seen in >= 2 views (>= 20 px): the instances its class's semantic mask gives
    near it (list), and the error of the nearest one's centre [m]."""
    geo = build_provider("calibrated").estimate(sc.capture)
    names = [v.name for v in sc.capture.views]
    masks = np.stack([sc.masks[n] for n in names])
    if holes:
        rng = np.random.default_rng(0)
        drop = rng.random(geo.valid.shape) < holes
        geo = geo.__class__(**{**vars(geo), "valid": geo.valid & ~drop})
    geo = without_free_space(geo)
    pts = np.nan_to_num(geo.points_world, nan=0.0)
    rng = np.random.default_rng(0)
    allp = pts[geo.valid]
    sub = allp[rng.choice(len(allp), 6000, replace=False)]  # the normal towards the cameras
    plane = fit_support_plane(sub, rng, viewpoints_m=geo.T_world_cam[:, :3, 3])
    ic = InstanceConfig() if ic is None else ic
    out = []
    for cls in sorted({s.cls for s in states}):
        objs = [s for s in states if s.cls == cls]
        seen = np.isin(masks, [s.instance_id for s in objs])
        if views_per_object is not None:  # each object only in its best-seen views
            for s in objs:
                px = (masks == s.instance_id).sum(axis=(1, 2))
                for v in np.argsort(-px)[views_per_object:]:
                    seen[v] &= masks[v] != s.instance_id
        probs, scores = split_components(
            seen.astype(np.float32)[:, None], np.ones(len(names)), ic.mask_threshold,
            ic.min_pixels, pts, geo.valid, ic.depth_gap_m,
        )  # fmt: skip
        inst = build_instances(probs, scores, pts, geo.valid, plane, ic, geo.K, geo.T_world_cam)
        for s in objs:
            px = ((masks == s.instance_id) & seen).sum(axis=(1, 2))
            if (px >= 20).sum() < 2:
                continue
            r = 0.5 * float(max(s.size_m[:2])) + 0.005
            near = [i for i in inst if np.linalg.norm(i.center_m[:2] - s.center_world[:2]) < r]
            err = min((np.linalg.norm(i.center_m - s.center_world) for i in near), default=None)
            out.append((s, near, err))
    return out


def _summary(rows):
    found = [r for r in rows if r[1]]
    errs = np.array([r[2] for r in found])
    return len(found) / len(rows), sum(len(r[1]) > 1 for r in rows), errs


def test_objects_of_cluttered_noisy_scenes_are_found_one_instance_each(scenes):
    rows = [r for sc, states in scenes for r in _locate_classes(sc, states)]
    assert len(rows) >= 25  # touching and stacked objects among them
    share, split, errs = _summary(rows)
    assert share >= 0.95 and split <= 0.05 * len(rows)  # no object left out or cut in two
    assert np.median(errs) <= 0.004
    assert np.mean(errs <= 0.015) >= 0.85  # the rest: touching twins fused (docstring)


def test_stacked_objects_are_found_where_they_stand(scenes):
    """A small object on a plate, in a bowl or on a box: found at its own place in plan view
    (what the grasp centres on; its top comes from its points). Its centre's height is not
    checked: the fused centre puts the bottom on the support plane, halfway to the table for
    a can on a box (perception.centroid.fused_centroid); a rule that took the object's own
    lowest points instead misread boxes whose lower sides the clutter hid."""
    rows = [r for sc, states in scenes for r in _locate_classes(sc, states)]
    up = [r for r in rows if r[0].center_world[2] - 0.5 * r[0].size_m[2] > 0.01]
    assert up, "the clutter axis stacks small objects on plates, bowls and boxes"
    for s, near, _ in up:
        assert near
        d = min(np.linalg.norm(i.center_m[:2] - s.center_world[:2]) for i in near)
        assert d < 0.006, (s.name, d)


def test_holes_in_the_depth_and_two_views_per_object_still_locate(scenes):
    rows = [
        r
        for sc, states in scenes
        for r in _locate_classes(sc, states, holes=0.3, views_per_object=2)
    ]
    share, _, errs = _summary(rows)
    assert share >= 0.9
    assert np.median(errs) <= 0.006 and np.percentile(errs, 90) <= 0.02
