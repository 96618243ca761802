"""Parsing time per command on the hand-written everyday commands (issue 16: <= 5 ms).

Cold: the first command in a fresh process (the WordNet lexicon is built on the first word
outside the trained words); warm: every command of the file, 20 passes after one warm-up pass.

    .venv/bin/python benchmarks/parse_timing.py
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import torch
import yaml

from perception.language import build_lexicon
from perception.language.grammar import understand
from perception.language.objects import ObjectWords
from perception.language.parse import NotUnderstood
from perception.localizer import DEFAULT_BACKBONE_CKPT

DATA = Path(__file__).parents[1] / "tests" / "language" / "data" / "everyday_commands.yaml"


def main() -> None:
    cmds = [c for items in yaml.safe_load(DATA.read_text()).values() for c, _ in items]
    vocab = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu", weights_only=True)["vocabulary"]
    words = ObjectWords(vocab, lambda: build_lexicon(vocab, "auto"))

    def once(c: str) -> float:
        t0 = time.perf_counter()
        try:
            understand(c, words)
        except NotUnderstood:
            pass
        return time.perf_counter() - t0

    first = once("pick up the crimson cup")  # a held-out word: builds the lexicon
    for c in cmds:
        once(c)
    warm = np.array([once(c) for _ in range(20) for c in cmds]) * 1e3
    print(
        f"{len(cmds)} commands: cold first command {first * 1e3:.1f} ms (lexicon built); "
        f"warm median {np.median(warm):.3f} ms, p99 {np.percentile(warm, 99):.3f} ms, "
        f"max {warm.max():.3f} ms"
    )


if __name__ == "__main__":
    main()
