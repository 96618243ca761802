"""``triangulang train``: every training stage of the embedded perception model
(library: perception/training/stages.py).
"""

from __future__ import annotations

from perception.training.matching import QUALITIES
from perception.training.stages import (
    STAGES,
    run_cache,
    run_calibrate,
    run_decoder,
    run_finetune,
    run_pretrain,
    run_ship,
    run_text,
)


def add_arguments(parser) -> None:
    parser.add_argument("--config", required=True, help="recipe YAML (perception/training/configs)")
    parser.add_argument("--resume", action="store_true", help="continue from last.pt checkpoints")
    parser.add_argument(
        "--stage",
        choices=STAGES,
        action="append",
        help="run only these stages (repeatable); default: all",
    )
    parser.add_argument("--out", default=None, help="override the recipe's run folder")
    parser.add_argument(
        "--base", default=None, help="run folder whose text cache, pretrain/ and cache/ to reuse"
    )
    parser.add_argument(
        "--decoder-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="decoder config override, e.g. kernel=none (repeatable)",
    )
    parser.add_argument(
        "--decoder-train-set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="decoder TrainConfig override, e.g. lr=1e-4 (repeatable)",
    )
    parser.add_argument(
        "--decoder-quality",
        default=None,
        choices=list(QUALITIES),
        help="the confidences' quality target (perception/training/matching.py); default: the "
        "recipe's",
    )
    parser.add_argument(
        "--backbone",
        default=None,
        help="the frozen backbone the decoder trains on (registered name, e.g. sam3; default: "
        "the recipe's, else the sim backbone it trains)",
    )
    parser.add_argument(
        "--backbone-weights", default=None, help="local weights of --backbone (sam3: a folder)"
    )
    parser.add_argument("--no-progress", action="store_true", help="no tqdm bar")


def run(args) -> int:
    import dataclasses

    import yaml

    from perception.training.config import BackboneChoice, load_config
    from perception.weights import backbone_kwargs

    try:
        cfg = load_config(args.config, out=args.out, base=args.base)
        if args.backbone is not None or args.backbone_weights is not None:
            name = args.backbone or cfg.backbone.name
            cfg = dataclasses.replace(cfg, backbone=BackboneChoice(name, args.backbone_weights))
            cfg.__post_init__()  # the recipe's stages checked against the new backbone
        if cfg.backbone.name != "sim":  # a bad weights path: one line, before any stage runs
            backbone_kwargs(cfg.backbone.name, cfg.backbone.weights)
    except (OSError, ValueError, TypeError, yaml.YAMLError) as e:  # a bad recipe: one line
        print(f"error: {e}")
        return 2
    if args.decoder_set:
        over = dict(cfg.decoder.overrides)
        for kv in args.decoder_set:
            k, sep, v = kv.partition("=")
            if not sep:
                raise ValueError(f"--decoder-set wants KEY=VALUE, got {kv!r}")
            over[k] = yaml.safe_load(v)
        cfg = dataclasses.replace(cfg, decoder=dataclasses.replace(cfg.decoder, overrides=over))
    if args.decoder_train_set:
        tr = {}
        for kv in args.decoder_train_set:
            k, sep, v = kv.partition("=")
            if not sep:
                raise ValueError(f"--decoder-train-set wants KEY=VALUE, got {kv!r}")
            tr[k] = yaml.safe_load(v)
        new_train = dataclasses.replace(cfg.decoder.train, **tr)
        cfg = dataclasses.replace(cfg, decoder=dataclasses.replace(cfg.decoder, train=new_train))
    if args.decoder_quality is not None:
        cfg = dataclasses.replace(
            cfg, decoder=dataclasses.replace(cfg.decoder, quality=args.decoder_quality)
        )
    stages = args.stage or list(STAGES)
    progress = not args.no_progress
    for s in STAGES:
        if s not in stages:
            continue
        print(f"== stage {s}", flush=True)
        try:
            _run_stage(s, cfg, args.resume, progress)
        except FileNotFoundError as e:  # an earlier stage or run not there: one line
            print(f"error: {e}")
            return 2
    return 0


def _run_stage(s: str, cfg, resume: bool, progress: bool) -> None:
    if s == "text":
        run_text(cfg)
    elif s == "pretrain":
        run_pretrain(cfg, resume, progress)
    elif s == "finetune":
        run_finetune(cfg, resume, progress)
    elif s == "cache":
        run_cache(cfg, progress)
    elif s == "decoder":
        run_decoder(cfg, resume, progress)
    elif s == "calibrate":
        run_calibrate(cfg)
    else:
        run_ship(cfg)
