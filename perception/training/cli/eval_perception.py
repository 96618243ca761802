"""``triangulang eval-perception``: the perception evaluation protocol on the val split
(library: perception/training/eval.py).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from perception.instances import InstanceConfig
from perception.training.eval import evaluate
from perception.training.eval_query import Evaluator, Variant


def _unit_interval(text: str) -> float:
    """argparse type: a float in [0, 1] (a bad value is a one-line usage error)."""
    try:
        v = float(text)
    except ValueError:
        v = -1.0
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"want a number in [0, 1], got {text!r}")
    return v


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
        help="scenes also run with pose-free geometry (backbone alone and the full model)",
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
        "--default-only",
        action="store_true",
        help="only the shipped default's row (backbone alone, with the lexicon): a quick check, "
        "e.g. of a selection change on training scenes with --data data/train --phrasing train",
    )
    parser.add_argument(
        "--min-score",
        type=float,
        default=0.3,
        help="instance member: confidence >= this (InstanceConfig.score_threshold)",
    )
    parser.add_argument(
        "--duplicate-cover",
        type=_unit_interval,
        default=InstanceConfig.duplicate_cover,
        help="two masks of one view are one proposal when this share of either lies inside "
        "the other (InstanceConfig.duplicate_cover; 1 disables)",
    )


def run(args) -> int:
    from perception.backbones.sim_backbone import SimBackbone
    from perception.modeling.build import load_decoder
    from perception.training.report import write_markdown
    from perception.training.vocab import load_vocabulary

    torch.set_num_threads(args.threads)
    ck = Path(args.checkpoints)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    backbone = SimBackbone(checkpoint=ck / "sim_backbone.pt")
    variants = [Variant("backbone alone", None, posefree=True)]
    if args.default_only and args.ablation:
        raise ValueError("--default-only runs no decoder: drop --ablation")
    if not args.default_only:
        variants += [
            Variant("backbone alone, no lexicon", None, lexicon=False),
            Variant("full", load_decoder(str(ck / "gasa_decoder.pt")), posefree=True),
        ]
    for spec in args.ablation:
        name, _, path = spec.partition("=")
        if not path:
            raise ValueError(f"--ablation wants NAME=PATH, got {spec!r}")
        variants.append(Variant(name, load_decoder(path)))
    instances = InstanceConfig(score_threshold=args.min_score, duplicate_cover=args.duplicate_cover)
    evaluator = Evaluator(backbone, variants, instances)
    res = evaluate(
        evaluator,
        args.data,
        args.scenes,
        args.seeds,
        args.posefree_scenes,
        load_vocabulary(),
        phrasing=args.phrasing,
    )
    res["checkpoints"], res["data"] = str(ck), str(args.data)
    (out / "metrics.json").write_text(json.dumps(res, indent=1))
    (out / "metrics.md").write_text(write_markdown(res))
    print((out / "metrics.md").read_text())
    return 0
