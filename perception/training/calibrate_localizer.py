"""Presence calibration of the Localizer, on TRAINING scenes (never the validation split), through
the Localizer itself: without a decoder (the shipped default), or with a GASA decoder, whose
3D instances' consensus then gates presence and spatial candidates as the backbone's do.

Captures: every scene's 4 rig views, and its 4 free viewpoints (datagen's random cameras,
closer and narrower, as a wrist camera sees), so the rule holds for fixed and moving cameras
alike (a consensus over views, say, suits a rig whose views all see the table, not a wrist).
Rules: ``mask_max`` (calibrate.py: the backbone's most confident pixel),
``instance_consensus`` (the best 3D instance's multi-view consensus score: the mean over views
of its member confidence, so an object is there when most views see it confidently) and
``mask_and_consensus`` (a logistic model of both, its weights fitted on the threshold's half).
Queries of every kind (training phrasing, the rig views) label their target phrase present or
absent; a relation's reference phrase counts as one more present phrase, since the Localizer
gates it too. Each rule's threshold maximises balanced accuracy on half the phrases (midway
between the values on either side of the cut) and is scored on the other half; the best rule
goes into the shipped backbone checkpoint.
"""

from __future__ import annotations

import dataclasses
from itertools import islice

import numpy as np

from perception.geometry import build_provider
from perception.localizer import Localizer, LocalizerConfig
from perception.presence import (
    INSTANCE_CONSENSUS,
    MASK_AND_CONSENSUS,
    combined_presence,
    presence_logit,
    presence_value,
)
from perception.spatial.parser import parse_query
from perception.training.calibrate import best_rule, fit_logistic, fit_rules
from perception.training.data import ShardStore
from perception.training.eval_query import RIG_VIEWS, scene_capture
from perception.training.queries import KINDS, sample_query
from perception.training.vocab import load_vocabulary

LOCALIZER_RULES = ("mask_max", INSTANCE_CONSENSUS)


def localizer_presence_values(loc, capture, phrase: str) -> dict[str, float]:
    """Every rule's value for one phrase on one capture (``loc``: a Localizer)."""
    bb = loc.backbone
    out = bb.condition(bb.encode_images(np.stack([v.rgb for v in capture.views])),
                       bb.encode_text(phrase).select(0))  # fmt: skip
    insts = loc.propose(capture, phrase).instances
    return {
        "mask_max": presence_value("mask_max", out.presence_logit, None, None, out.mask_logits),
        INSTANCE_CONSENSUS: float(insts[0].score) if insts else 0.0,
    }


FREE_VIEWS = (4, 5, 6, 7)  # datagen's random viewpoints after the 4 rig cameras


def calibrate_backbone_presence(
    backbone,
    data_root,
    n_scenes: int = 150,
    seeds=(0, 1, 2),
    progress: bool = False,
    view_sets=None,
    moving_root=None,
    decoder=None,
    instances=None,
    vocab=None,
    more_roots=(),
    keep_samples: bool = False,
) -> dict:
    """-> {"rule", "threshold", "heldout_balanced_acc", "rules": {rule: (thr, acc)},
    "n_present", "n_absent"} (phrases), and where the free views were used, "rig_thresholds"
    {"wrist": the chosen rule's threshold fitted on the free views alone} with its held-out
    balanced accuracy ("rig_heldout_balanced_acc"). moving_root: a datagen folder of wrist
    viewpoints (``--viewpoints wrist``, training seeds) whose views 0-3 and 4-7 are the moving
    camera's captures instead of data_root's free views. decoder: a GASA decoder the Localizer
    runs (its instances' consensus), with ``instances`` (an InstanceConfig) if given. vocab:
    the query vocabulary (default ``scenes/objects.yaml``'s trained classes). more_roots: more
    datagen folders read as data_root is (rig views fixed, free views moving; shifted worlds'
    training scenes), their samples pooled with the others. keep_samples: also return every
    phrase's values ("samples": {rule: [...], "present": [...], "moving": [...]}) for study."""
    from tqdm import tqdm

    vocab = load_vocabulary() if vocab is None else vocab
    cfg = LocalizerConfig(decoder="none" if decoder is None else "gasa")
    if instances is not None:
        cfg = dataclasses.replace(cfg, instances=instances)
    loc = Localizer(backbone, decoder, build_provider("calibrated"), cfg)
    vals: dict[str, list[float]] = {r: [] for r in LOCALIZER_RULES}
    y: list[bool] = []
    moving: list[bool] = []  # the sample comes from a moving camera's views
    if view_sets is not None:  # explicit view sets: the free ones count as moving
        sources = [(data_root, tuple((vs, tuple(vs) == FREE_VIEWS) for vs in view_sets))]
    elif moving_root is not None:
        sources = [(data_root, ((RIG_VIEWS, False),)),
                   (moving_root, ((RIG_VIEWS, True), (FREE_VIEWS, True)))]  # fmt: skip
    else:
        sources = [(data_root, ((RIG_VIEWS, False), (FREE_VIEWS, True)))]
    sources += [(root, ((RIG_VIEWS, False), (FREE_VIEWS, True))) for root in more_roots]
    for root, sets in sources:
        scenes = islice(ShardStore(root).iter_scenes(), n_scenes)
        for scene in tqdm(scenes, total=n_scenes, unit="scene", disable=not progress):
            for (views, is_moving), seed in (
                (vs, s) for vs in sets if max(vs[0]) < scene.rgb.shape[0] for s in seeds
            ):
                capture = scene_capture(scene, views)
                objs = scene.objects_in(views)
                for ki, kind in enumerate(KINDS):
                    rng = np.random.default_rng([seed, scene.seed, ki, 99, views[0]])
                    q = sample_query(objs, vocab, "train", rng, kind=kind)
                    if q is None:
                        continue
                    p = parse_query(q.text)
                    phrases = [(p.target_phrase, q.present)]
                    if p.relation is not None:
                        phrases.append((p.reference_phrase, True))
                    for phrase, present in phrases:
                        v = localizer_presence_values(loc, capture, phrase)
                        for r in LOCALIZER_RULES:
                            vals[r].append(v[r])
                        y.append(bool(present))
                        moving.append(is_moving)
    ya = np.array(y)
    # a seeded random half (phrases come in a fixed kind order, so parity would not mix them)
    half = np.random.default_rng(0).permutation(len(ya)) < len(ya) // 2
    for h in (half, ~half):
        if ya[h].all() or not ya[h].any():
            raise ValueError(
                f"presence calibration needs present and absent phrases in both halves; got "
                f"{int(ya.sum())} present, {int((~ya).sum())} absent: use more scenes"
            )
    rule_vals = {r: np.array(vals[r]) for r in LOCALIZER_RULES}
    # both values in one logistic model, its weights fitted on the same half as thresholds
    weights = combined_weights(rule_vals["mask_max"], rule_vals[INSTANCE_CONSENSUS], ya, half)
    rule_vals[MASK_AND_CONSENSUS] = np.array([
        combined_presence(weights, m, c)
        for m, c in zip(rule_vals["mask_max"], rule_vals[INSTANCE_CONSENSUS], strict=True)
    ])  # fmt: skip
    res = fit_rules(rule_vals, ya, half, margin=True)
    out = {**best_rule(res), "n_present": int(ya.sum()), "n_absent": int((~ya).sum())}
    if out["rule"] == MASK_AND_CONSENSUS:
        out["weights"] = [float(w) for w in weights]
    # a moving camera (a wrist scan: closer, narrower views) sees objects less confidently
    # than the fixed rig: the chosen rule's own threshold on the free views alone
    mv = np.array(moving)
    if mv.any() and ya[mv].any() and not ya[mv].all():
        rule = out["rule"]
        sub = fit_rules({rule: rule_vals[rule][mv]}, ya[mv], half[mv], margin=True)[rule]
        out["rig_thresholds"] = {"wrist": sub[0]}
        out["rig_heldout_balanced_acc"] = {"wrist": sub[1]}
    if keep_samples:
        out["samples"] = {**vals, "present": y, "moving": moving}
    return out


def combined_weights(mask_max, consensus, present, half) -> tuple[float, float, float]:
    """The mask_and_consensus rule's (w0, w1, w2), fitted on the ``half`` samples: (n,) values
    of both rules and whether the phrase's object was there."""
    x = np.c_[
        [presence_logit(v) for v in mask_max[half]], [presence_logit(v) for v in consensus[half]]
    ]
    w = fit_logistic(x, present[half])
    return float(w[0]), float(w[1]), float(w[2])
