"""The GASA decoder (paper Sec. "Decoder Architecture", appendix "GASA Decoder Layer").

Each of the ``layers`` layers runs, with residual + LayerNorm after each (post-norm):
  (1) self-attention among the Q object queries and the presence token,
  (2) text cross-attention (every layer, as in SAM3),
  (3) GASA cross-attention to the memory with the geometric bias (gasa.py),
  (4) FFN D -> ffn_dim -> D with GELU.
The spatial qualifier embedding E[k] (num_qualifiers x D, N(0, 0.02), k = 0 none) is added to
every object query (not to the presence token) before layer 1.

Modes: ``per_view`` decodes each view's memory with its own copy of the queries (B*N groups);
``cross_view`` concatenates all views' memories (one world frame) and decodes one query set, whose
outputs are broadcast over the view axis so both modes return the same shapes.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import nn

from perception.modeling.config import DecoderConfig
from perception.modeling.gasa import GASACrossAttention, MultiHeadAttention
from perception.modeling.heads import CentroidHead, MaskHead, ScoreHead
from perception.modeling.kernels import make_kernel
from perception.modeling.world_pe import WorldPositionalEncoding
from perception.presence import PresenceCalibration


class DecoderInputError(ValueError):
    """A decoder input has the wrong shape or dtype; the message names it and what is expected."""


class DecoderOutput(NamedTuple):
    """Decoder results. B batch, N views, Q queries, H x W pixel-embedding resolution.

    mask_logits: (B, N, Q, H, W) per-view mask logits.
    scores: (B, N, Q) confidence logits (cross_view: equal along N).
    presence_logit: (B, N) object-present logit (cross_view: equal along N).
    centroid: (B, N, Q, 3) [m] per-query 3D centroid regression (anchor + offset).
    anchors: (B, N, Q, 3) [m] final per-query anchors.
    attention: per layer GASA weights (B*G, heads, Q + 1, L_g), G = N (per_view) or 1
        (cross_view, L_g = N*L); index Q is the presence token. None unless requested.
    """

    mask_logits: torch.Tensor
    scores: torch.Tensor
    presence_logit: torch.Tensor
    centroid: torch.Tensor
    anchors: torch.Tensor
    attention: tuple[torch.Tensor, ...] | None


class DecoderLayer(nn.Module):
    """One GASA decoder layer; see module docstring."""

    def __init__(self, cfg: DecoderConfig):
        super().__init__()
        d = cfg.dim
        self.self_attn = MultiHeadAttention(d, cfg.heads)
        self.text_attn = MultiHeadAttention(d, cfg.heads)
        kernel = make_kernel(cfg.kernel, cfg.kernel_hidden, cfg.rbf_sigma_m, cfg.rbf_learnable)
        self.gasa = GASACrossAttention(d, cfg.heads, kernel, cfg.beta_init)
        self.ffn = nn.Sequential(nn.Linear(d, cfg.ffn_dim), nn.GELU(), nn.Linear(cfg.ffn_dim, d))
        self.norms = nn.ModuleList(nn.LayerNorm(d) for _ in range(4))
        self.drop = nn.Dropout(cfg.dropout)

    def forward(self, x, text, text_valid, memory, positions, key_valid, anchors):
        """x (G, Q+1, D); text (G, T, D); text_valid (G, T); memory (G, L, D);
        positions (G, L, 3); key_valid (G, L); anchors (G, Q+1, 3) or None."""
        x = self.norms[0](x + self.drop(self.self_attn(x, x)))
        x = self.norms[1](x + self.drop(self.text_attn(x, text, text_valid)))
        g = self.gasa(x, memory, positions, key_valid, anchors)
        x = self.norms[2](x + self.drop(g.out))
        x = self.norms[3](x + self.drop(self.ffn(x)))
        return x, g


def _expect(name: str, t: torch.Tensor, shape: tuple, floating: bool = True) -> None:
    """shape entries: int (exact) or None (any)."""
    ok = t.ndim == len(shape) and all(
        s is None or s == n for s, n in zip(shape, t.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise DecoderInputError(f"{name} must have shape {want}, got {tuple(t.shape)}")
    if floating and not t.is_floating_point():
        raise DecoderInputError(f"{name} must be a float tensor, got {t.dtype}")


class GASADecoder(nn.Module):
    """forward(memory, positions, text, pixel_embeddings, qualifier_index, ...) -> DecoderOutput.

    presence: how "present" is read from its outputs, from its checkpoint (``load_decoder``)."""

    presence: PresenceCalibration | None = None
    backbone_name: str | None = None  # the backbone whose features it was trained on

    def __init__(self, cfg: DecoderConfig):
        super().__init__()
        self.cfg = cfg
        d = cfg.dim
        self.query_embed = nn.Parameter(torch.randn(cfg.num_queries, d) * 0.02)
        self.presence_token = nn.Parameter(torch.randn(1, d) * 0.02)
        self.qualifier_embed = nn.Parameter(torch.randn(cfg.num_qualifiers, d) * 0.02)
        self.world_pe = (
            WorldPositionalEncoding(d, cfg.pe_bands, cfg.pe_normalize) if cfg.world_pe else None
        )
        self.layers = nn.ModuleList(DecoderLayer(cfg) for _ in range(cfg.layers))
        self.mask_head = MaskHead(d, cfg.pix_dim)
        self.score_head = ScoreHead(d)
        self.presence_head = ScoreHead(d)
        self.centroid_head = CentroidHead(d)

    def encode_positions(self, positions: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """World PE of token positions (B, N, L, 3) [m], valid (B, N, L) -> (B, N, L, D).
        Depends on geometry only: callers may cache it per capture and pass it to forward."""
        B, N, L, _ = positions.shape
        if self.world_pe is None:
            return positions.new_zeros(B, N, L, self.cfg.dim)
        pe = self.world_pe(positions.reshape(B, N * L, 3), valid.reshape(B, N * L))
        return pe.view(B, N, L, -1)

    def _check(self, memory, positions, valid, text, text_pad, pix, qual, anchors) -> None:
        _expect("memory", memory, (None, None, None, self.cfg.dim))
        B, N, L, _ = memory.shape
        _expect("positions", positions, (B, N, L, 3))
        if valid is not None:
            _expect("position_valid", valid, (B, N, L), floating=False)
        _expect("text", text, (B, None, self.cfg.dim))
        if text_pad is not None:
            _expect("text_padding_mask", text_pad, (B, text.shape[1]), floating=False)
        _expect("pixel_embeddings", pix, (B, N, self.cfg.pix_dim, None, None))
        _expect("qualifier_index", qual, (B,), floating=False)
        if qual.numel() and (qual.min() < 0 or qual.max() >= self.cfg.num_qualifiers):
            raise DecoderInputError(
                f"qualifier_index must be in [0, {self.cfg.num_qualifiers}), got {qual.tolist()}"
            )
        if anchors is not None:
            _expect("query_anchors", anchors, (B, self.cfg.num_queries, 3))

    def forward(
        self,
        memory: torch.Tensor,
        positions: torch.Tensor,
        text: torch.Tensor,
        pixel_embeddings: torch.Tensor,
        qualifier_index: torch.Tensor,
        position_valid: torch.Tensor | None = None,
        text_padding_mask: torch.Tensor | None = None,
        query_anchors: torch.Tensor | None = None,
        position_encoding: torch.Tensor | None = None,
        return_attention: bool = False,
    ) -> DecoderOutput:
        """memory: (B, N, L, D) text-conditioned tokens; positions: (B, N, L, 3) [m], world frame;
        text: (B, T, D); pixel_embeddings: (B, N, D_pix, H, W); qualifier_index: (B,) int64
        in [0, num_qualifiers); position_valid: (B, N, L) bool (True = token has a 3D point),
        default all True; text_padding_mask: (B, T) bool (True = padding); query_anchors:
        (B, Q, 3) [m] optional first anchors (override anchor_init); position_encoding:
        (B, N, L, D) cached ``encode_positions`` output."""
        cfg = self.cfg
        self._check(
            memory,
            positions,
            position_valid,
            text,
            text_padding_mask,
            pixel_embeddings,
            qualifier_index,
            query_anchors,
        )
        B, N, L, D = memory.shape
        Q = cfg.num_queries
        valid = (
            torch.ones(B, N, L, dtype=torch.bool, device=memory.device)
            if position_valid is None
            else position_valid
        )
        if self.world_pe is not None:
            pe = (
                self.encode_positions(positions, valid)
                if position_encoding is None
                else position_encoding
            )
            _expect("position_encoding", pe, (B, N, L, D))
            memory = memory + pe
        G = N if cfg.mode == "per_view" else 1
        mem = memory.reshape(B * G, (N // G) * L, D)
        pos = positions.reshape(B * G, (N // G) * L, 3)
        key_valid = valid.reshape(B * G, (N // G) * L)
        text_valid = None if text_padding_mask is None else ~text_padding_mask
        text_g = text.repeat_interleave(G, dim=0)
        text_valid_g = None if text_valid is None else text_valid.repeat_interleave(G, dim=0)

        queries = self.query_embed.unsqueeze(0) + self.qualifier_embed[qualifier_index][:, None]
        x = torch.cat([queries, self.presence_token.expand(B, 1, D)], dim=1)  # (B, Q+1, D)
        x = x.repeat_interleave(G, dim=0)
        anchors = self._initial_anchors(pos, key_valid, query_anchors, G)

        attention = []
        for layer in self.layers:
            x, g = layer(x, text_g, text_valid_g, mem, pos, key_valid, anchors)
            if anchors is None or cfg.update_anchors:
                anchors = g.anchors
            if return_attention:
                attention.append(g.weights)
        assert anchors is not None

        q = x[:, :Q].reshape(B, G, Q, D).expand(B, N, Q, D)  # cross_view: broadcast over N
        a = anchors[:, :Q].reshape(B, G, Q, 3).expand(B, N, Q, 3)
        presence = self.presence_head(x[:, Q]).view(B, G).expand(B, N)
        return DecoderOutput(
            mask_logits=self.mask_head(q, pixel_embeddings),
            scores=self.score_head(q),
            presence_logit=presence,
            centroid=self.centroid_head(q, a),
            anchors=a,
            attention=tuple(attention) if return_attention else None,
        )

    def _initial_anchors(self, pos, key_valid, query_anchors, G):
        """First anchors (B*G, Q+1, 3), or None: the first GASA layer then derives them from each
        query's content attention (anchor_init='attention'). The presence token's anchor is the
        mean valid token position when anchors are given."""
        Q = self.cfg.num_queries
        w = key_valid.to(pos.dtype).unsqueeze(-1)
        mean = (pos * w).sum(1, keepdim=True) / w.sum(1, keepdim=True).clamp_min(1.0)
        if query_anchors is not None:
            qa = query_anchors.repeat_interleave(G, dim=0)
            return torch.cat([qa, mean], dim=1)
        if self.cfg.anchor_init == "mean":
            return mean.expand(-1, Q + 1, 3)
        return None
