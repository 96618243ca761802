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

``--pair-decoder`` ships a backbone into a folder whose decoder was trained on the backbone
there before: that one is kept for the decoder (``gasa_backbone.pt``, float16), e.g.

    python benchmarks/stage_backbone.py runs/finetune_all/finetune perception/checkpoints \\
        --pair-decoder

``--float16`` stores the weights in half precision (the context-stage backbone, 1.4 M
parameters, so that every shipped checkpoint stays within 20 MB); the backbone runs them in
float32.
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
    DECODER_FILE,
    PRESENCE_KEYS,
    _backbone_presence,
    in_float16,
    with_presence,
)
from perception.training.vocab import load_vocabulary

DECODER_BACKBONE_FILE = "gasa_backbone.pt"


def pair_decoder(folder: Path) -> None:
    """Before ``folder``'s backbone is replaced: keep it, in float16, as the backbone of the
    folder's decoder (whose features are that backbone's) and write its name into the decoder
    checkpoint (``backbone_file``, read by perception.modeling.build.decoder_backbone_file)."""
    dec_path, bb_path = folder / DECODER_FILE, folder / BACKBONE_FILE
    if not dec_path.is_file() or not bb_path.is_file():
        raise SystemExit(f"error: --pair-decoder needs {dec_path} and {bb_path}")
    dec = torch.load(dec_path, map_location="cpu", weights_only=True)
    if dec.get("backbone_file"):
        print(f"{dec_path} already names its backbone {dec['backbone_file']}")
        return
    bb = torch.load(bb_path, map_location="cpu", weights_only=True)
    torch.save(in_float16(bb), folder / DECODER_BACKBONE_FILE)
    dec["backbone_file"] = DECODER_BACKBONE_FILE
    torch.save(dec, dec_path)
    print(f"kept {bb_path} as {folder / DECODER_BACKBONE_FILE} for {dec_path}")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("run_dir", help="a run's finetune/ or pretrain/ folder")
    ap.add_argument("out", help="checkpoint folder to write")
    ap.add_argument(
        "--thresholds-from", default=None, help="a checkpoint whose presence keys to use"
    )
    ap.add_argument(
        "--pair-decoder",
        action="store_true",
        help=f"OUT's {DECODER_FILE} keeps the backbone it was trained on: OUT's old "
        f"{BACKBONE_FILE} becomes {DECODER_BACKBONE_FILE} (float16) and the decoder names it",
    )
    ap.add_argument(
        "--float16",
        action="store_true",
        help="store the weights in float16 (they run in float32; half the bytes of the 20 MB "
        "checkpoint budget)",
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
    default_vocabulary = torch.load(DEFAULT_BACKBONE_CKPT, map_location="cpu",
                                    weights_only=True).get("vocabulary")  # fmt: skip
    blob.setdefault("vocabulary", shipped)  # files written before checkpoints stored it
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    if args.pair_decoder:
        pair_decoder(out)
    torch.save(in_float16(blob) if args.float16 else blob, out / BACKBONE_FILE)
    table = DEFAULT_BACKBONE_CKPT.with_name(TEXT_TABLE)
    if blob["vocabulary"] in (shipped, default_vocabulary):
        # the shipped table holds these phrases (a re-encoding differs in the last bits)
        if table.resolve() != (out / TEXT_TABLE).resolve():
            shutil.copy2(table, out / TEXT_TABLE)
    else:
        phrases = canonical_phrases(blob["vocabulary"])
        write_feature_table(MiniLMTextEncoder(), phrases, out / TEXT_TABLE)
    print(f"staged {out}: " + ", ".join(f"{k}={blob.get(k)}" for k in PRESENCE_KEYS))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
