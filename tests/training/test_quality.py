"""The confidences' quality target (matching.py ``quality``) and the detector statistics of
quick_eval.py that diagnosed the first recipe."""

import numpy as np
import pytest
import torch

from perception.losses import align_loss
from perception.modeling.decoder import DecoderOutput
from perception.training.matching import _own_quality, matched_loss
from perception.training.quick_eval import auc, view_stats


def _two_objects(Q=5, N=1, H=8, W=8):
    """Instance 0 the left half, 1 the right half; query 0 exact on 0, query 1 a worse copy of
    it (3 of 4 columns), query 2 exact on 1, queries 3-4 empty."""
    gt = torch.zeros(2, N, H, W)
    gt[0, :, :, :4], gt[1, :, :, 4:] = 1, 1
    logits = torch.full((1, N, Q, H, W), -5.0)
    logits[0, :, 0, :, :4] = 5.0
    logits[0, :, 1, :, :3] = 5.0
    logits[0, :, 2, :, 4:] = 5.0
    return gt, logits


def _out(logits, scores):
    B, N, Q = logits.shape[:3]
    return DecoderOutput(logits, scores, torch.zeros(B, N), torch.zeros(B, N, Q, 3),
                         torch.zeros(B, N, Q, 3), None)  # fmt: skip


def test_own_quality_ranks_queries_within_their_instance():
    gt, logits = _two_objects()
    det = logits[0].reshape(1, 5, -1)
    masks = gt.reshape(2, 1, -1)
    vis = masks.sum(-1) > 0
    u, rank = _own_quality(det, masks, vis, [0, 1], [0], torch.ones(2))
    assert torch.allclose(u, torch.tensor([1.0, 0.75, 1.0, 0.0, 0.0]))
    # each instance's best query ranks first; the worse copy of instance 0 second
    assert rank[0] == 0 and rank[2] == 0 and rank[1] == 1


def test_every_query_quality_raises_a_good_duplicate_matched_does_not():
    gt, logits = _two_objects()
    grads = {}
    for quality in ("matched", "every_query"):
        scores = torch.full((1, 1, 5), -3.0, requires_grad=True)  # p = 0.05: below every target
        total, _ = matched_loss(_out(logits, scores), [gt], [torch.zeros(2, 3)],
                                torch.tensor([0]), torch.tensor([0]), quality=quality)  # fmt: skip
        total.backward()
        grads[quality] = scores.grad[0, 0]
    # the 0.75-IoU copy: pushed down as unmatched by the first recipe, up by its own quality
    assert grads["matched"][1] > 0 and grads["every_query"][1] < 0
    # both push the matched queries up and the empty ones down (from p = 0.05: barely)
    for g in grads.values():
        assert g[0] < 0 and g[2] < 0 and g[3] > 0 and g[4] > 0


def test_unknown_quality_is_refused():
    gt, logits = _two_objects()
    with pytest.raises(ValueError, match="quality"):
        matched_loss(_out(logits, torch.zeros(1, 1, 5)), [gt], [torch.zeros(2, 3)],
                     torch.tensor([0]), torch.tensor([0]), quality="best")  # fmt: skip


def test_align_loss_with_a_given_rank_discounts_lower_ranks():
    s = torch.zeros(1, 2, requires_grad=True)
    u = torch.tensor([[0.9, 0.9]])
    align_loss(s, u, rank=torch.tensor([[0, 3]])).backward()
    assert s.grad[0, 0] < s.grad[0, 1]  # rank 0 pulled up harder than rank 3


def test_view_stats_counts_cover_duplicates_and_false_positives():
    # 3 instances visible; queries: 0 on instance 0, 1 a duplicate of it, 2 on nothing,
    # 3 on instance 2 but below the confidence threshold
    iou = np.array([[0.9, 0.0, 0.0], [0.7, 0.0, 0.0], [0.1, 0.2, 0.0], [0.0, 0.0, 0.8]])
    prob = np.array([0.9, 0.8, 0.6, 0.1])
    s = view_stats(iou, prob, np.array([True, True, True]))
    assert (s["covered_conf"], s["dup"], s["fp"], s["confident"]) == (1, 1, 1, 3)
    assert s["covered_oracle"] == 2  # instances 0 and 2 have a query at IoU >= 0.5
    assert sorted(s["pos"]) == [0.1, 0.9]


def test_auc():
    assert auc([0.9, 0.8], [0.1, 0.2]) == 1.0
    assert auc([0.1], [0.9]) == 0.0
    assert auc([0.5], [0.5]) == 0.5
    assert np.isnan(auc([], [0.5]))
