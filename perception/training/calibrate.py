"""Presence calibration on TRAINING scenes (never the validation split): which decoder output
says "the object is here", and at which threshold.

The rules are ``perception.presence.RULES`` (score_max is the paper's "derived from the
highest-confidence mask score"; mask_max: an object is there if some pixel is confidently it).
For each rule the threshold
maximising balanced accuracy (present found, absent rejected) on half the samples is kept and
the rule is scored on the other half. Samples use the rig views (0-3), the deployment views. The
best rule goes into the decoder checkpoint (``presence_rule``, ``presence_threshold``).
"""

from __future__ import annotations

import numpy as np
import torch

from perception.presence import RULES, presence_value
from perception.training.decoder_inputs import build_inputs, uses_pixel_pos
from perception.training.queries import sample_query


def _best_threshold(v: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    best = (0.5, -1.0)
    for t in np.unique(np.r_[v, 0.5]):
        acc = 0.5 * (np.mean(v[y] >= t) + np.mean(v[~y] < t))
        if acc > best[1]:
            best = (float(t), float(acc))
    return best


def fit_rules(vals: dict, y: np.ndarray, half: np.ndarray, margin: bool = False) -> dict:
    """Per rule: the threshold of best balanced accuracy on the ``half`` samples (with
    ``margin``: midway to the next value below it, the same split with the widest margin) and
    its balanced accuracy on the others. vals: rule -> (n,) values; y, half: (n,) bool."""
    res = {}
    for r, v in vals.items():
        thr, _ = _best_threshold(v[half], y[half])
        below = v[half][v[half] < thr]
        if margin and len(below):
            thr = 0.5 * (thr + float(below.max()))
        h = ~half
        acc = 0.5 * (np.mean(v[h][y[h]] >= thr) + np.mean(v[h][~y[h]] < thr))
        res[r] = (thr, float(acc))
    return res


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1e-3, iters: int = 50) -> np.ndarray:
    """Class-balanced logistic regression by Newton's method: x (n, d) features, y (n,) bool ->
    (d + 1,) weights (bias first) of P(y) = sigmoid(w0 + x @ w[1:]); both classes weigh alike,
    as the balanced accuracy the thresholds maximise does."""
    X = np.c_[np.ones(len(x)), x].astype(np.float64)
    yf = y.astype(np.float64)
    sw = np.where(y, 0.5 / max(int(y.sum()), 1), 0.5 / max(int((~y).sum()), 1))
    w = np.zeros(X.shape[1])
    reg = l2 * np.eye(X.shape[1])
    reg[0, 0] = 0.0  # the bias is not shrunk
    for _ in range(iters):
        p = 1.0 / (1.0 + np.exp(-np.clip(X @ w, -60, 60)))
        grad = X.T @ (sw * (p - yf)) + reg @ w
        hess = (X * (sw * p * (1 - p))[:, None]).T @ X + reg
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.abs(step).max() < 1e-8:
            break
    return w


def best_rule(res: dict) -> dict:
    """fit_rules' result -> {"rule", "threshold", "heldout_balanced_acc", "rules"}: the rule of
    best held-out balanced accuracy."""
    best = max(res, key=lambda r: res[r][1])
    return {"rule": best, "threshold": res[best][0], "heldout_balanced_acc": res[best][1],
            "rules": res}  # fmt: skip


@torch.no_grad()
def calibrate_presence(decoder, feats, vocab, n: int = 256, seed: int = 99,
                       views_used=(0, 1, 2, 3)):  # fmt: skip
    """feats: a features.FeatureSource over the TRAINING cache -> {"rule", "threshold",
    "heldout_balanced_acc", "rules": {rule: (thr, acc)}}."""
    cache = feats.cache
    rng = np.random.default_rng(seed)
    items = []
    while len(items) < n:
        s = int(rng.integers(cache.n_scenes))
        views = list(views_used)
        kind = "absent" if len(items) % 2 else None  # balanced present / absent
        q = sample_query(cache.objects(s, views), vocab, "train", rng, kind=kind, p_absent=0.0)
        if q is not None:
            items.append((s, views, q))
    decoder.eval()
    vals = {r: [] for r in RULES}
    y = []
    pp = uses_pixel_pos(decoder, feats.d_pix)
    for i in range(0, n, 8):
        chunk = items[i : i + 8]
        batch = build_inputs(feats, chunk, [False] * len(chunk), pp)
        out = decoder(**batch.kw)
        for b in range(len(chunk)):
            y.append(int(batch.primary[b]) >= 0)
            bb = batch.backbone[b]
            for r in RULES:
                vals[r].append(
                    presence_value(r, out.presence_logit[b], out.scores[b], bb[0], bb[1])
                )
    y = np.array(y)
    half = np.arange(len(y)) % 4 < 2
    return best_rule(fit_rules({r: np.array(vals[r]) for r in RULES}, y, half))
