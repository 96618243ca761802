"""Frozen MiniLM features of every phrase a split can produce, computed once and stored in the
run folder (the encoder is frozen, so this is exact, and it takes the ~13 ms/phrase MiniLM call
out of the training loop)."""

from __future__ import annotations

from pathlib import Path

import torch

from perception.backbones.text import MiniLMTextEncoder
from perception.training.vocab import Vocabulary


def all_phrases(vocab: Vocabulary, split: str) -> list[str]:
    """Every target phrase queries of ``split`` can have: class words, colour + class words."""
    out = []
    for cls in vocab.classes:
        for cw in vocab.class_words(cls, split):
            out.append(cw)
            for col in vocab.colors:
                out += [f"{k} {cw}" for k in vocab.color_words(col, split)]
    return sorted(set(out))


class TextCache:
    """phrase -> (tokens (T, 384) float32, pooled (384,)). Unknown phrases go to ``encoder``
    (built lazily: a MiniLMTextEncoder) and are remembered."""

    def __init__(self, table: dict | None = None, encoder=None):
        self.table: dict[str, tuple[torch.Tensor, torch.Tensor]] = dict(table or {})
        self._encoder = encoder

    def _enc(self):
        if self._encoder is None:
            self._encoder = MiniLMTextEncoder()
        return self._encoder

    def add(self, phrases) -> None:
        todo = [p for p in dict.fromkeys(phrases) if p not in self.table]
        for p in todo:
            f = self._enc().encode([p])
            self.table[p] = (f.tokens[0].clone(), f.pooled[0].clone())

    def pooled(self, phrases: list[str]) -> torch.Tensor:
        """(B, 384)."""
        self.add(phrases)
        return torch.stack([self.table[p][1] for p in phrases])

    def tokens(self, phrases: list[str]) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, T, 384) padded tokens and (B, T) padding mask (True = padding)."""
        self.add(phrases)
        toks = [self.table[p][0] for p in phrases]
        T = max(t.shape[0] for t in toks)
        out = torch.zeros(len(toks), T, toks[0].shape[1])
        pad = torch.ones(len(toks), T, dtype=torch.bool)
        for i, t in enumerate(toks):
            out[i, : t.shape[0]] = t
            pad[i, : t.shape[0]] = False
        return out, pad

    def encode(self, phrases):
        """Duck-types the text encoder's ``encode`` for code that only needs ``.pooled``."""
        from types import SimpleNamespace

        phrases = list(phrases)
        return SimpleNamespace(pooled=self.pooled(phrases))

    def save(self, path: str | Path) -> None:
        torch.save(self.table, Path(path))

    @classmethod
    def load_or_build(cls, path: str | Path, vocab: Vocabulary, splits=("train", "val")):
        path = Path(path)
        table = torch.load(path, weights_only=True) if path.exists() else {}
        tc = cls(table)
        before = len(tc.table)
        for s in splits:
            tc.add(all_phrases(vocab, s))
        if len(tc.table) != before:
            path.parent.mkdir(parents=True, exist_ok=True)
            tc.save(path)
        return tc
