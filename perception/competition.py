"""Class competition: an instance found for "box" that the backbone reads more as a plate is
not a box.

A text-conditioned backbone answers one phrase at a time, so a close or oblique view of a flat
box can light up for "box" and for "plate" alike; presence alone cannot tell which one the
object is. Asking every trained class word once per capture (the FiLM text path is cheap and
the image features are cached) gives each candidate instance a score per class: the mean of
that class's probability over the instance's member masks, averaged over its member views.
An instance whose own class is beaten by another class by more than ``margin`` is dropped.
Pure numpy but for ``class_maps`` (one backbone call per class word).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from perception.backbones.instance_classes import OTHER
from perception.proposals import Proposal
from perception.result import Instance
from perception.size_prior import SizePrior
from perception.upright import Layout, turn_back_maps


def instance_class_scores(
    inst: Instance, probs: np.ndarray, class_maps: Mapping[str, np.ndarray], mask_threshold: float
) -> dict[str, float]:
    """inst: an instance whose members (view, proposal) index probs (N, M, H, W); class_maps:
    class word -> (N, H, W) that class's probability per view -> class word -> mean over the
    member views of the class probability inside the member mask (views with no mask pixel
    are skipped; all 0 when no member has a pixel)."""
    per_view: dict[str, list[float]] = {c: [] for c in class_maps}
    for v, q in inst.members:
        m = probs[v, q] > mask_threshold
        if not m.any():
            continue
        for c, p in class_maps.items():
            per_view[c].append(float(p[v][m].mean()))
    return {c: float(np.mean(s)) if s else 0.0 for c, s in per_view.items()}


def class_margin(scores: Mapping[str, float], target: str) -> float:
    """The target class's score minus the best other class's (inf when there is no other)."""
    others = [s for c, s in scores.items() if c != target]
    return scores[target] - max(others) if others else float("inf")


def keep_by_class(
    instances: Sequence[Instance],
    probs: np.ndarray,
    class_maps: Mapping[str, np.ndarray],
    target: str,
    mask_threshold: float,
    margin: float = 0.0,
    size_prior: SizePrior | None = None,
    scores: Sequence[Mapping[str, float]] | None = None,
) -> list[Instance]:
    """The instances (order kept) whose target-class margin is at least -margin; with
    size_prior, the class scores first adjusted by each instance's measured extent, and an
    instance too large for the target class (``SizePrior.too_large``) dropped. scores: each
    instance's class scores when they come from elsewhere (the instance classifier,
    perception.recognition.read_instances) instead of the class maps."""
    if scores is None and target not in class_maps:
        raise ValueError(f"no class map for {target!r}: {sorted(class_maps)}")
    kept = []
    for k, i in enumerate(instances):
        if size_prior is not None and size_prior.too_large(i.extent_m, target):
            continue
        sc = (instance_class_scores(i, probs, class_maps, mask_threshold) if scores is None
              else dict(scores[k]))  # fmt: skip
        if size_prior is not None:
            sc.update(size_prior.adjust({c: v for c, v in sc.items() if c != OTHER}, i.extent_m))
        if class_margin(sc, target) >= -margin:
            kept.append(i)
    return kept


def class_maps(backbone, image_feats, classes, hw: tuple[int, int],
               layout: Layout | None = None) -> dict[str, np.ndarray]:  # fmt: skip
    """Each class word alone (with the phrase's colour the maps measured worse, perception/
    training/README.md) -> its probability (N, H, W) on the capture's cached image features
    (encoded at ``layout``, perception.upright: turned back here)."""
    import torch
    import torch.nn.functional as F

    maps = {}
    for c in classes:
        logits = backbone.mask_logits(image_feats, backbone.encode_text(c).select(0))
        if layout is not None:
            logits = turn_back_maps(logits, layout)
        with torch.inference_mode():
            up = F.interpolate(logits[:, None].float(), size=hw, mode="bilinear")
            maps[c] = torch.sigmoid(up[:, 0]).numpy()
    return maps


def compete(prop: Proposal, maps, target: str, mask_threshold: float, margin: float,
            consensus_presence: bool, size_prior: SizePrior | None = None,
            scores: Sequence[Mapping[str, float]] | None = None) -> Proposal:  # fmt: skip
    """prop without the instances another class explains better (keep_by_class), those kept
    as its ``contested`` ones (a moving camera may look at them again); with
    consensus_presence (the instance_consensus rule) its presence is the best kept score.
    scores: per instance of prop, its class scores from the instance classifier."""
    if not prop.instances:
        return prop
    kept = keep_by_class(prop.instances, prop.probs, maps, target, mask_threshold, margin,
                         size_prior, scores)  # fmt: skip
    if len(kept) == len(prop.instances):
        return prop
    presence = (float(kept[0].score) if kept else 0.0) if consensus_presence else prop.presence
    dropped = tuple(i for i in prop.instances if not any(i is k for k in kept))
    return prop._replace(instances=kept, presence=presence, contested=prop.contested + dropped)
