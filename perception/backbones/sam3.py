"""SAM3 adapter over Hugging Face transformers' ``Sam3Model`` (runs on CPU and GPU as is).

Why transformers and not the ``sam3`` package: the package hard-codes CUDA devices, imports
triton, lacks its BPE vocabulary offline and leaves two text parameters uninitialised (NaN with
random init); transformers' port has none of these problems, takes a ``device``, and lets us
build a small random config for tests.

What it extracts (the paper's "text-conditioned encoder features", D = 256):
- encode_images: ViT + FPN once per capture (the expensive part: ~40 s per 1008 px view on CPU
  at full size). Cached: FPN levels 4x, 2x, 1x of the 72x72 grid (288, 144, 72 at 1008 px).
- condition: the DETR fusion encoder over the 1x level and the text tokens -> memory
  (N, 72*72, 256); the mask decoder's pixel embeddings (N, 256, 288, 288) captured from its
  instance projection; and, for the "SAM3 alone" row, the best-scoring query's mask logits
  (N, 288, 288) and the presence logit.

Weights: a local folder in transformers' format (config.json + safetensors + CLIP tokenizer
files) or a hub id (only with ``allow_download=True`` and network; never in tests).
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from perception.backbones.base import (
    BackboneError,
    BackboneOutput,
    ImageFeatures,
    SemanticBackbone,
    TextFeatures,
    check_rgb,
    check_texts,
)

SAM3_TEXT_TOKENS = 32  # SAM3's processor pads every prompt to 32 CLIP tokens


def small_sam3_config(image_size: int = 112):
    """A tiny random-init Sam3Config (same structure, D = 256) for smoke tests."""
    from transformers import Sam3Config

    g = image_size // 14
    return Sam3Config(
        vision_config={
            "backbone_config": {
                "model_type": "sam3_vit_model",
                "hidden_size": 32,
                "intermediate_size": 64,
                "num_hidden_layers": 2,
                "num_attention_heads": 2,
                "image_size": image_size,
                "pretrain_image_size": image_size,
                "window_size": g // 2,
                "global_attn_indexes": [1],
            },
            "backbone_feature_sizes": [[4 * g, 4 * g], [2 * g, 2 * g], [g, g]],
        },
        text_config={
            "model_type": "clip_text_model",
            "hidden_size": 32,
            "intermediate_size": 64,
            "num_hidden_layers": 1,
            "num_attention_heads": 2,
            "projection_dim": 32,
            "max_position_embeddings": SAM3_TEXT_TOKENS,
        },
        geometry_encoder_config={"num_layers": 1, "intermediate_size": 128},
        detr_encoder_config={"num_layers": 1, "intermediate_size": 128},
        detr_decoder_config={"num_layers": 1, "intermediate_size": 128, "num_queries": 8},
    )


def hash_tokenizer(vocab_size: int = 49408) -> Callable[[str], tuple[list[int], list[int]]]:
    """A stand-in tokenizer for RANDOM-weight smoke tests only (no CLIP vocabulary offline):
    words hashed to ids between CLIP's start (49406) and end (49407) tokens, padded to 32.
    Real weights must use the checkpoint's CLIP tokenizer."""

    def tok(text: str) -> tuple[list[int], list[int]]:
        words = text.lower().split()[: SAM3_TEXT_TOKENS - 2]
        ids = [int.from_bytes(hashlib.blake2b(w.encode(), digest_size=4).digest()) for w in words]
        ids = [vocab_size - 2] + [i % (vocab_size - 2) for i in ids] + [vocab_size - 1]
        mask = [1] * len(ids) + [0] * (SAM3_TEXT_TOKENS - len(ids))
        return ids + [vocab_size - 1] * (SAM3_TEXT_TOKENS - len(ids)), mask

    return tok


class _Sam3TextEncoder:
    """CLIP text tokens through SAM3's text encoder + projection: (B, 32, 256), cached."""

    def __init__(self, model, tokenize: Callable[[str], tuple[list[int], list[int]]]) -> None:
        self._model, self._tokenize = model, tokenize
        self._cache: dict[str, TextFeatures] = {}

    def encode(self, texts: Sequence[str] | str) -> TextFeatures:
        import torch

        texts = check_texts(texts)
        for t in dict.fromkeys(texts):
            if t not in self._cache:
                ids, mask = self._tokenize(t)
                dev = next(self._model.parameters()).device
                ids_t = torch.tensor([ids], device=dev)
                mask_t = torch.tensor([mask], device=dev)
                with torch.inference_mode():
                    tokens = self._model.get_text_features(
                        input_ids=ids_t, attention_mask=mask_t
                    ).pooler_output
                valid = mask_t.bool()
                pooled = (tokens * valid[..., None]).sum(1) / valid.sum(1, keepdim=True)
                self._cache[t] = TextFeatures((t,), tokens, ~valid, pooled)
        items = [self._cache[t] for t in texts]
        return TextFeatures(
            texts,
            torch.cat([f.tokens for f in items]),
            torch.cat([f.padding_mask for f in items]),
            torch.cat([f.pooled for f in items]),
        )


def _hf_tokenizer(source: str, local_only: bool):
    from transformers import AutoTokenizer

    tk = AutoTokenizer.from_pretrained(source, local_files_only=local_only)

    def tok(text: str) -> tuple[list[int], list[int]]:
        enc = tk(text, padding="max_length", max_length=SAM3_TEXT_TOKENS, truncation=True)
        return list(enc["input_ids"]), list(enc["attention_mask"])

    return tok


class Sam3Backbone(SemanticBackbone):
    """SAM3 as a SemanticBackbone.

    weights: local folder or hub id (transformers format), or None when ``model`` is given.
    model: a prebuilt ``transformers.Sam3Model`` (e.g. ``Sam3Model(small_sam3_config())``).
    tokenizer: callable text -> (ids, attention mask) of length 32; default: the checkpoint's.
    allow_download: permit hub downloads (off by default: no network at run time).
    device: torch device string.
    """

    name = "sam3"
    d_model = 256
    shared_feature_keys = ("pos0", "pos1", "pos2", "pos3")  # sine encodings of the FPN grids

    def __init__(
        self,
        weights: str | Path | None = None,
        model=None,
        tokenizer: Callable[[str], tuple[list[int], list[int]]] | None = None,
        allow_download: bool = False,
        device: str = "cpu",
    ) -> None:
        super().__init__()
        if (weights is None) == (model is None):
            raise BackboneError(
                "Sam3Backbone needs exactly one of weights (path or hub id) or model"
            )
        if model is None:
            from transformers import Sam3Model

            src = str(weights)
            local = Path(src).exists()
            if not local and not allow_download:
                raise BackboneError(
                    f"SAM3 weights {src!r} are not a local folder and allow_download is False"
                )
            model = Sam3Model.from_pretrained(src, local_files_only=not allow_download)
            tokenizer = tokenizer or _hf_tokenizer(src, local_only=not allow_download)
        if tokenizer is None:
            raise BackboneError("a prebuilt SAM3 model needs a tokenizer callable")
        self.model = model.to(device).eval().requires_grad_(False)
        self.device = device
        self.image_size = int(self.model.config.vision_config.backbone_config.image_size)
        self.text_encoder = _Sam3TextEncoder(self.model, tokenizer)
        self._pixel_embed = None
        # The mask decoder's pixel embeddings are an internal tensor; a hook hands them out.
        self.model.mask_decoder.instance_projection.register_forward_hook(self._grab)

    def _grab(self, module, args, output) -> None:
        self._pixel_embed = output

    def _encode_images(self, rgb: np.ndarray) -> ImageFeatures:
        import cv2
        import torch

        rgb = check_rgb(rgb)
        s = self.image_size
        x = np.stack([cv2.resize(v, (s, s), interpolation=cv2.INTER_LINEAR) for v in rgb])
        # SAM3 normalises with mean = std = 0.5 per channel.
        px = torch.from_numpy(x).permute(0, 3, 1, 2).float().div(127.5).sub(1.0).to(self.device)
        with torch.inference_mode():
            vis = self.model.get_vision_features(pixel_values=px)
        fpn, pos = vis.fpn_hidden_states[:-1], vis.fpn_position_encoding[:-1]
        tensors = {f"fpn{i}": f for i, f in enumerate(fpn)}
        tensors.update({f"pos{i}": p for i, p in enumerate(pos)})
        grid = tuple(int(d) for d in fpn[-1].shape[-2:])
        return ImageFeatures(self.name, rgb.shape[1:3], grid, tensors, rgb.shape[0])

    def condition(self, image: ImageFeatures, text: TextFeatures) -> BackboneOutput:
        import torch

        if len(text.texts) != 1:
            raise ValueError(f"condition takes one query, got {len(text.texts)}")
        m, n = self.model, image.n_views
        levels = len([k for k in image.tensors if k.startswith("fpn")])
        fpn = [image.tensors[f"fpn{i}"] for i in range(levels)]
        pos = [image.tensors[f"pos{i}"] for i in range(levels)]
        tokens = text.tokens.to(self.device).expand(n, -1, -1)
        valid = (~text.padding_mask).to(self.device).expand(n, -1)
        with torch.inference_mode():
            enc = m.detr_encoder(
                vision_features=[fpn[-1]],
                text_features=tokens,
                vision_pos_embeds=[pos[-1]],
                text_mask=valid,
            )
            dec = m.detr_decoder(
                vision_features=enc.last_hidden_state,
                text_features=enc.text_features,
                vision_pos_encoding=enc.pos_embeds_flattened,
                text_mask=valid,
                spatial_shapes=enc.spatial_shapes,
            )
            queries = dec.intermediate_hidden_states[-1]
            scores = m.dot_product_scoring(
                decoder_hidden_states=dec.intermediate_hidden_states,
                text_features=enc.text_features,
                text_mask=valid,
            ).squeeze(-1)[-1]  # (N, Q)
            masks = m.mask_decoder(
                decoder_queries=queries,
                backbone_features=list(fpn),
                encoder_hidden_states=enc.last_hidden_state,
                prompt_features=tokens,
                prompt_mask=valid,
            ).pred_masks  # (N, Q, 4h, 4w)
        best = scores.argmax(dim=1)
        mask_logits = masks[torch.arange(n), best]
        presence = dec.presence_logits[-1].reshape(n, -1)[:, 0]
        pixel_embed, self._pixel_embed = self._pixel_embed, None
        keep = valid[0]
        return BackboneOutput(
            memory=enc.last_hidden_state,
            grid_hw=image.grid_hw,
            pixel_embed=pixel_embed,
            text_tokens=text.tokens[0].to(self.device)[keep],
            text_padding_mask=torch.zeros(int(keep.sum()), dtype=torch.bool),
            image_hw=image.image_hw,
            mask_logits=mask_logits,
            presence_logit=presence.amax(),
            extras={"query_scores": scores, "best_query": best},
        )
