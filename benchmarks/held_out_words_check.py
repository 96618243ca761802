"""How well the frozen MiniLM text encoder maps each held-out word to its concept.

The validation split names colours and classes with words no training query contains
(``perception.training.vocab``: the first synonym of every colour and class). The sim backbone
only ever saw the training words, so a held-out word can work at best when MiniLM puts it
nearer the right training words than any other concept's. For every held-out word this prints
its three nearest training words (cosine of the pooled, normalised sentence embeddings) and
whether the nearest one names the right colour / class, then the counts.

    .venv/bin/python benchmarks/held_out_words_check.py
"""

from __future__ import annotations

import torch

from perception.backbones.text import MiniLMTextEncoder
from perception.training.vocab import load_vocabulary


def main() -> None:
    torch.set_num_threads(1)
    vocab = load_vocabulary()
    enc = MiniLMTextEncoder()
    groups = (
        ("colour", vocab.colors, vocab.color_synonyms, vocab.color_words),
        ("class", vocab.classes, vocab.class_synonyms, vocab.class_words),
    )
    for kind, names, synonyms, words_of in groups:
        # every training word of this kind, with the concept it names
        train = [(w, n) for n in names for w in words_of(n, "train")]
        E = enc.encode([w for w, _ in train]).pooled
        right = 0
        for n in names:
            if not synonyms[n]:
                continue
            held = synonyms[n][0]
            sims = (E @ enc.encode([held]).pooled.T)[:, 0]
            top = sims.topk(3)
            best = train[int(top.indices[0])][1]
            right += best == n
            pairs = zip(top.values.tolist(), top.indices.tolist(), strict=True)
            near = ", ".join(f"{train[i][0]} {v:.2f}" for v, i in pairs)
            verdict = "ok" if best == n else "WRONG"
            print(f"{kind:6s} {held!r:12s} -> {n:7s} nearest: {near}  {verdict}")
        print(f"{kind}: the nearest training word is right for {right} of {len(names)}\n")


if __name__ == "__main__":
    main()
