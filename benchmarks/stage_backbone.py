"""A trained backbone as a checkpoint folder for ``bench --checkpoints DIR``, beside the shipped
one, without shipping it.

Writes DIR/sim_backbone.pt (the run's backbone with its calibrated presence rule from the same
folder's metrics.json, and the trained words) and copies the shipped text table (the same
phrases and MiniLM, so the same features), or writes one for a backbone trained on other words
(a ``classes: all`` recipe's). ``--thresholds-from CKPT`` takes the presence rule
and thresholds of another checkpoint instead (e.g. the shipped ones).

    python benchmarks/stage_backbone.py runs/finetune_shift/finetune runs/finetune_shift/stage
    python benchmarks/stage_backbone.py runs/finetune_shift/finetune DIR \\
        --thresholds-from perception/checkpoints/sim_backbone.pt
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

import torch

from perception.backbones.sim_backbone import TEXT_TABLE
from perception.backbones.text import MiniLMTextEncoder, canonical_phrases, write_feature_table
from perception.localizer import DEFAULT_BACKBONE_CKPT
from perception.training.stages import (
    BACKBONE_FILE,
    PRESENCE_KEYS,
    _backbone_presence,
    with_presence,
)
from perception.training.vocab import load_vocabulary


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir", help="a run's finetune/ or pretrain/ folder")
    ap.add_argument("out", help="checkpoint folder to write")
    ap.add_argument(
        "--thresholds-from", default=None, help="a checkpoint whose presence keys to use"
    )
    args = ap.parse_args()
    src = Path(args.run_dir)
    if not (src / BACKBONE_FILE).is_file():
        raise SystemExit(f"error: no {BACKBONE_FILE} in {src}")
    blob = torch.load(src / BACKBONE_FILE, map_location="cpu", weights_only=True)
    if args.thresholds_from:
        other = torch.load(args.thresholds_from, map_location="cpu", weights_only=True)
        blob = with_presence(blob, {k: other[k] for k in PRESENCE_KEYS if k in other})
    else:
        blob = with_presence(blob, _backbone_presence(src / "metrics.json"))
    shipped = load_vocabulary().trained_words()
    blob.setdefault("vocabulary", shipped)  # files written before checkpoints stored it
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    torch.save(blob, out / BACKBONE_FILE)
    if blob["vocabulary"] == shipped:
        shutil.copy2(DEFAULT_BACKBONE_CKPT.with_name(TEXT_TABLE), out / TEXT_TABLE)
    else:
        phrases = canonical_phrases(blob["vocabulary"])
        write_feature_table(MiniLMTextEncoder(), phrases, out / TEXT_TABLE)
    print(f"staged {out}: " + ", ".join(f"{k}={blob.get(k)}" for k in PRESENCE_KEYS))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
