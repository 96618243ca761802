"""Objects found by what they are: when a phrase's own mask misses its object.

The sim backbone answers one phrase per pixel, and for a class it reads poorly (a toy car
under shifted lighting) the phrase's mask stays below the presence threshold although the
object lights up some class map (it is read as a box). Every object some trained class word
lights up is one class-agnostic proposal (the pixelwise maximum of the class maps, split and
lifted like a phrase's mask); the instance classifier (perception/backbones/instance_classes.py)
names each from its member crops, class and colour. An object it names as the phrase's class
(and colour) with probability at least ``min_prob`` is a candidate, seen in at least two
views. Pure numpy around one proposal build and one classifier call.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from perception.backbones.instance_classes import InstanceClassifier, instance_crop
from perception.capture_state import CaptureState
from perception.geometry.base import SceneGeometry
from perception.instances import InstanceConfig, build_instances
from perception.proposals import Proposal, split_components
from perception.result import Instance

RECOGNISED = "classifier"  # Proposal.found_by of what this module found


class Reading(NamedTuple):
    """One instance as the classifier reads it, averaged over its member views: class ->
    probability (OTHER included) and colour -> probability (empty without a colour head)."""

    classes: dict[str, float]
    colours: dict[str, float]


def read_instances(
    instances: list[Instance],
    probs: np.ndarray,
    rgb: np.ndarray,
    geometry: SceneGeometry,
    classifier: InstanceClassifier,
    mask_threshold: float,
    turns: tuple[int, ...] = (),
) -> list[Reading]:
    """Per instance, the classifier's class and colour probabilities averaged over its member
    views, each the crop of its member mask (probs (N, M, H, W) > mask_threshold) in rgb (N,
    H, W, 3) uint8 with the geometry's depth, turned upright by its view's quarter turns
    (``turns``, np.rot90; none: as captured), as the classifier was trained; one network call
    for all."""
    crops, owner = [], []
    for k, inst in enumerate(instances):
        for v, q in inst.members:
            m = probs[v, q] > mask_threshold
            c = instance_crop(rgb[v], geometry.depth_m[v], m, float(geometry.K[v][0, 0]))
            if c is not None:
                turn = turns[v] % 4 if turns else 0
                if turn:  # a rolled camera's crop, upright (a square turns into itself)
                    c = c._replace(image=np.ascontiguousarray(np.rot90(c.image, turn, (1, 2))))
                crops.append(c)
                owner.append(k)
    cls, col = classifier.predict(crops)
    owner_a = np.array(owner, int)
    out = []
    for k in range(len(instances)):
        sel = owner_a == k
        pc = cls[sel].mean(0) if sel.any() else np.zeros(len(classifier.classes))
        pk = col[sel].mean(0) if sel.any() else np.zeros(len(classifier.colours))
        out.append(Reading(dict(zip(classifier.classes, pc.tolist(), strict=True)),
                           dict(zip(classifier.colours, pk.tolist(), strict=True))))  # fmt: skip
    return out


def object_proposal(state: CaptureState, config: InstanceConfig) -> Proposal:
    """Every object some class word lights up: the pixelwise maximum of the capture's class
    maps (``state.class_maps``, set) as one semantic mask, split and lifted into instances."""
    maps = np.stack(list(state.class_maps.values()))  # (C, N, H, W)
    union = maps.max(axis=0)[:, None].astype(np.float32)  # (N, 1, H, W)
    view_presence = union.reshape(union.shape[0], -1).max(axis=1)
    geo = state.geometry
    probs, scores = split_components(
        union, view_presence, config.mask_threshold, config.min_pixels, state.points_m,
        geo.valid, config.depth_gap_m,
    )  # fmt: skip
    inst = build_instances(probs, scores, state.points_m, geo.valid, state.plane, config,
                           np.asarray(geo.K), np.asarray(geo.T_world_cam))  # fmt: skip
    return Proposal(inst, 0.0, probs, probs)


def recognised(
    instances: list[Instance],
    readings: list[Reading],
    target: str,
    colour: str | None,
    min_prob: float,
    min_views: int = 2,
) -> list[Instance]:
    """The instances the classifier names as ``target`` (its most probable class) and, with
    ``colour``, that colour, their probability (class, times colour) at least min_prob and
    seen in at least min_views views; best first, each scored by that probability."""
    out = []
    for inst, r in zip(instances, readings, strict=True):
        if not r.classes or max(r.classes, key=r.classes.get) != target:
            continue
        p = r.classes[target]
        if colour is not None:
            if colour not in r.colours:
                continue  # a classifier without that colour cannot vouch for it
            p *= r.colours[colour]
        if p >= min_prob and len(inst.views) >= min_views:
            out.append(dataclasses.replace(inst, score=float(p)))
    return sorted(out, key=lambda i: -i.score)
