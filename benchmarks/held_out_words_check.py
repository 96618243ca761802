"""How each held-out word reaches the sim backbone: through MiniLM alone, or the lexicon.

The validation split names colours and classes with words no training query contains
(``perception.training.vocab``: by default the first synonym of every colour and class; orange
and green hold none out). The sim backbone only ever saw the training words, so without help a
held-out word can work at best when MiniLM
puts it nearer the right training words than any other concept's. For every held-out word this
prints its three nearest training words (cosine of the pooled, normalised sentence embeddings),
whether the nearest one names the right colour / class, and what the Localizer's WordNet
lexicon (``perception.language``, fitted to the trained words only) rewrites it to, then the
counts of both.

    .venv/bin/python benchmarks/held_out_words_check.py
"""

from __future__ import annotations

import torch

from perception.backbones.text import MiniLMTextEncoder
from perception.language import Lexicon, WordNet
from perception.language.vocabulary import load_vocabulary


def main() -> None:
    torch.set_num_threads(1)
    vocab = load_vocabulary()
    enc = MiniLMTextEncoder()
    lexicon = Lexicon(vocab.trained_words(), WordNet())
    groups = (
        ("colour", vocab.colors, vocab.color_words),
        ("class", vocab.classes, vocab.class_words),
    )
    for kind, names, words_of in groups:
        # every training word of this kind, with the concept it names
        train = [(w, n) for n in names for w in words_of(n, "train")]
        E = enc.encode([w for w, _ in train]).pooled
        right = lex_right = lex_wrong = n_held = 0
        for n, held in [(c, w) for c in names for w in vocab.held_out_of(c)]:
            n_held += 1
            sims = (E @ enc.encode([held]).pooled.T)[:, 0]
            top = sims.topk(3)
            best = train[int(top.indices[0])][1]
            right += best == n
            pairs = zip(top.values.tolist(), top.indices.tolist(), strict=True)
            near = ", ".join(f"{train[i][0]} {v:.2f}" for v, i in pairs)
            verdict = "ok" if best == n else "WRONG"
            sub = lexicon.match(held)
            lex = "unchanged" if sub is None else f"{sub.concept} (via {sub.via!r}, {sub.cost})"
            lex_right += sub is not None and sub.concept == n
            lex_wrong += sub is not None and sub.concept != n
            print(f"{kind:6s} {held!r:12s} -> {n:7s} MiniLM nearest: {near}  {verdict}")
            print(f"{'':6s} {'':12s}    {'':7s} lexicon: {lex}")
        print(f"{kind}: MiniLM's nearest training word is right for {right} of {n_held}")
        print(f"{kind}: the lexicon maps {lex_right} right, {lex_wrong} wrong, ", end="")
        print(f"leaves {n_held - lex_right - lex_wrong} unchanged\n")


if __name__ == "__main__":
    main()
