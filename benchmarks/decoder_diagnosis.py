"""Why the GASA decoder's selection fails: its queries scored as a detector (issue 18).

    python benchmarks/decoder_diagnosis.py --decoder NAME=PATH [--decoder NAME=PATH ...] \
        [--n 400] [--seed 11] [--cache runs/sim/cache/val] [--out DIR]

Each decoder runs on the same val samples of the feature cache (held-out scenes, 4 rig views, the
val phrasing); the metrics are ``perception.training.quick_eval``'s (its docstring says what
each one counts). The cache is the run's (`triangulang train --config ... --stage cache`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from perception.modeling.build import load_decoder
from perception.training.cache import load_backbone_net
from perception.training.features import open_features
from perception.training.quick_eval import quick_eval
from perception.training.textcache import TextCache
from perception.training.vocab import load_vocabulary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--decoder", action="append", required=True, metavar="NAME=PATH")
    ap.add_argument("--cache", default="runs/sim/cache/val")
    ap.add_argument("--backbone", default="perception/checkpoints/sim_backbone.pt")
    ap.add_argument("--text-cache", default="runs/sim/text_cache.pt")
    ap.add_argument("--n", type=int, default=400)
    ap.add_argument("--seed", type=int, default=11)
    ap.add_argument("--out", default=None, help="folder for diagnosis.json / .md")
    args = ap.parse_args()
    specs = [s.partition("=") for s in args.decoder]
    bad = [s for s, _, p in specs if not p]
    if bad:
        raise SystemExit(f"error: --decoder wants NAME=PATH, got {bad[0]!r}")
    missing = [p for _, _, p in specs if not Path(p).is_file()] + [
        p for p in (args.cache, args.backbone) if not Path(p).exists()
    ]
    if missing:
        raise SystemExit(f"error: not found: {missing[0]}")
    torch.set_num_threads(2)
    vocab = load_vocabulary()
    text = TextCache.load_or_build(Path(args.text_cache), vocab)
    feats = open_features(args.cache, net=load_backbone_net(args.backbone), text_cache=text)
    rows = {}
    for name, _, path in specs:
        rows[name] = quick_eval(load_decoder(path), feats, vocab, n=args.n, seed=args.seed)
    keys = list(next(iter(rows.values())))
    lines = ["| metric | " + " | ".join(rows) + " |", "|---|" + "---|" * len(rows)]
    lines += [f"| {k} | " + " | ".join(f"{r[k]:.3f}" for r in rows.values()) + " |" for k in keys]
    print("\n".join(lines))
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "diagnosis.json").write_text(json.dumps({"n": args.n, "seed": args.seed,
                                                        "rows": rows}, indent=1))  # fmt: skip
        (out / "diagnosis.md").write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
