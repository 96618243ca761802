"""``triangulang eval-perception --split val --out DIR``: the issue-5 protocol on held-out scenes.

For each val scene (the 4 rig views, default resolution) and each query-sampling seed, one query
of every kind (class, color_class, qualifier, relation, absent; val vocabulary: held-out
synonyms, colour-class combinations and reworded spatial phrases) runs through every variant:
backbone conditioning on the parsed target phrase, decoder, 3D-merged candidates
(candidates.py), presence gate (mean over views of the presence probability < 0.5 = "not
found"; the per-view target is "visible in this view", so the max would over-report),
spatial selection (perception.spatial, robot convention; relations run the reference phrase as
a second query). Variants: the shipped decoder ("full") and every ablation decoder given, plus
"backbone alone" (its single mask per view split into connected components, no decoder).

Metrics (mean and std over seeds): mIoU / mAcc of the commanded instance (per view where it is
visible, image resolution; mAcc = per-class mean recall), oracle mIoU (best query per view) and
the gap; grounding accuracy overall and per kind (selected instance nearest GT object is the
commanded one, within 6 cm; absent: rejected); absent rejection and false rejection rates;
localization error of correctly grounded queries (median, p90, within 1/2/5 cm) for the
chosen-view centroid, the fused centroid and the decoder's centroid head, with calibrated
geometry, and with pose-free geometry (PoseFreeProvider, view-0 frame; the full model and the
backbone alone).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import torch

from perception.training.eval_query import (
    MEMBER_RULE,
    RIG_VIEWS,
    BackboneVariant,
    DecoderVariant,
    SceneContext,
    run_query,
)
from perception.training.matching import to_frame
from perception.training.queries import KINDS, sample_query

__all__ = ["BackboneVariant", "DecoderVariant", "evaluate", "run_query", "summarize"]

GROUND_RADIUS_M = 0.06


def add_arguments(parser) -> None:
    parser.add_argument("--split", default="val", choices=["val"], help="evaluation split")
    parser.add_argument("--out", required=True, help="folder for metrics.json and metrics.md")
    parser.add_argument("--data", default="data/val", help="val datagen folder")
    parser.add_argument(
        "--checkpoints",
        default="perception/checkpoints",
        help="folder with sim_backbone.pt and gasa_decoder.pt (the full model)",
    )
    parser.add_argument(
        "--ablation",
        action="append",
        default=[],
        metavar="NAME=PATH",
        help="extra decoder checkpoint to evaluate side by side (repeatable)",
    )
    parser.add_argument("--scenes", type=int, default=100, help="val scenes to use")
    parser.add_argument(
        "--seeds", type=int, nargs="+", default=[0, 1, 2], help="query-sampling seeds"
    )
    parser.add_argument(
        "--posefree-scenes",
        type=int,
        default=30,
        help="scenes also run with pose-free geometry (full model)",
    )
    parser.add_argument(
        "--phrasing",
        default="val",
        choices=["val", "train"],
        help="query words: val = held-out synonyms, combinations and phrasings (the protocol); "
        "train = training words on the held-out scenes",
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument(
        "--min-score", type=float, default=0.3, help="candidate member: confidence >= this ..."
    )
    parser.add_argument(
        "--rel-score",
        type=float,
        default=0.0,
        help="... and >= this x the best confidence in that view",
    )
    parser.add_argument(
        "--text-cache",
        default=None,
        help="a train run's text_cache.pt to reuse (else MiniLM encodes ~1.4k phrases)",
    )


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    u = np.logical_or(a, b).sum()
    return float(np.logical_and(a, b).sum() / u) if u else 0.0


def uses_held_out_words(text: str, held_out_words) -> bool:
    """Whether the query names a colour or class with a word no training query contains."""
    words = set(text.lower().replace(",", " ").split())
    return bool(words & set(held_out_words))


def score_query(ctx, q, chosen, probs, geo_name, geo, held_out_words=()) -> dict:
    """One query's record (see module docstring)."""
    rec = {
        "kind": q.kind,
        "present": q.present,
        "found": chosen is not None,
        "held_out": uses_held_out_words(q.text, held_out_words),
    }
    objs = ctx.scene.objects
    if not q.present:
        rec["ground_ok"] = chosen is None
        return rec
    gt = ctx.gt_masks == q.primary + 1  # (N, H, W)
    vis = gt.reshape(gt.shape[0], -1).sum(1) > 0
    ious, oracle, recall = [], [], []
    for n in np.flatnonzero(vis):
        pred = (
            (chosen.members[n][0] > 0.5)
            if chosen is not None and n in chosen.members
            else (np.zeros_like(gt[n]))
        )
        ious.append(_iou(pred, gt[n]))
        recall.append(float(np.logical_and(pred, gt[n]).sum() / gt[n].sum()))
        oracle.append(max(_iou(probs[n, m] > 0.5, gt[n]) for m in range(probs.shape[1])))
    rec.update(iou=ious, oracle=oracle, recall=recall, cls=objs.cls[q.primary])
    centres = (
        to_frame(np.linalg.inv(geo["T_frame_world"]), objs.center_m)
        if geo_name != "calibrated"
        else objs.center_m
    )
    ok = False
    if chosen is not None:
        d = np.linalg.norm(centres - chosen.centroid_m, axis=1)
        ok = int(np.argmin(d)) == q.primary and d[q.primary] < GROUND_RADIUS_M
        if ok:
            c = centres[q.primary]
            rec["err_fused"] = float(np.linalg.norm(chosen.centroid_m - c))
            if chosen.view_centroid_m is not None:
                rec["err_view"] = float(np.linalg.norm(chosen.view_centroid_m - c))
            if chosen.head_centroid_m is not None:
                rec["err_head"] = float(np.linalg.norm(chosen.head_centroid_m - c))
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
        "false_rejection": _mean([not r["found"] for r in pres]),
    }
    m["oracle_gap"] = m["oracle_miou"] - m["miou"]
    for k in KINDS:
        m[f"grounding_{k}"] = _mean([r["ground_ok"] for r in records if r["kind"] == k])
    for tag, held in (("seen_words", False), ("held_out_words", True)):
        sub = [r for r in records if r.get("held_out", False) == held]
        m[f"share_{tag}"] = len(sub) / max(1, len(records))
        m[f"grounding_{tag}"] = _mean([r["ground_ok"] for r in sub])
        m[f"miou_{tag}"] = _mean([x for r in sub if r["present"] for x in r["iou"]])
    for src in ("view", "fused", "head"):
        e = np.array([r[f"err_{src}"] for r in pres if f"err_{src}" in r])
        if len(e):
            m[f"loc_{src}_median_cm"] = float(np.median(e) * 100)
            m[f"loc_{src}_p90_cm"] = float(np.percentile(e, 90) * 100)
            for cm in (1, 2, 5):
                m[f"loc_{src}_within_{cm}cm"] = float(np.mean(e < cm / 100))
    return m


def _mean(x) -> float:
    x = [float(v) for v in x]
    return float(np.mean(x)) if x else float("nan")


def evaluate(
    variants,
    net,
    data_root,
    n_scenes,
    seeds,
    posefree_scenes,
    vocab,
    progress=True,
    phrasing: str = "val",
) -> dict:
    """phrasing: "val" (the held-out vocabulary and phrasings: the issue's protocol) or
    "train" (training words on the held-out scenes)."""
    from tqdm import tqdm

    from perception.training.data import ShardStore

    store = ShardStore(data_root)
    held = vocab.held_out_words()
    recs: dict[tuple, list] = {}
    times, pf_tried, pf_errors = [], 0, []
    bar = tqdm(total=n_scenes, unit="scene", disable=not progress)
    i = 0
    for k in range(len(store)):
        for scene in store.scenes(k):
            if i >= n_scenes:
                break
            ctx = SceneContext(net, scene, posefree=i < posefree_scenes)
            if i < posefree_scenes:
                pf_tried += 1
                if ctx.posefree_error:
                    pf_errors.append(ctx.posefree_error[:120])
            objs = scene.objects_in(RIG_VIEWS)
            for seed in seeds:
                for ki, kind in enumerate(KINDS):
                    rng = np.random.default_rng([seed, scene.seed, ki])
                    q = sample_query(objs, vocab, phrasing, rng, kind=kind)
                    if q is None:
                        continue
                    for vi, var in enumerate(variants):
                        for gname, geo in ctx.geo.items():
                            posefree_variant = vi == 0 or isinstance(var, BackboneVariant)
                            if gname != "calibrated" and (
                                not posefree_variant
                                or kind not in ("class", "color_class", "absent")
                            ):
                                continue
                            t0 = time.perf_counter()
                            chosen, probs, _ = run_query(var, ctx, q.text, geo)
                            if vi == 0 and gname == "calibrated":
                                times.append(time.perf_counter() - t0)
                            recs.setdefault((var.name, seed, gname), []).append(
                                score_query(ctx, q, chosen, probs, gname, geo, held)
                            )
            i += 1
            bar.update(1)
        if i >= n_scenes:
            break
    bar.close()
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
    for geos in out["variants"].values():
        for per_seed in geos.values():
            keys = next(iter(per_seed.values())).keys()
            per_seed["mean"] = {kk: _mean([s[kk] for s in per_seed.values()]) for kk in keys}
            per_seed["std"] = {
                kk: float(np.nanstd([s[kk] for kk2, s in per_seed.items() if kk2 not in ("mean",)]))
                for kk in keys
            }
    return out


def run(args) -> int:
    from perception.training.cache import load_backbone_net
    from perception.training.decoder_task import load_decoder
    from perception.training.report import write_markdown
    from perception.training.textcache import TextCache
    from perception.training.vocab import load_vocabulary

    torch.set_num_threads(args.threads)
    MEMBER_RULE.update(min_score=args.min_score, rel_score=args.rel_score)
    ck = Path(args.checkpoints)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vocab = load_vocabulary()
    if args.text_cache and not (out / "text_cache.pt").exists():
        import shutil

        shutil.copy2(args.text_cache, out / "text_cache.pt")
    text = TextCache.load_or_build(out / "text_cache.pt", vocab, splits=(args.phrasing,))
    net = load_backbone_net(ck / "sim_backbone.pt")
    variants = [DecoderVariant("full", load_decoder(ck / "gasa_decoder.pt"), net, text)]
    for spec in args.ablation:
        name, _, path = spec.partition("=")
        if not path:
            raise ValueError(f"--ablation wants NAME=PATH, got {spec!r}")
        variants.append(DecoderVariant(name, load_decoder(path), net, text))
    # a calibrated rule that reads only the backbone applies to the backbone alone as well
    rule = getattr(variants[0].decoder, "presence_rule", "")
    if rule in ("backbone_max", "mask_max"):
        variants.append(BackboneVariant(net, text, rule, variants[0].threshold))
    else:
        variants.append(BackboneVariant(net, text))
    res = evaluate(
        variants,
        net,
        args.data,
        args.scenes,
        args.seeds,
        args.posefree_scenes,
        vocab,
        phrasing=args.phrasing,
    )
    res["checkpoints"] = str(ck)
    (out / "metrics.json").write_text(json.dumps(res, indent=1))
    (out / "metrics.md").write_text(write_markdown(res))
    print((out / "metrics.md").read_text())
    return 0
