"""What one evaluation query runs through (eval.py): a val scene's rig views with their
geometries (``SceneContext``), the variants (a decoder checkpoint, or the backbone alone with its
mask split into connected components), and ``run_query`` (conditioning, decoder, 3D-merged
candidates, presence gate, spatial selection)."""

from __future__ import annotations

import numpy as np
import torch

from perception.centroid import TABLE_PLANE, fit_support_plane
from perception.spatial.parser import parse_query
from perception.spatial.selection import Candidates, select
from perception.training.calibrate import presence_value
from perception.training.candidates import build_instances, components
from perception.training.decoder_task import pixel_inputs, uses_pixel_pos
from perception.training.pretrain import upsample_logits

RIG_VIEWS = (0, 1, 2, 3)
MEMBER_RULE = {"min_score": 0.3, "rel_score": 0.0}  # set by --min-score / --rel-score


class SceneContext:
    """One scene's rig views: backbone features, calibrated (and optional pose-free) geometry."""

    def __init__(self, net, scene, posefree: bool):
        from perception.modeling.world_pe import token_positions

        v = list(RIG_VIEWS)
        self.scene, self.views = scene, v
        x = torch.from_numpy(scene.rgb[v]).permute(0, 3, 1, 2).float().div_(255.0)
        with torch.no_grad():
            self.feats = net.encode(x)
        gh, gw = self.feats["f8"].shape[-2:]
        self.hw = scene.rgb.shape[1:3]
        self.gt_masks = scene.mask[v]
        depth, K = scene.depth_m[v], scene.K[v]
        self.posefree_error: str | None = None
        self.geo = {
            "calibrated": self._geometry(
                depth, K, scene.T_world_cam[v], (gh, gw), token_positions, TABLE_PLANE, np.eye(4)
            )
        }
        if posefree:
            try:
                self.geo["posefree"] = self._posefree(depth, K, (gh, gw), token_positions)
            except ValueError as e:  # GeometryError: views do not overlap enough
                self.posefree_error = f"{type(e).__name__}: {e}"

    @staticmethod
    def _geometry(depth, K, T, grid, token_positions, plane, T_frame_world):
        from perception.geometry.base import unproject

        pts = unproject(depth, K, T)
        valid = np.isfinite(pts).all(-1) & (depth > 0)
        pts = np.nan_to_num(pts).astype(np.float64)
        pos, ok = token_positions(
            torch.from_numpy(depth).double()[None],
            torch.from_numpy(K).double()[None],
            torch.from_numpy(T).double()[None],
            grid,
        )
        return {
            "points": pts,
            "valid": valid,
            "pos": pos.float(),
            "pos_valid": ok,
            "plane": plane,
            "T_frame_world": T_frame_world,
        }

    def _posefree(self, depth, K, grid, token_positions):
        from perception.capture import Capture, View
        from perception.geometry.posefree import PoseFreeProvider

        s = self.scene
        cap = Capture(tuple(View(f"v{i}", s.rgb[i], s.depth_m[i], s.K[i]) for i in self.views))
        g = PoseFreeProvider().estimate(cap)
        T = np.asarray(g.T_world_cam, np.float64)
        geo = self._geometry(
            depth, K, T, grid, token_positions, None, np.linalg.inv(s.T_world_cam[self.views[0]])
        )
        pts = geo["points"][geo["valid"]]
        rng = np.random.default_rng(0)
        geo["plane"] = fit_support_plane(pts[rng.choice(len(pts), min(4000, len(pts)), False)], rng)
        return geo


class DecoderVariant:
    def __init__(self, name, decoder, net, text_cache):
        self.name, self.decoder, self.net, self.text = name, decoder, net, text_cache
        self.pixel_pos = uses_pixel_pos(decoder, net)
        self.rule = getattr(decoder, "presence_rule", "presence_mean")
        self.threshold = float(getattr(decoder, "presence_threshold", 0.5))

    @torch.no_grad()
    def predict(self, ctx: SceneContext, phrase: str, qualifier: int, geo: dict):
        o = self.net.condition(ctx.feats, self.text.pooled([phrase]))
        tok, pad = self.text.tokens([phrase])
        pix = pixel_inputs(
            o.pixel_embed,
            torch.from_numpy(geo["points"][:, 1::2, 1::2]).float(),
            torch.from_numpy(geo["valid"][:, 1::2, 1::2]),
            self.pixel_pos,
            o.mask_logits,
        )
        out = self.decoder(
            o.memory[None],
            geo["pos"],
            self.net.text_proj(tok),
            pix[None],
            torch.tensor([qualifier]),
            geo["pos_valid"],
            pad,
        )
        probs = upsample_logits(out.mask_logits[0], ctx.hw).sigmoid().numpy()
        pres = presence_value(
            self.rule, out.presence_logit[0], out.scores[0], o.presence_logit, o.mask_logits
        )
        return (
            probs,
            out.scores[0].sigmoid().numpy(),
            pres,
            out.centroid[0].numpy(),
        )


class BackboneVariant:
    """The backbone with no decoder. Presence: mean over views of its presence head > 0.5, or a
    calibrated rule that reads the backbone only (``backbone_max`` / ``mask_max``)."""

    name = "backbone alone"

    def __init__(self, net, text_cache, rule: str = "mean", threshold: float = 0.5):
        if rule not in ("mean", "backbone_max", "mask_max"):
            raise ValueError(f"backbone-alone presence rule {rule!r}")
        self.net, self.text = net, text_cache
        self.rule, self.threshold = rule, float(threshold)

    @torch.no_grad()
    def predict(self, ctx: SceneContext, phrase: str, qualifier: int, geo: dict):
        o = self.net.condition(ctx.feats, self.text.pooled([phrase]))
        prob = upsample_logits(o.mask_logits, ctx.hw).sigmoid().numpy()
        pres = o.presence_logit.sigmoid().numpy()
        comps = [components(prob[n]) for n in range(prob.shape[0])]
        M = max(1, max(len(c) for c in comps))
        probs = np.zeros((prob.shape[0], M, *ctx.hw), np.float32)
        conf = np.zeros((prob.shape[0], M), np.float32)
        for n, cs in enumerate(comps):
            for m, c in enumerate(cs):
                probs[n, m], conf[n, m] = c, pres[n] * float(c[c > 0.5].mean())
        if self.rule == "mean":
            presence = float(pres.mean())
        else:
            presence = presence_value(
                self.rule, o.presence_logit, conf, o.presence_logit, o.mask_logits
            )
        return probs, conf, presence, None


def _instances(variant, ctx, phrase, qual, geo):
    probs, conf, presence, head = variant.predict(ctx, phrase, qual, geo)
    insts = build_instances(
        probs, conf, geo["points"], geo["valid"], geo["plane"], head, **MEMBER_RULE
    )
    return insts, probs, presence


def _candidates(insts) -> Candidates:
    return Candidates(
        np.stack([i.centroid_m for i in insts]),
        sizes=np.array([i.size_px for i in insts]),
        extents_m=np.stack([i.extent_m for i in insts]),
        scores=np.array([i.score for i in insts]),
    )


def run_query(variant, ctx: SceneContext, text: str, geo: dict):
    """-> (chosen Instance or None, all query probs (N, M, H, W), presence)."""
    p = parse_query(text)
    insts, probs, presence = _instances(variant, ctx, p.target_phrase, p.qualifier_index, geo)
    if presence < variant.threshold or not insts:
        return None, probs, presence
    refs = None
    if p.relation is not None:
        r_insts, _, _ = _instances(variant, ctx, p.reference_phrase, 0, geo)
        if not r_insts:
            return None, probs, presence
        refs = _candidates(r_insts)
    sel = select(p, _candidates(insts), refs)
    return (insts[sel.index] if sel.index is not None else None), probs, presence
