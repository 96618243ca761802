"""The val queries the shipped default gets wrong, and the held-out words in them.

Runs the eval protocol's queries (``triangulang eval-perception``: the same scenes, seeds and
query sampler) through the default Localizer (backbone alone, WordNet lexicon, calibrated
geometry) and prints every query that is not correctly grounded with the Localizer's status,
message and substitutions, then, for every held-out word, in how many of its queries it failed.
With ``--without WORD ...`` it also prints the protocol's main metrics over all queries and over
the queries that contain none of those words: a diagnostic of what the words cost, not a score.

    .venv/bin/python benchmarks/grounding_failures.py [--phrasing val|train] [--scenes 100]
        [--without block dish]
"""

from __future__ import annotations

import argparse
from collections import Counter
from itertools import islice

import numpy as np
import torch

from perception.backbones.sim_backbone import SimBackbone
from perception.language.vocabulary import load_vocabulary
from perception.training.data import ShardStore
from perception.training.eval import score_query, summarize
from perception.training.eval_query import RIG_VIEWS, Evaluator, SceneContext, Variant
from perception.training.queries import KINDS, sample_query


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data/val")
    ap.add_argument("--checkpoint", default="perception/checkpoints/sim_backbone.pt")
    ap.add_argument("--phrasing", default="val", choices=["val", "train"])
    ap.add_argument("--scenes", type=int, default=100)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--without", nargs="*", default=[], metavar="WORD")
    args = ap.parse_args()
    torch.set_num_threads(1)
    vocab = load_vocabulary()
    held = set(vocab.held_out_words())
    ev = Evaluator(SimBackbone(checkpoint=args.checkpoint), [Variant("default")])
    total, failed = Counter(), Counter()
    n = n_fail = 0
    recs: list[tuple[set, dict]] = []
    for scene in islice(ShardStore(args.data).iter_scenes(), args.scenes):
        ctx = SceneContext(scene, posefree=False)
        objs = scene.objects_in(RIG_VIEWS)
        for seed in args.seeds:
            for ki, kind in enumerate(KINDS):  # the eval's own sampling order and seeds
                q = sample_query(
                    objs,
                    vocab,
                    args.phrasing,
                    np.random.default_rng([seed, scene.seed, ki]),
                    kind=kind,
                )
                if q is None:
                    continue
                res = ev.run(ev.variants[0], ctx, "calibrated", q.text)
                rec = score_query(ctx, q, res, "calibrated", tuple(held))
                ok = rec["ground_ok"]
                words = set(q.text.split()) & held
                recs.append((set(q.text.split()), rec))
                n += 1
                total.update(words)
                if not ok:
                    n_fail += 1
                    failed.update(words)
                    subs = ", ".join(f"{s.word}->{s.concept}" for s in res.substitutions)
                    print(f"{kind:11s} {q.text!r:55s} {res.status:9s} [{subs}] {res.message[:70]}")
    print(f"\n{n_fail} of {n} queries not correctly grounded")
    print("held-out word: failed / queries with it")
    for w, t in total.most_common():
        print(f"  {w:10s} {failed[w]:3d} / {t}")
    if args.without:
        drop = set(args.without)
        keys = ("miou", "oracle_gap", "grounding", "grounding_qualifier", "grounding_relation")
        keys += ("absent_rejected", "false_rejection")
        for label, rs in (
            ("all queries", [r for _, r in recs]),
            (f"without {' / '.join(sorted(drop))}", [r for w, r in recs if not w & drop]),
        ):
            m = summarize(rs)
            cells = ", ".join(f"{k} {m[k]:.3f}" for k in keys)
            print(f"{label} (n={len(rs)}): {cells}")


if __name__ == "__main__":
    main()
