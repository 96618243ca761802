"""One object phrase on a cached capture -> its 3D instances and presence (the ``Proposal``).

The backbone conditions the capture's image features on the phrase; then either the backbone
alone (its semantic mask split into connected components and depth pieces) or the GASA
decoder (its query masks, split the same way) proposes per-view masks, which are lifted and
merged into instances (perception.instances). Presence follows the calibrated rule of the
part that answers (perception.presence). Parts are injected; nothing here is cached.
"""

from __future__ import annotations

import time

import numpy as np

from perception.capture_state import CaptureState
from perception.instances import InstanceConfig, build_instances
from perception.modeling.pixel_inputs import cell_centres, pixel_input_mode, pixel_inputs
from perception.presence import (
    INSTANCE_RULES,
    PresenceCalibration,
    backbone_presence,
    decoder_presence,
)
from perception.proposals import Proposal, split_components, split_queries
from perception.upright import turn_back


def reads_instances(calibration: PresenceCalibration | None) -> bool:
    """Whether presence is read from the 3D instances (an instance rule), not from a part's
    outputs alone: the backbone's rule, or a decoder calibrated through the Localizer."""
    return calibration is not None and calibration.rule in INSTANCE_RULES


def decoder_pixel_inputs(decoder, state: CaptureState, out):
    """The decoder's pixel embeddings (perception.modeling.pixel_inputs): the backbone's,
    plus (when the decoder was trained with them, per its pix_dim) the backbone mask prior
    and the positional channels at the embedding cells' centres."""
    pix = out.pixel_embed
    mode = pixel_input_mode(decoder.cfg.pix_dim, pix.shape[1])
    if not mode:
        return pix
    pts, ok = cell_centres(state.pixel_points, state.pixel_valid, tuple(pix.shape[-2:]))
    return pixel_inputs(pix, pts, ok, mode, out.mask_logits)


def propose_phrase(
    state: CaptureState,
    phrase: str,
    backbone,
    decoder,
    calibration: PresenceCalibration | None,
    config: InstanceConfig,
    qualifier_index: int,
    timings: dict,
) -> Proposal:
    """Text conditioning + decoder (or the backbone alone) + instances for one phrase in the
    backbone's words; adds each stage's seconds to ``timings`` ("text", "decoder",
    "instances")."""
    import torch
    import torch.nn.functional as F

    t0 = time.perf_counter()
    text = backbone.encode_text(phrase).select(0)
    out = turn_back(backbone.condition(state.image_feats, text), state.layout,
                    state.image_feats.grid_hw)  # fmt: skip
    t1 = time.perf_counter()
    H, W = state.geometry.hw
    on_instances = reads_instances(calibration)
    with torch.inference_mode():
        if decoder is None:  # backbone alone: one semantic mask per view
            logits = out.mask_logits[:, None]  # (N, 1, h, w)
            scores = None
        else:
            dec = decoder(
                memory=out.memory[None],
                positions=state.positions,
                text=out.text_tokens[None],
                pixel_embeddings=decoder_pixel_inputs(decoder, state, out)[None],
                qualifier_index=torch.tensor([qualifier_index]),
                position_valid=state.position_valid,
                text_padding_mask=out.text_padding_mask[None],
                position_encoding=state.position_encoding,
            )
            logits = dec.mask_logits[0]  # (N, Q, h, w)
            if not on_instances:
                presence = decoder_presence(calibration, dec.presence_logit[0], dec.scores[0], out)
            scores = torch.sigmoid(dec.scores[0])
        probs = torch.sigmoid(F.interpolate(logits.float(), size=(H, W), mode="bilinear"))
    probs = model_probs = probs.numpy()
    geo, pts = state.geometry, state.points_m
    if scores is None:  # instances are the semantic mask's connected components
        view_presence = torch.sigmoid(out.mask_logits.flatten(1).amax(1).float()).numpy()
        probs, scores = split_components(
            probs, view_presence, config.mask_threshold, config.min_pixels,
            pts, geo.valid, config.depth_gap_m,
        )  # fmt: skip
        model_probs = probs
    elif config.split_queries:  # and a decoder's query masks into theirs
        probs, scores = split_queries(
            probs, scores.numpy(), config.score_threshold, config.mask_threshold,
            config.min_pixels, pts, geo.valid, config.depth_gap_m,
        )  # fmt: skip
    else:
        scores = scores.numpy()
    t2 = time.perf_counter()
    inst = build_instances(probs, scores, pts, geo.valid, state.plane, config,
                           np.asarray(geo.K), np.asarray(geo.T_world_cam))  # fmt: skip
    if decoder is None or on_instances:
        presence = backbone_presence(calibration, out, inst)
    t3 = time.perf_counter()
    for k, dt in (("text", t1 - t0), ("decoder", t2 - t1), ("instances", t3 - t2)):
        timings[k] = timings.get(k, 0.0) + dt
    return Proposal(inst, presence, probs, model_probs)
