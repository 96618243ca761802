"""A tiny random SAM3 saved as a transformers folder, with a CLIP tokenizer written offline:
what ``--backbone sam3 --backbone-weights DIR`` reads, at test size."""

from __future__ import annotations

import json
from pathlib import Path


def tiny_clip_tokenizer(folder: Path) -> None:
    """A byte-level CLIP tokenizer with no merges (one token per character): enough for random
    weights, written without the network."""
    from transformers import CLIPTokenizer

    printable = [b for b in range(256) if chr(b).isprintable() and chr(b) != " "]
    chars = [chr(b) for b in printable] + [chr(256 + i) for i in range(256 - len(printable))]
    vocab = {t: i for i, t in enumerate(chars + [c + "</w>" for c in chars])}
    vocab.update({"<|startoftext|>": len(vocab), "<|endoftext|>": len(vocab) + 1})
    (folder / "vocab.json").write_text(json.dumps(vocab))
    (folder / "merges.txt").write_text("#version: 0.2\n")
    CLIPTokenizer(str(folder / "vocab.json"), str(folder / "merges.txt")).save_pretrained(folder)


def tiny_sam3_folder(folder: Path, seed: int = 0) -> Path:
    """Sam3Model(small_sam3_config()) with random weights (seeded) and the tokenizer above."""
    import torch
    from transformers import Sam3Model

    from perception.backbones.sam3 import small_sam3_config

    folder.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(seed)
    Sam3Model(small_sam3_config()).save_pretrained(folder)
    tiny_clip_tokenizer(folder)
    return folder
