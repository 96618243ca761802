"""build_decoder(config), load_decoder(checkpoint) and the registry of named decoder
configurations.

"paper": the paper's appendix numbers. "paper_authors": the authors' code variant (normalised PE,
mean-initialised fixed anchors). Ablations (paper Table "ablation"): "no_gasa", "no_pe",
"neither", "rbf", "linear", "cross_view". "sim_full": the paper decoder on the sim backbone
(32-channel pixel embeddings); "sim": its compact version for 2 CPU cores (3 layers, FFN 1024),
meant as the embedded sim perception's decoder. "tiny": for tests.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from perception.modeling.config import DecoderConfig
from perception.modeling.decoder import GASADecoder
from perception.presence import PresenceCalibration

PAPER = DecoderConfig()
CONFIGS: dict[str, DecoderConfig] = {
    "paper": PAPER,
    "paper_authors": dataclasses.replace(
        PAPER, pe_normalize=True, anchor_init="mean", update_anchors=False
    ),
    "no_gasa": dataclasses.replace(PAPER, kernel="none"),
    "no_pe": dataclasses.replace(PAPER, world_pe=False),
    "neither": dataclasses.replace(PAPER, kernel="none", world_pe=False),
    "rbf": dataclasses.replace(PAPER, kernel="rbf"),
    "linear": dataclasses.replace(PAPER, kernel="linear"),
    "cross_view": dataclasses.replace(PAPER, mode="cross_view"),
    # the sim backbone: D = 256, pixel embeddings of 32 channels at stride 2 (128 px -> 64 x 64)
    "sim_full": dataclasses.replace(PAPER, pix_dim=32),
    "sim": dataclasses.replace(PAPER, pix_dim=32, layers=3, ffn_dim=1024),
    "tiny": DecoderConfig(
        dim=32,
        heads=4,
        layers=2,
        ffn_dim=64,
        num_queries=4,
        pix_dim=16,
        kernel_hidden=8,
        pe_bands=4,
    ),
}


def get_config(name: str, **overrides) -> DecoderConfig:
    """Registry config ``name`` with dataclass field overrides (validated again)."""
    if name not in CONFIGS:
        raise KeyError(f"unknown decoder config {name!r}; choose from {', '.join(CONFIGS)}")
    return dataclasses.replace(CONFIGS[name], **overrides)


def build_decoder(config: DecoderConfig | str, **overrides) -> GASADecoder:
    """A fresh decoder from a DecoderConfig or a registry name (plus field overrides)."""
    if isinstance(config, str):
        cfg = get_config(config, **overrides)
    else:
        cfg = dataclasses.replace(config, **overrides) if overrides else config
    return GASADecoder(cfg)


def load_decoder(checkpoint: str | None, config_name: str = "sim", seed: int = 0):
    """A GASA decoder from ``{"config", "state_dict"}`` or, without one, a random-init registry
    config (for tests and ablations of the architecture)."""
    import torch

    if checkpoint is None:
        torch.manual_seed(seed)
        return build_decoder(config_name).eval()  # backbone_name None: random, for any backbone
    blob = torch.load(Path(checkpoint), map_location="cpu", weights_only=True)
    if not isinstance(blob, dict) or "config" not in blob or "state_dict" not in blob:
        raise ValueError(f"{checkpoint}: not a decoder checkpoint (needs 'config', 'state_dict')")
    dec = build_decoder(DecoderConfig(**blob["config"]))
    dec.load_state_dict({k: v.float() if v.is_floating_point() else v
                         for k, v in blob["state_dict"].items()})  # fmt: skip
    # calibrated on training scenes by `train --stage calibrate` (None when it was not)
    dec.presence = PresenceCalibration.from_checkpoint(blob)
    # whose features it was trained on (checkpoints before the key: the sim backbone's)
    dec.backbone_name = str(blob.get("backbone_name", "sim"))
    # the sim backbone file it was trained with, beside the checkpoint (None: the folder's
    # default backbone); see decoder_backbone_file
    dec.backbone_file = blob.get("backbone_file")
    return dec.eval()


def decoder_backbone_file(checkpoint: str | Path, decoder) -> Path | None:
    """The backbone checkpoint a loaded decoder names (``backbone_file``, a file beside its
    own), or None when it names none. A decoder's features are only those of the backbone it
    was trained on: when the folder's default backbone is trained further, the decoder keeps
    its own. Raises FileNotFoundError (one line) when the named file is missing."""
    name = getattr(decoder, "backbone_file", None)
    if not name:
        return None
    path = Path(checkpoint).parent / str(name)
    if not path.is_file():
        raise FileNotFoundError(f"decoder {checkpoint} names backbone {path}, which is missing")
    return path
