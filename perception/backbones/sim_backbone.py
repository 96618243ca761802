"""The compact sim backbone: a small conv UNet + FiLM text conditioning from frozen MiniLM.

Split for cheap repeated queries: the image path (encoder and an unconditioned UNet decoder,
about 95% of the compute) runs once per capture; the text path per query is one FiLM'd 3x3 conv
on the stride-8 grid (the memory tokens), FiLM on the stride-2 pixel features plus the
upsampled conditioned context, and 1x1 heads. It can be trained alone as a single-view
text-conditioned segmenter (mask_logits, presence_logit), the SAM3 stand-in.

Net I/O (batched, for training): images (B, 3, H, W) float in [0, 1], H and W multiples of 8;
text_pooled (B, 384); returns memory (B, L, D) with L = (H/8)(W/8), pixel_embed
(B, D_pix, H/2, W/2), mask_logits (B, H/2, W/2), presence_logit (B,).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from perception.backbones.base import (
    BackboneOutput,
    ImageFeatures,
    SemanticBackbone,
    TextFeatures,
    check_rgb,
)
from perception.backbones.instance_classes import load_instance_classifier
from perception.backbones.text import MINILM_DIM, MiniLMTextEncoder
from perception.presence import PresenceCalibration
from perception.size_prior import SizePrior

TEXT_TABLE = "text_features.pt"  # the canonical phrases' MiniLM features, beside the checkpoint
INSTANCE_CLASSES = "instance_classes.pt"  # the instance classifier, beside the checkpoint
FILM_INPUT = "film_input"  # image-feature key of SimBackboneNet.film_input, cached per capture


@dataclass(frozen=True)
class SimBackboneConfig:
    """widths: channels at strides 1, 2, 4, 8. d_model: memory/text token width D.
    d_pix: pixel-embedding width (stride 2). text_dim: pooled text input width (MiniLM 384).
    film_hidden: hidden width of the text MLP that produces the FiLM parameters.
    aux_classes / aux_colors: with > 0, a dense 1x1 head on the stride-2 image features predicts
    every pixel's class and colour (+1 background each): a training-only auxiliary signal that
    supervises all objects of a view at once instead of the one a phrase names.
    context_width: with > 0, a stride-16 stage of that many channels whose output, projected
    back and upsampled, is added to the stride-8 features (a wider view of each object at a
    small cost: it runs on a quarter of the stride-8 cells); its projection starts at zero, so
    a backbone grown by it (``grow_context``) computes what it did before."""

    widths: tuple[int, int, int, int] = (16, 32, 64, 128)
    d_model: int = 256
    d_pix: int = 32
    text_dim: int = MINILM_DIM
    film_hidden: int = 128
    aux_classes: int = 0
    aux_colors: int = 0
    context_width: int = 0

    def __post_init__(self) -> None:
        if len(self.widths) != 4 or any(int(w) < 4 for w in self.widths):
            raise ValueError(f"widths must be 4 channel counts >= 4, got {self.widths}")
        if self.aux_classes < 0 or self.aux_colors < 0 or self.context_width < 0:
            raise ValueError("aux_classes, aux_colors and context_width must be >= 0")
        for f in ("d_model", "d_pix", "text_dim", "film_hidden"):
            if getattr(self, f) < 1:
                raise ValueError(f"{f} must be >= 1, got {getattr(self, f)}")


class SimNetOutput(NamedTuple):
    memory: torch.Tensor  # (B, L, D)
    pixel_embed: torch.Tensor  # (B, D_pix, H/2, W/2)
    mask_logits: torch.Tensor  # (B, H/2, W/2)
    presence_logit: torch.Tensor  # (B,)
    grid_hw: tuple[int, int]
    aux_logits: torch.Tensor | None = None  # (B_img, C + 1 + K + 1, H/2, W/2), training only


def _cba(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class SimBackboneNet(nn.Module):
    """~0.8 M parameters at the default widths (see ``count_parameters``)."""

    def __init__(self, cfg: SimBackboneConfig | None = None) -> None:
        super().__init__()
        self.cfg = cfg = cfg or SimBackboneConfig()
        w1, w2, w4, w8 = cfg.widths
        self.enc1 = nn.Sequential(_cba(3, w1), _cba(w1, w1))
        self.enc2 = nn.Sequential(_cba(w1, w2, 2), _cba(w2, w2))
        self.enc4 = nn.Sequential(_cba(w2, w4, 2), _cba(w4, w4))
        self.enc8 = nn.Sequential(_cba(w4, w8, 2), _cba(w8, w8))
        self.enc16 = self.ctx16 = None
        if cfg.context_width:
            cw = cfg.context_width
            self.enc16 = nn.Sequential(_cba(w8, cw, 2), _cba(cw, cw))
            self.ctx16 = nn.Conv2d(cw, w8, 1)
            nn.init.zeros_(self.ctx16.weight)  # starts as no context: a grown net is unchanged
            nn.init.zeros_(self.ctx16.bias)
        self.dec4 = _cba(w8 + w4, w4)
        self.dec2 = _cba(w4 + w2 + w1, w2)  # stride-1 detail enters pooled to stride 2
        # Text path.
        self._film_split = [w8, w8, w2, w2]  # gamma8, beta8, gamma2, beta2
        self.film_mlp = nn.Sequential(
            nn.Linear(cfg.text_dim, cfg.film_hidden),
            nn.GELU(),
            nn.Linear(cfg.film_hidden, sum(self._film_split)),
        )
        nn.init.zeros_(self.film_mlp[-1].bias)  # gamma = 1 + dg, beta = db: near identity
        self.cond8 = nn.Conv2d(w8, w8, 3, 1, 1, bias=False)
        self.norm8 = nn.BatchNorm2d(w8)
        self.ctx8 = nn.Conv2d(w8, w2, 1)
        self.memory_proj = nn.Linear(w8, cfg.d_model)
        self.pix_proj = nn.Conv2d(w2, cfg.d_pix, 1)
        self.mask_head = nn.Sequential(
            nn.Conv2d(cfg.d_pix, cfg.d_pix, 1), nn.ReLU(inplace=True), nn.Conv2d(cfg.d_pix, 1, 1)
        )
        self.presence_head = nn.Linear(w8, 1)
        self.text_proj = nn.Linear(cfg.text_dim, cfg.d_model)
        n_aux = (cfg.aux_classes + 1 + cfg.aux_colors + 1) if cfg.aux_classes else 0
        self.aux_head = nn.Conv2d(w2, n_aux, 1) if n_aux else None

    # -- image path (text-independent, cached per capture) --
    def encode(self, images: torch.Tensor) -> dict[str, torch.Tensor]:
        """images: (B, 3, H, W) float in [0, 1] -> {"f8": (B, w8, H/8, W/8), "d2": (B, w2, H/2,
        W/2)}."""
        if images.ndim != 4 or images.shape[1] != 3 or images.shape[-1] % 8 or images.shape[-2] % 8:
            raise ValueError(
                f"images must be (B, 3, H, W) with H, W multiples of 8: {images.shape}"
            )
        x = (images - 0.5).contiguous(memory_format=torch.channels_last)
        f1 = self.enc1(x)
        f2 = self.enc2(f1)
        f4 = self.enc4(f2)
        f8 = self.enc8(f4)
        if self.enc16 is not None:
            ctx = self.ctx16(self.enc16(f8))
            f8 = f8 + F.interpolate(ctx, size=f8.shape[-2:], mode="bilinear", align_corners=False)
        d4 = self.dec4(torch.cat([F.interpolate(f8, scale_factor=2.0), f4], 1))
        up = F.interpolate(d4, scale_factor=2.0, mode="bilinear", align_corners=False)
        d2 = self.dec2(torch.cat([up, f2, F.avg_pool2d(f1, 2)], 1))
        return {"f8": f8, "d2": d2}

    def film_input(self, f8: torch.Tensor) -> torch.Tensor:
        """The text-independent start of the text path: the stride-8 conv the FiLM then
        modulates. f8 (B, w8, H/8, W/8) -> (B, w8, H/8, W/8)."""
        return self.norm8(self.cond8(f8))

    # -- text path (per query) --
    def condition(self, feats: dict[str, torch.Tensor], text_pooled: torch.Tensor) -> SimNetOutput:
        """feats from ``encode`` (B views), optionally with ``FILM_INPUT`` (``film_input`` of
        its f8, computed once per capture: 40% of this path at 128 px); text_pooled
        (B, text_dim) or (1, text_dim)."""
        c8, g2, b2 = self._modulated(feats, text_pooled)
        h, w = c8.shape[-2:]
        tokens = c8.flatten(2).transpose(1, 2)  # (B, L, w8)
        memory = self.memory_proj(tokens)
        pixel_embed, mask_logits = self._pixel_path(c8, feats["d2"], g2, b2)
        presence = self.presence_head(tokens.amax(1))[:, 0]
        return SimNetOutput(memory, pixel_embed, mask_logits, presence, (h, w))

    def mask_logits(
        self, feats: dict[str, torch.Tensor], text_pooled: torch.Tensor
    ) -> torch.Tensor:
        """``condition(feats, text_pooled).mask_logits`` (B, H/2, W/2) alone: without the
        memory tokens and the presence head, a third less work (a class map per trained word)."""
        c8, g2, b2 = self._modulated(feats, text_pooled)
        return self._pixel_path(c8, feats["d2"], g2, b2)[1]

    def _modulated(self, feats, text_pooled):
        """The FiLM-modulated stride-8 features (B, w8, H/8, W/8) and the stride-2 FiLM
        (gamma2, beta2), each (B, w2)."""
        f8 = feats["f8"]
        b = f8.shape[0]
        if text_pooled.ndim != 2 or text_pooled.shape[1] != self.cfg.text_dim:
            raise ValueError(
                f"text_pooled must be (B, {self.cfg.text_dim}), got {text_pooled.shape}"
            )
        if text_pooled.shape[0] not in (1, b):
            raise ValueError(f"text_pooled batch {text_pooled.shape[0]} vs {b} image features")
        film = self.film_mlp(text_pooled).expand(b, -1)
        g8, b8, g2, b2 = torch.split(film, self._film_split, 1)
        c8 = feats.get(FILM_INPUT)
        c8 = self.film_input(f8) if c8 is None else c8
        return F.relu(c8 * (1 + g8[..., None, None]) + b8[..., None, None]) + f8, g2, b2

    def _pixel_path(self, c8, d2, g2, b2):
        """Pixel embeddings (B, d_pix, H/2, W/2) and mask logits (B, H/2, W/2)."""
        ctx = F.interpolate(self.ctx8(c8), size=d2.shape[-2:], mode="bilinear", align_corners=False)
        p = F.relu(d2 * (1 + g2[..., None, None]) + b2[..., None, None] + ctx)
        pixel_embed = self.pix_proj(p)
        return pixel_embed, self.mask_head(pixel_embed)[:, 0]

    def forward(
        self, images: torch.Tensor, text_pooled: torch.Tensor, phrases_per_image: int = 1
    ) -> SimNetOutput:
        """images (B, 3, H, W); text_pooled (B * k, text_dim) for k = phrases_per_image phrases
        per image (image-major), or (1, text_dim) for one phrase shared by all images: the image
        path runs once per image, the text path per phrase.
        With an aux head, ``aux_logits`` holds its (B, ...) dense logits."""
        feats = self.encode(images)
        k = int(phrases_per_image)
        if k < 1 or (text_pooled.shape[0] != images.shape[0] * k and text_pooled.shape[0] != 1):
            raise ValueError(
                f"text_pooled {tuple(text_pooled.shape)} must hold {k} phrase(s) per image for "
                f"{images.shape[0]} images"
            )
        cond = {n: t.repeat_interleave(k, dim=0) for n, t in feats.items()} if k > 1 else feats
        out = self.condition(cond, text_pooled)
        if self.aux_head is not None:
            out = out._replace(aux_logits=self.aux_head(feats["d2"]))
        return out


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


class SimBackbone(SemanticBackbone):
    """SemanticBackbone over SimBackboneNet + frozen MiniLM. checkpoint: a state_dict file
    (``{"config": {...}, "state_dict": {...}}`` as written by ``save_checkpoint``, optionally
    with the shipped presence calibration and ``vocabulary``) or None for
    random init (the architecture, to be trained)."""

    name = "sim"
    trained_side_px = 128  # trained on the 128 x 128 rig views of scenes/tabletop.yaml

    def __init__(
        self,
        config: SimBackboneConfig | None = None,
        checkpoint: str | Path | None = None,
        text_encoder: MiniLMTextEncoder | None = None,
        seed: int = 0,
    ) -> None:
        super().__init__()
        if checkpoint is not None:
            blob = torch.load(Path(checkpoint), map_location="cpu", weights_only=True)
            cfg = SimBackboneConfig(
                **{k: tuple(v) if isinstance(v, list) else v for k, v in blob["config"].items()}
            )
            self.net = SimBackboneNet(cfg)
            # a file stored in float16 (a decoder's own backbone, to fit the 20 MB budget)
            # runs in float32 like every other
            self.net.load_state_dict({k: v.float() if v.is_floating_point() else v
                                      for k, v in blob["state_dict"].items()})  # fmt: skip
            # calibrated on training scenes at ship time: how to read "present" from this
            # backbone alone, per capture rig too (perception.presence)
            self.presence = PresenceCalibration.from_checkpoint(blob)
            self.vocabulary = blob.get("vocabulary")  # the words it was trained on, by kind
            if "size_prior" in blob:  # benchmarks/fit_size_prior.py --write
                self.size_prior = SizePrior.from_dict(blob["size_prior"])
        else:
            with torch.random.fork_rng(devices=[]):  # seeded init, global RNG untouched
                torch.manual_seed(seed)
                self.net = SimBackboneNet(config)
        self.net.eval().requires_grad_(False)
        self.net.to(memory_format=torch.channels_last)
        self.d_model = self.net.cfg.d_model
        table = None if checkpoint is None else Path(checkpoint).with_name(TEXT_TABLE)
        if text_encoder is None:
            text_encoder = MiniLMTextEncoder(table=table if table and table.is_file() else None)
        self.text_encoder = text_encoder
        # what a masked object is, for the class competition (perception/competition.py)
        clf = None if checkpoint is None else Path(checkpoint).with_name(INSTANCE_CLASSES)
        self.instance_classifier = (
            load_instance_classifier(clf) if clf is not None and clf.is_file() else None
        )

    def _encode_images(self, rgb: np.ndarray) -> ImageFeatures:
        rgb = check_rgb(rgb, multiple=8)
        x = torch.from_numpy(rgb).permute(0, 3, 1, 2).float().div_(255.0)
        with torch.inference_mode():
            feats = self.net.encode(x)
        h, w = feats["f8"].shape[-2:]
        return ImageFeatures(self.name, rgb.shape[1:3], (h, w), feats, rgb.shape[0])

    def condition(self, image: ImageFeatures, text: TextFeatures) -> BackboneOutput:
        if len(text.texts) != 1:
            raise ValueError(f"condition takes one query, got {len(text.texts)}")
        with torch.inference_mode():
            if FILM_INPUT not in image.tensors:  # once per capture, not per phrase
                image.tensors[FILM_INPUT] = self.net.film_input(image.tensors["f8"])
            out = self.net.condition(image.tensors, text.pooled)
            keep = ~text.padding_mask[0]
            text_tokens = self.net.text_proj(text.tokens[0][keep])
        return BackboneOutput(
            memory=out.memory,
            grid_hw=out.grid_hw,
            pixel_embed=out.pixel_embed,
            text_tokens=text_tokens,
            text_padding_mask=torch.zeros(text_tokens.shape[0], dtype=torch.bool),
            image_hw=image.image_hw,
            mask_logits=out.mask_logits,
            presence_logit=out.presence_logit.amax(),
        )

    def mask_logits(self, image: ImageFeatures, text: TextFeatures) -> torch.Tensor:
        if len(text.texts) != 1:
            raise ValueError(f"mask_logits takes one query, got {len(text.texts)}")
        with torch.inference_mode():
            if FILM_INPUT not in image.tensors:
                image.tensors[FILM_INPUT] = self.net.film_input(image.tensors["f8"])
            return self.net.mask_logits(image.tensors, text.pooled)


def save_checkpoint(net: SimBackboneNet, path: str | Path, vocabulary: dict | None = None) -> Path:
    """Write ``{"config", "state_dict"}`` for ``SimBackbone(checkpoint=path)``, with
    ``vocabulary`` (the words its training queries used, by kind) when given."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {"config": asdict(net.cfg), "state_dict": net.state_dict()}
    if vocabulary is not None:
        blob["vocabulary"] = vocabulary
    torch.save(blob, path)
    return path


@torch.no_grad()
def grow_context(net: SimBackboneNet, width: int) -> SimBackboneNet:
    """A copy of ``net`` with a stride-16 context stage of ``width`` channels
    (``SimBackboneConfig.context_width``), every trained weight kept: since the stage's
    projection starts at zero, it computes what ``net`` does until trained further."""
    if net.cfg.context_width:
        raise ValueError(f"the backbone already has a context stage ({net.cfg.context_width})")
    if width < 1:
        raise ValueError(f"context width must be >= 1, got {width}")
    grown = SimBackboneNet(replace(net.cfg, context_width=int(width)))
    missing, unexpected = grown.load_state_dict(net.state_dict(), strict=False)
    if unexpected or any(not k.startswith(("enc16.", "ctx16.")) for k in missing):
        raise ValueError(f"cannot grow: missing {missing}, unexpected {unexpected}")
    grown.train(net.training)
    return grown.to(next(net.parameters()).device, memory_format=torch.channels_last)


@torch.no_grad()
def widen_aux_classes(net: SimBackboneNet, n_classes: int) -> None:
    """Give the dense auxiliary head ``n_classes`` classes, the new ones appended after the
    trained ones (a vocabulary grown by the novel classes), in place. The trained classes' and
    the colours' channels keep their weights; a new class starts at the background's bias less
    4 nats, so no pixel is read as it before training."""
    old, c0 = net.aux_head, net.cfg.aux_classes
    if old is None or n_classes < c0:
        raise ValueError(f"aux head of {c0} classes cannot become {n_classes}")
    if n_classes == c0:
        return
    new = nn.Conv2d(old.in_channels, old.out_channels + n_classes - c0, 1)
    nn.init.normal_(new.weight, std=1e-3)
    keep_cls, colours = slice(0, c0 + 1), slice(c0 + 1, old.out_channels)
    new.weight[keep_cls] = old.weight[keep_cls]
    new.bias[keep_cls] = old.bias[keep_cls]
    new.bias[c0 + 1 : n_classes + 1] = old.bias[0] - 4.0
    new.weight[n_classes + 1 :] = old.weight[colours]
    new.bias[n_classes + 1 :] = old.bias[colours]
    net.aux_head = new.to(old.weight.device)
    net.cfg = replace(net.cfg, aux_classes=n_classes)
