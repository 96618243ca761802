"""Stage 1: the sim backbone alone as a single-view, text-conditioned segmenter (the SAM3
stand-in). Each sample is one view and one phrase ("red mug", "cup"); the target is the union of
every instance the phrase names in that view (a semantic detector, as SAM3 finds all instances),
empty for a phrase naming nothing in the scene. Loss: BCE + Dice on the mask (upsampled to the
image), BCE on the presence logit.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from perception.training.augment import sensor_jitter, zoom
from perception.training.data import MIN_VISIBLE_PX, ShardStore, instance_pixel_counts
from perception.training.lookalikes import class_frequency, lookalike_absent
from perception.training.queries import SceneObjects, sample_query
from perception.training.vocab import Vocabulary


@dataclass
class ViewStore:
    """All views of a dataset in memory: rgb (S, V, H, W, 3) uint8, mask (S, V, H, W) uint8,
    objects: S SceneObjects, counts: S arrays (V, O) of instance pixels per view."""

    rgb: np.ndarray
    mask: np.ndarray
    objects: list[SceneObjects]
    counts: list[np.ndarray]

    @classmethod
    def load(cls, root: str | Path, max_scenes: int | None = None) -> ViewStore:
        store = ShardStore(root)
        rgb, mask, objs, counts = [], [], [], []
        for k in range(len(store)):
            for s in store.scenes(k):
                rgb.append(s.rgb)
                mask.append(s.mask)
                objs.append(s.objects)
                counts.append(instance_pixel_counts(s.mask, len(s.objects.cls)))
                if max_scenes and len(rgb) >= max_scenes:
                    break
            if max_scenes and len(rgb) >= max_scenes:
                break
        return cls(np.stack(rgb), np.stack(mask), objs, counts)

    @classmethod
    def load_many(cls, roots, max_scenes: int | None = None) -> ViewStore:
        """Several datasets (same views and image size) as one store; max_scenes per dataset."""
        parts = [cls.load(r, max_scenes) for r in roots]
        if len({p.rgb.shape[1:] for p in parts}) != 1:
            shapes = {str(r): p.rgb.shape[1:] for r, p in zip(roots, parts, strict=True)}
            raise ValueError(f"datasets differ in views or image size: {shapes}")
        return cls(
            np.concatenate([p.rgb for p in parts]),
            np.concatenate([p.mask for p in parts]),
            [o for p in parts for o in p.objects],
            [c for p in parts for c in p.counts],
        )

    def view_objects(self, s: int, v: int) -> SceneObjects:
        o = self.objects[s]
        return SceneObjects(
            o.cls, o.color, o.center_m, o.size_m, self.counts[s][v] >= MIN_VISIBLE_PX
        )


def view_sample(
    store: ViewStore, s: int, v: int, vocab: Vocabulary, split: str, rng, p_absent: float = 0.15
):
    """(text, target (H, W) float32, present) or None."""
    # objects no trained word names (a shifted world's distractors) are never a target:
    # sample_query skips them
    q = sample_query(
        store.view_objects(s, v),
        vocab,
        split,
        rng,
        p_absent=p_absent,
        p_spatial=0.0,
        p_relation=0.0,
    )
    if q is None:
        return None
    ids = np.asarray(q.positives, dtype=np.int64) + 1
    return q.target_phrase, np.isin(store.mask[s, v], ids).astype(np.float32), q.present


class PretrainTask:
    """Task for loop.train: batches of B views, each with ``phrases_per_image`` sampled phrases
    and their union masks (the image path runs once per view, so extra phrases cost little).
    With the net's aux head, every view's dense class / colour maps are supervised too."""

    def __init__(
        self,
        net,
        store: ViewStore,
        text_encoder,
        vocab: Vocabulary,
        batch_size: int,
        seed: int,
        augment: bool = True,
        presence_weight: float = 0.5,
        crop: int | None = None,
        phrases_per_image: int = 1,
        aux_weight: float = 0.5,
        zoom_max: float = 1.0,
        p_zoom: float = 0.5,
        sensor: bool = False,
        hard_absent: float = 0.0,
        confusion: np.ndarray | None = None,
    ):
        """zoom_max: views are seen up to that many times closer (``augment.zoom``) with
        probability p_zoom; sensor: ``augment.sensor_jitter`` on every batch; hard_absent: the
        probability that a phrase is a lookalike absent one (``lookalikes.lookalike_absent``,
        drawn by ``confusion`` (C, C), required then)."""
        if hard_absent and confusion is None:
            raise ValueError("hard_absent > 0 needs a class confusion matrix")
        if phrases_per_image < 1:
            raise ValueError(f"phrases_per_image must be >= 1, got {phrases_per_image}")
        self.model = net
        self.crop = crop
        self.store, self.text, self.vocab = store, text_encoder, vocab
        self.batch_size, self.seed, self.augment = batch_size, seed, augment
        self.presence_weight = presence_weight
        self.k, self.aux_weight = int(phrases_per_image), float(aux_weight)
        self.zoom_max, self.p_zoom, self.sensor = float(zoom_max), float(p_zoom), bool(sensor)
        self.hard_absent, self.confusion = float(hard_absent), confusion
        # rare classes' objects get as many lookalike negatives as common ones
        self.source_weight = 1.0 / class_frequency(store, vocab) if hard_absent else None

    def _phrases(self, s: int, v: int, rng):
        out = []
        for _ in range(20 * self.k):
            if self.hard_absent and rng.random() < self.hard_absent:
                q = self._lookalike(s, v, rng)
            else:
                q = view_sample(self.store, s, v, self.vocab, "train", rng)
            if q is not None:
                out.append(q)
            if len(out) == self.k:
                return out
        return None

    def _lookalike(self, s: int, v: int, rng):
        text = lookalike_absent(self.store.view_objects(s, v), self.vocab, self.confusion, rng,
                                source_weight=self.source_weight)  # fmt: skip
        if text is None:
            return None
        return text, np.zeros(self.store.mask.shape[2:], np.float32), False

    def batch(self, step: int, rank: int, world_size: int):
        rng = np.random.default_rng([self.seed, step, rank, 1])
        S, V = self.store.rgb.shape[:2]
        imgs, labels, texts, targets, present = [], [], [], [], []
        while len(imgs) < self.batch_size:
            s, v = int(rng.integers(S)), int(rng.integers(V))
            qs = self._phrases(s, v, rng)
            if qs is None:
                continue
            img, lab = self.store.rgb[s, v], self.store.mask[s, v]
            tg = np.stack([q[1] for q in qs])  # (k, H, W)
            if self.augment and rng.random() < 0.5:  # phrases have no spatial words: flip is safe
                img, lab, tg = img[:, ::-1], lab[:, ::-1], tg[:, :, ::-1]
            if self.augment and self.zoom_max > 1.0 and rng.random() < self.p_zoom:
                z = float(np.exp(rng.uniform(0.0, np.log(self.zoom_max))))
                img, lab, tg = zoom(np.ascontiguousarray(img), np.ascontiguousarray(lab),
                                    np.ascontiguousarray(tg), z, rng)  # fmt: skip
            if self.crop:
                img, lab, tg = _crop(img, lab, tg, self.crop, rng)
            imgs.append(np.ascontiguousarray(img))
            labels.append(self._dense_labels(s, np.ascontiguousarray(lab)))
            texts += [q[0] for q in qs]
            targets.append(np.ascontiguousarray(tg))
            present += [q[2] for q in qs]
        x = torch.from_numpy(np.stack(imgs)).permute(0, 3, 1, 2).float().div_(255.0)
        if self.augment:  # brightness / contrast jitter
            g = torch.from_numpy(rng.uniform(0.85, 1.15, (len(imgs), 1, 1, 1))).float()
            b = torch.from_numpy(rng.uniform(-0.05, 0.05, (len(imgs), 1, 1, 1))).float()
            x = (x * g + b).clamp_(0, 1)
            if self.sensor:
                x = sensor_jitter(x, rng)
        return {
            "images": x,
            "text": self.text.encode(texts).pooled,
            "target": torch.from_numpy(np.concatenate(targets)),
            "present": torch.tensor(present, dtype=torch.float32),
            "labels": torch.from_numpy(np.stack(labels)),  # (B, 2, H, W): class, colour
        }

    def _dense_labels(self, s: int, inst: np.ndarray) -> np.ndarray:
        """Instance ids (H, W) (0 background, k + 1 object k) -> (2, H, W) int64 class + 1 and
        colour + 1 (0 background)."""
        o = self.store.objects[s]
        # a class (or colour) outside the vocabulary, a distractor's, is background here
        cls = np.array([0] + [_index(self.vocab.classes, c) for c in o.cls], np.int64)
        col = np.array([0] + [_index(self.vocab.colors, c) for c in o.color], np.int64)
        ids = inst.astype(np.int64)
        ids = np.where(ids < len(cls), ids, 0)  # ids beyond the objects (none expected): background
        return np.stack([cls[ids], col[ids]])

    def loss(self, model, batch):
        out = model(batch["images"], batch["text"], self.k)
        total, parts = pretrain_loss(
            out.mask_logits,
            out.presence_logit,
            batch["target"],
            batch["present"],
            self.presence_weight,
        )
        if out.aux_logits is not None and self.aux_weight > 0:
            aux = aux_loss(out.aux_logits, batch["labels"], self.vocab)
            parts["aux"] = aux.item()
            total = total + self.aux_weight * aux
        return total, parts


def _index(words, w: str) -> int:
    """1 + the index of w in words, 0 when it is not there."""
    return words.index(w) + 1 if w in words else 0


def aux_loss(aux_logits: torch.Tensor, labels: torch.Tensor, vocab: Vocabulary) -> torch.Tensor:
    """aux_logits (B, C + 1 + K + 1, h, w) at stride 2; labels (B, 2, H, W) -> mean of the class
    and colour cross-entropies at image resolution."""
    nc = len(vocab.classes) + 1
    if aux_logits.shape[1] != nc + len(vocab.colors) + 1:
        raise ValueError(
            f"aux head has {aux_logits.shape[1]} channels; the vocabulary needs "
            f"{nc} classes + {len(vocab.colors) + 1} colours"
        )
    up = F.interpolate(aux_logits, size=labels.shape[-2:], mode="bilinear", align_corners=False)
    return 0.5 * (
        F.cross_entropy(up[:, :nc], labels[:, 0]) + F.cross_entropy(up[:, nc:], labels[:, 1])
    )


def _crop(img: np.ndarray, lab: np.ndarray, tgt: np.ndarray, size: int, rng):
    """A size x size window (same pixel scale, fewer pixels: faster steps) of the image (H, W, 3),
    instance labels (H, W) and targets (k, H, W) that contains the first target's centre when it
    has one."""
    H, W = lab.shape
    if size >= min(H, W):
        return img, lab, tgt
    ys, xs = np.nonzero(tgt[0])
    if len(ys):
        cy, cx = int(ys.mean()), int(xs.mean())
        y0 = (
            int(rng.integers(max(0, cy - size + 8), min(H - size, cy - 8) + 1))
            if (max(0, cy - size + 8) <= min(H - size, cy - 8))
            else int(np.clip(cy - size // 2, 0, H - size))
        )
        x0 = (
            int(rng.integers(max(0, cx - size + 8), min(W - size, cx - 8) + 1))
            if (max(0, cx - size + 8) <= min(W - size, cx - 8))
            else int(np.clip(cx - size // 2, 0, W - size))
        )
    else:
        y0, x0 = int(rng.integers(H - size + 1)), int(rng.integers(W - size + 1))
    win = (slice(y0, y0 + size), slice(x0, x0 + size))
    return img[win], lab[win], tgt[:, win[0], win[1]]


def upsample_logits(logits: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
    """(..., h, w) -> (..., H, W) bilinear."""
    lead = logits.shape[:-2]
    x = logits.reshape(-1, 1, *logits.shape[-2:])
    x = F.interpolate(x, size=hw, mode="bilinear", align_corners=False)
    return x.reshape(*lead, *hw)


def pretrain_loss(mask_logits, presence_logit, target, present, presence_weight=0.5):
    """BCE + Dice at image resolution (Dice over present samples) + presence BCE."""
    logits = upsample_logits(mask_logits, target.shape[-2:])
    bce = F.binary_cross_entropy_with_logits(logits, target)
    p = logits.sigmoid().flatten(1)
    t = target.flatten(1)
    dice = 1 - (2 * (p * t).sum(1) + 1) / (p.sum(1) + t.sum(1) + 1)
    keep = present > 0
    dice = dice[keep].mean() if keep.any() else logits.new_zeros(())
    pres = F.binary_cross_entropy_with_logits(presence_logit, present)
    total = bce + dice + presence_weight * pres
    return total, {"bce": bce.item(), "dice": dice.item(), "presence": pres.item()}


@torch.no_grad()
def evaluate_backbone(
    net,
    store: ViewStore,
    text_encoder,
    vocab: Vocabulary,
    split: str,
    n: int = 256,
    seed: int = 12345,
    batch: int = 64,
) -> dict:
    """mIoU of present targets (logit > 0 at image resolution), median IoU, presence accuracy,
    on n fixed (view, phrase) samples of ``store``."""
    rng = np.random.default_rng(seed)
    S, V = store.rgb.shape[:2]
    samples = []
    while len(samples) < n:
        s, v = int(rng.integers(S)), int(rng.integers(V))
        out = view_sample(store, s, v, vocab, split, rng)
        if out is not None:
            samples.append((s, v, *out))
    was = net.training
    net.eval()
    ious, pres_ok = [], []
    for i in range(0, n, batch):
        chunk = samples[i : i + batch]
        x = torch.from_numpy(np.stack([store.rgb[s, v] for s, v, *_ in chunk]))
        x = x.permute(0, 3, 1, 2).float().div_(255.0)
        out = net(x, text_encoder.encode([c[2] for c in chunk]).pooled)
        logits = upsample_logits(out.mask_logits, x.shape[-2:])
        for j, (_, _, _, tgt, present) in enumerate(chunk):
            pres_ok.append(bool(out.presence_logit[j] > 0) == present)
            if present:
                pred = (logits[j] > 0).numpy()
                inter = np.logical_and(pred, tgt > 0).sum()
                union = np.logical_or(pred, tgt > 0).sum()
                ious.append(inter / max(union, 1))
    net.train(was)
    return {
        "miou": float(np.mean(ious)),
        "median_iou": float(np.median(ious)),
        "presence_acc": float(np.mean(pres_ok)),
    }
