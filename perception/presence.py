"""Reading "the object is here" from a part's outputs: the presence rules and the calibration
record a checkpoint ships (fitted on training scenes by ``perception/training/calibrate*.py``).

Rules (per query over N views, Q decoder queries): presence_mean / presence_max = mean / max
over views of sigmoid(presence logit); score_max = max over views and queries of
sigmoid(score); score_consensus = mean over views of the best query's sigmoid(score);
backbone_max = max over views of the frozen backbone's presence head; mask_max =
sigmoid(max over views and pixels of the backbone's mask logit / 8); instance_consensus = the
best 3D instance's multi-view consensus score (the Localizer reads it off its instances);
mask_and_consensus = a logistic model of both, sigmoid(w0 + w1 logit(mask_max) + w2
logit(instance_consensus)): one view's confident pixel and several views' agreement are
separate evidence, and each alone misreads a world the other reads well.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import torch

MASK_LOGIT_SCALE = 0.125
INSTANCE_CONSENSUS = "instance_consensus"
MASK_AND_CONSENSUS = "mask_and_consensus"
INSTANCE_RULES = (INSTANCE_CONSENSUS, MASK_AND_CONSENSUS)  # rules that read the 3D instances
_EPS = 1e-4  # logits of values clipped to [eps, 1 - eps]
RULES = (
    "presence_mean",
    "presence_max",
    "score_max",
    "score_consensus",
    "backbone_max",
    "mask_max",
)


@dataclass(frozen=True)
class PresenceCalibration:
    """rule: one of RULES or INSTANCE_RULES; threshold: absent below it; by_rig: thresholds
    for particular capture rigs (``Capture.meta["rig"]``, e.g. "wrist"); weights: (w0, w1, w2)
    of the mask_and_consensus rule."""

    rule: str
    threshold: float
    by_rig: Mapping[str, float] = field(default_factory=dict)
    weights: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.rule not in (*RULES, *INSTANCE_RULES):
            raise ValueError(f"presence rule {self.rule!r}; allowed: {RULES + INSTANCE_RULES}")
        if (self.rule == MASK_AND_CONSENSUS) != (len(self.weights) == 3):
            raise ValueError(
                f"presence rule {self.rule!r} with {len(self.weights)} weights; "
                f"{MASK_AND_CONSENSUS} takes 3 (bias, mask_max, instance_consensus), others none"
            )

    @classmethod
    def from_checkpoint(cls, blob: Mapping) -> PresenceCalibration | None:
        """The record a checkpoint carries (keys presence_rule, presence_threshold and
        optionally presence_thresholds), or None when it was not calibrated."""
        if "presence_rule" not in blob or blob["presence_rule"] is None:
            return None
        by_rig = {str(k): float(v) for k, v in dict(blob.get("presence_thresholds", {})).items()}
        weights = tuple(float(w) for w in blob.get("presence_weights", ()))
        return cls(
            str(blob["presence_rule"]), float(blob.get("presence_threshold", 0.5)), by_rig,
            weights,
        )  # fmt: skip

    def threshold_for(self, rig: str | None) -> float:
        return float(self.by_rig.get(rig, self.threshold)) if rig is not None else self.threshold


def presence_value(
    rule: str,
    presence_logit: torch.Tensor,
    scores: torch.Tensor | None,
    backbone_presence: torch.Tensor | None = None,
    backbone_mask: torch.Tensor | None = None,
) -> float:
    """presence_logit (N,), scores (N, Q) of one query from the decoder; backbone_presence (N,)
    or a scalar, backbone_mask (N, h, w): the backbone's logits (needed by the backbone rules)."""
    import torch

    if rule in ("backbone_max", "mask_max"):
        sig = backbone_presence if rule == "backbone_max" else backbone_mask
        if sig is None:
            raise ValueError(f"presence rule {rule!r} needs the backbone's outputs")
        # the max over thousands of pixel logits is far out on the sigmoid (float32 rounds it
        # to 1.0), so it is read at 1/8 scale where thresholds stay resolvable
        scale = MASK_LOGIT_SCALE if rule == "mask_max" else 1.0
        return float((torch.as_tensor(sig).double().max() * scale).sigmoid())
    if rule == "presence_mean":
        return float(presence_logit.sigmoid().mean())
    if rule == "presence_max":
        return float(presence_logit.sigmoid().max())
    if rule == "score_max":
        return float(scores.sigmoid().max())
    if rule == "score_consensus":
        return float(scores.sigmoid().amax(-1).mean())
    raise ValueError(f"presence rule {rule!r}; allowed: {RULES}")


def presence_logit(p: float) -> float:
    """log(p / (1 - p)) with p clipped to [1e-4, 1 - 1e-4]."""
    p = min(max(float(p), _EPS), 1.0 - _EPS)
    return math.log(p / (1.0 - p))


def combined_presence(weights, mask_max: float, consensus: float) -> float:
    """The mask_and_consensus rule's probability from its two inputs (each in [0, 1])."""
    w0, w1, w2 = weights
    z = w0 + w1 * presence_logit(mask_max) + w2 * presence_logit(consensus)
    return 1.0 / (1.0 + math.exp(-max(min(z, 60.0), -60.0)))


def decoder_presence(
    cal: PresenceCalibration | None, presence_logit, scores, backbone_out
) -> float:
    """Object-present probability of a decoder's answer by its calibrated rule, default: the
    mean over views of its presence head."""
    if cal is None:
        return float(presence_logit.sigmoid().mean())
    return presence_value(
        cal.rule, presence_logit, scores, backbone_out.presence_logit, backbone_out.mask_logits
    )


def backbone_presence(cal: PresenceCalibration | None, out, instances) -> float:
    """Without a decoder (or a decoder calibrated on its instances): the calibrated rule
    (shipped in the checkpoint), else the backbone's presence head (max over views).
    ``instance_consensus`` reads the best instance's multi-view consensus score: an object is
    there when most views see it; ``mask_and_consensus`` weighs it with the mask_max value."""
    if cal is None:
        return float(out.presence_logit.float().amax().sigmoid())
    if cal.rule == INSTANCE_CONSENSUS:
        return float(instances[0].score) if instances else 0.0
    if cal.rule == MASK_AND_CONSENSUS:
        m = presence_value("mask_max", out.presence_logit, None, None, out.mask_logits)
        return combined_presence(cal.weights, m, instances[0].score if instances else 0.0)
    return presence_value(cal.rule, out.presence_logit, None, out.presence_logit, out.mask_logits)
