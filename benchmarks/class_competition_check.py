"""How often a backbone's own class phrase wins an object: for every object of a datagen folder's
views (>= 30 pixels), the class word whose mask is most probable over its pixels, per class,
with the classes it loses to (the Localizer's class competition in miniature).

    python benchmarks/class_competition_check.py data/val_shift_shapes \\
        --checkpoint perception/checkpoints/sim_backbone.pt [--scenes 60] [--markdown]

Reads the backbone's text table beside it when it holds the class words, else MiniLM (local).
"""

from __future__ import annotations

import argparse
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np
import torch

from perception.backbones.sim_backbone import SimBackbone
from perception.training.lookalikes import object_class_scores
from perception.training.pretrain import ViewStore
from perception.training.vocab import load_vocabulary


def competition_table(scores, classes, novel) -> list[dict]:
    """scores: [(class index, (C,) scores)] -> one row per class with objects."""
    wins, n, lost = Counter(), Counter(), defaultdict(Counter)
    for ci, sc in scores:
        n[ci] += 1
        best = int(np.argmax(sc))
        wins[ci] += best == ci
        if best != ci:
            lost[ci][classes[best]] += 1
    return [
        {"class": classes[ci], "novel": classes[ci] in novel, "objects": n[ci],
         "own_wins": wins[ci] / n[ci], "loses_to": lost[ci].most_common(3)}
        for ci in range(len(classes)) if n[ci]
    ]  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("data", help="a datagen folder")
    ap.add_argument("--checkpoint", default="perception/checkpoints/sim_backbone.pt")
    ap.add_argument("--scenes", type=int, default=60)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    for p in (Path(args.data), Path(args.checkpoint)):
        if not p.exists():
            raise SystemExit(f"error: no {p}")
    torch.set_num_threads(2)
    base = load_vocabulary()
    vocab = base.with_novel()
    backbone = SimBackbone(checkpoint=args.checkpoint)  # its text table, else MiniLM
    net, text = backbone.net, backbone.text_encoder
    store = ViewStore.load(args.data, args.scenes)
    scores = list(object_class_scores(net, store, text, vocab, range(store.rgb.shape[0])))
    novel = set(vocab.classes) - set(base.classes)
    rows = competition_table(scores, list(vocab.classes), novel)
    total = sum(r["objects"] for r in rows)
    overall = sum(r["own_wins"] * r["objects"] for r in rows) / max(total, 1)
    if args.markdown:
        print("| class | novel | objects | own phrase wins | loses to |\n|---|---|---|---|---|")
    for r in rows:
        lost = ", ".join(f"{c} {k}" for c, k in r["loses_to"])
        if args.markdown:
            print(f"| {r['class']} | {'yes' if r['novel'] else ''} | {r['objects']} | "
                  f"{100 * r['own_wins']:.0f}% | {lost} |")  # fmt: skip
        else:
            print(f"{r['class']:10s} {'N' if r['novel'] else ' '} n={r['objects']:4d} "
                  f"own wins {100 * r['own_wins']:5.1f}%  loses to {lost}")  # fmt: skip
    print(f"all: own phrase wins {100 * overall:.1f}% of {total} objects")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
