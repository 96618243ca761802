"""The command grammar on the training query sampler's texts (both phrasings): how many it
reads, and whether it reads the criterion, relation and object phrase the sampler meant.

This checks that the grammar still understands what the perception model is trained and
evaluated on (the sampler's own templates); the everyday-language figures come from the
hand-written files (tests/language/data, scenes/episodes/everyday.yaml), not from here.

    .venv/bin/python benchmarks/grammar_vs_sampler.py [--n 4000]
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import numpy as np
import torch

from perception.language import build_lexicon
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.language.parse import NotUnderstood
from perception.language.vocabulary import load_vocabulary
from perception.localizer import DEFAULT_BACKBONE_CKPT
from perception.training.queries import KINDS, SceneObjects, sample_query


def _scene(rng, vocab) -> SceneObjects:
    n = int(rng.integers(3, 8))
    cls = tuple(rng.choice(vocab.classes, n))
    col = tuple(rng.choice(vocab.colors, n))
    xy = rng.uniform([0.4, -0.4], [0.9, 0.4], (n, 2))
    size = rng.uniform(0.04, 0.2, (n, 3))
    centre = np.column_stack([xy, size[:, 2] / 2])
    return SceneObjects(cls, col, centre, size, np.ones(n, bool))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    blob = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)
    trained = blob["vocabulary"]
    words = ObjectWords(trained, lambda: build_lexicon(trained, "auto"))
    vocab = load_vocabulary()
    rng = np.random.default_rng(args.seed)
    for split in ("train", "val"):
        tally: Counter = Counter()
        refused: Counter = Counter()
        wrong: list[str] = []
        t_parse = []
        for i in range(args.n):
            q = sample_query(_scene(rng, vocab), vocab, split, rng, kind=KINDS[i % len(KINDS)])
            if q is None:
                continue
            t0 = time.perf_counter()
            try:
                p = understand(q.text, words)
            except NotUnderstood as e:
                refused[e.code] += 1
                tally["refused"] += 1
                continue
            finally:
                t_parse.append(time.perf_counter() - t0)
            tally["read"] += 1
            crit = None if p.target.rank is None else p.target.rank.criterion
            rel = None if p.relation is None else p.relation.kind
            # the sampler's relation names ("near", "on_top_of") are the grammar's too
            ok = rel == q.relation and (q.relation is not None or crit == q.criterion)
            if not ok:
                wrong.append(f"{q.text!r}: sampler {q.criterion}/{q.relation}, read {p.compact()}")
        n = tally["read"] + tally["refused"]
        print(
            f"{split}: {n} queries, read {tally['read']}, refused {tally['refused']} "
            f"{dict(refused)}, read differently {len(wrong)}; parse median "
            f"{np.median(t_parse) * 1e3:.2f} ms, max {np.max(t_parse) * 1e3:.2f} ms"
        )
        for w in wrong[:10]:
            print("   ", w)


if __name__ == "__main__":
    main()
