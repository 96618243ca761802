"""``triangulang eval-perception --split val --out DIR``: the issue-5 protocol on held-out scenes.

For each val scene (the 4 rig views, default resolution) and each query-sampling seed, one query
of every kind (class, color_class, qualifier, relation, absent; val vocabulary: held-out
synonyms, colour-class combinations and reworded spatial phrases) runs through every variant's
``Localizer.locate`` (eval_query.py), the code episodes run: text conditioning, decoder (or the
backbone's mask split into connected components), 3D instances, presence gates of target and
reference, ambiguity check and spatial selection (robot convention). Variants: "backbone
alone" (the shipped default), the shipped decoder ("full") and every ablation decoder given.

Metrics (mean and std over seeds): mIoU / mAcc of the commanded instance (per view where it is
visible, image resolution; mAcc = per-class mean recall; 0 where nothing was found), oracle
mIoU (best proposal per view) and the gap; grounding accuracy overall and per kind (status
"found" and the fused centre's nearest GT object is the commanded one, within 6 cm; absent:
"not found"); absent rejection and false rejection ("not found" for a present target) rates,
and the rate of "ambiguous" answers; localization error of correctly grounded queries (median,
p90, within 1/2/5 cm) for the chosen-view centroid and the fused centroid, with calibrated
geometry, and with pose-free geometry (PoseFreeProvider, no poses given, view-0 frame; the
backbone alone and the full model, on class, colour + class and absent queries).
"""

from __future__ import annotations

from itertools import islice

import numpy as np

from perception.training.eval_query import RIG_VIEWS, Evaluator, SceneContext, Variant
from perception.training.queries import KINDS, sample_query

__all__ = ["Evaluator", "Variant", "evaluate", "score_query", "summarize"]

GROUND_RADIUS_M = 0.06


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 0.0


def uses_held_out_words(text: str, held_out_words) -> bool:
    """Whether the query names a colour or class with a word no training query contains."""
    words = set(text.lower().replace(",", " ").split())
    return bool(words & set(held_out_words))


def score_query(ctx, q, res, geo_name, held_out_words=()) -> dict:
    """One query's record from the Localizer's answer ``res`` (see module docstring)."""
    from perception.result import AMBIGUOUS, FOUND

    found = res.status == FOUND
    rec = {
        "kind": q.kind,
        "present": q.present,
        "found": found,
        "ambiguous": res.status == AMBIGUOUS,
        "held_out": uses_held_out_words(q.text, held_out_words),
    }
    objs = ctx.scene.objects
    if not q.present:
        rec["ground_ok"] = not found and not rec["ambiguous"]
        return rec
    gt = ctx.gt_masks == q.primary + 1  # (N, H, W)
    vis = gt.reshape(gt.shape[0], -1).sum(1) > 0
    props = res.proposal_probs
    if props is None:  # refused before perception (not understood): no proposal at all
        props = np.zeros((gt.shape[0], 1, *gt.shape[1:]), np.float32)
    ious, oracle, recall = [], [], []
    for n in np.flatnonzero(vis):
        pred = res.masks[n] if found else np.zeros_like(gt[n])
        ious.append(_iou(pred, gt[n]))
        recall.append(float(np.logical_and(pred, gt[n]).sum() / gt[n].sum()))
        oracle.append(max(_iou(props[n, m] > 0.5, gt[n]) for m in range(props.shape[1])))
    rec.update(iou=ious, oracle=oracle, recall=recall, cls=objs.cls[q.primary])
    centres = ctx.centres_m[geo_name]
    ok = False
    if found:
        d = np.linalg.norm(centres - res.centroid_m, axis=1)
        ok = int(np.argmin(d)) == q.primary and d[q.primary] < GROUND_RADIUS_M
        if ok:
            c = centres[q.primary]
            rec["err_fused"] = float(np.linalg.norm(res.centroid_m - c))
            if res.centroid_view_m is not None:
                rec["err_view"] = float(np.linalg.norm(res.centroid_view_m - c))
    rec["ground_ok"] = ok
    return rec


def summarize(records: list[dict]) -> dict:
    """Metrics of one (variant, seed, geometry) from its query records."""
    pres = [r for r in records if r["present"]]
    absent = [r for r in records if not r["present"]]
    ious = [x for r in pres for x in r["iou"]]
    orac = [x for r in pres for x in r["oracle"]]
    by_cls: dict[str, list] = {}
    for r in pres:
        by_cls.setdefault(r["cls"], []).extend(r["recall"])
    m = {
        "n_queries": len(records),
        "miou": _mean(ious),
        "oracle_miou": _mean(orac),
        "macc": _mean([np.mean(v) for v in by_cls.values() if v]),
        "grounding": _mean([r["ground_ok"] for r in records]),
        "absent_rejected": _mean([not r["found"] for r in absent]),
        "false_rejection": _mean([not r["found"] and not r["ambiguous"] for r in pres]),
        "ambiguous": _mean([r["ambiguous"] for r in records]),
    }
    m["oracle_gap"] = m["oracle_miou"] - m["miou"]
    for k in KINDS:
        m[f"grounding_{k}"] = _mean([r["ground_ok"] for r in records if r["kind"] == k])
    for tag, held in (("seen_words", False), ("held_out_words", True)):
        sub = [r for r in records if r.get("held_out", False) == held]
        m[f"share_{tag}"] = len(sub) / max(1, len(records))
        m[f"grounding_{tag}"] = _mean([r["ground_ok"] for r in sub])
        m[f"miou_{tag}"] = _mean([x for r in sub if r["present"] for x in r["iou"]])
    for src in ("view", "fused"):
        e = np.array([r[f"err_{src}"] for r in pres if f"err_{src}" in r])
        if len(e):
            m[f"loc_{src}_median_cm"] = float(np.median(e) * 100)
            m[f"loc_{src}_p90_cm"] = float(np.percentile(e, 90) * 100)
            for cm in (1, 2, 5):
                m[f"loc_{src}_within_{cm}cm"] = float(np.mean(e < cm / 100))
    return m


def _std(x) -> float:
    x = np.array([float(v) for v in x])
    x = x[np.isfinite(x)]
    return float(np.std(x)) if len(x) else float("nan")


def _mean(x) -> float:
    x = [float(v) for v in x]
    return float(np.mean(x)) if x else float("nan")


def evaluate(
    evaluator,
    data_root,
    n_scenes,
    seeds,
    posefree_scenes,
    vocab,
    progress=True,
    phrasing: str = "val",
) -> dict:
    """evaluator: an eval_query.Evaluator. phrasing: "val" (the held-out vocabulary and
    phrasings: the issue's protocol) or "train" (training words on the held-out scenes)."""
    from tqdm import tqdm

    from perception.geometry.base import GeometryError
    from perception.training.data import ShardStore

    store = ShardStore(data_root)
    held = vocab.held_out_words()
    recs: dict[tuple, list] = {}
    times, pf_tried, pf_errors = [], 0, []
    i = 0
    for scene in tqdm(
        islice(store.iter_scenes(), n_scenes), total=n_scenes, unit="scene", disable=not progress
    ):
        ctx = SceneContext(scene, posefree=i < posefree_scenes)
        geos = list(ctx.captures)
        if "posefree" in geos:
            pf_tried += 1
        objs = scene.objects_in(RIG_VIEWS)
        for seed in seeds:
            for ki, kind in enumerate(KINDS):
                rng = np.random.default_rng([seed, scene.seed, ki])
                q = sample_query(objs, vocab, phrasing, rng, kind=kind)
                if q is None:
                    continue
                for vi, var in enumerate(evaluator.variants):
                    for gname in list(geos):
                        if gname != "calibrated" and (
                            not var.posefree or kind not in ("class", "color_class", "absent")
                        ):
                            continue
                        try:
                            res = evaluator.run(var, ctx, gname, q.text)
                        except GeometryError as e:  # views do not overlap enough
                            pf_errors.append(f"{type(e).__name__}: {e}"[:120])
                            geos.remove(gname)
                            continue
                        if vi == 0 and gname == "calibrated":
                            times.append(res.timings_s["total"])
                        recs.setdefault((var.name, seed, gname), []).append(
                            score_query(ctx, q, res, gname, held)
                        )
        i += 1
    out: dict = {
        "scenes": i,
        "seeds": list(seeds),
        "phrasing": phrasing,
        "query_ms_median": float(np.median(times) * 1e3) if times else None,
        "posefree_scenes_tried": pf_tried,
        "posefree_failures": len(pf_errors),
        "posefree_first_errors": pf_errors[:3],
        "variants": {},
    }
    for (name, seed, gname), rs in recs.items():
        out["variants"].setdefault(name, {}).setdefault(gname, {})[str(seed)] = summarize(rs)
    for geos_ in out["variants"].values():
        for per_seed in geos_.values():
            keys = next(iter(per_seed.values())).keys()
            per_seed["mean"] = {kk: _mean([s[kk] for s in per_seed.values()]) for kk in keys}
            seeds_ = [s for kk2, s in per_seed.items() if kk2 != "mean"]
            per_seed["std"] = {kk: _std([s[kk] for s in seeds_]) for kk in keys}
    return out
