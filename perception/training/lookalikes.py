"""Hard negatives for the backbone: absent phrases that name what a visible object looks like.

Why: the uniform absent phrases of ``queries.absent_query`` seldom ask for a glass in a view
with a mug (by its rates, about one phrase in 300), so the text-conditioned masks learn
"glass" as "mug-like", and the Localizer's class competition then gives a mug to the glass or
a glass to the mug: on shifted validation views (``data/val_shift_shapes``) the shipped
context backbone's most probable class word over an object's pixels was its own class for
47% of the objects (mug 61%, glass 14%, ball 45%, apple 35%;
``benchmarks/class_competition_check.py``). A lookalike phrase names a class absent from the
scene, drawn by how strongly the starting backbone already answers it on the view's objects
(its confusion on training scenes, ``class_confusion``); its target is empty.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator

import numpy as np
import torch
from torch.nn import functional as F

from perception.training.data import MIN_VISIBLE_PX
from perception.training.queries import SceneObjects, _color_allowed, _phrase
from perception.training.vocab import Vocabulary

MIN_PIXELS = 30  # an object's pixels in a view to count it (smaller ones are mostly border)


@torch.no_grad()
def object_class_scores(
    net, store, text_encoder, vocab: Vocabulary, scenes: Iterable[int]
) -> Iterator[tuple[int, np.ndarray]]:
    """For every object of a vocabulary class seen with >= MIN_PIXELS pixels in a view of the
    given scenes of ``store`` (a ``pretrain.ViewStore``): (its class index, (C,) the mean
    probability that the mask of each class word (the class name) puts on its pixels)."""
    classes = list(vocab.classes)
    pooled = text_encoder.encode(classes).pooled
    was = net.training
    net.eval()
    try:
        for s in scenes:
            x = torch.from_numpy(store.rgb[s]).permute(0, 3, 1, 2).float().div_(255.0)
            feats = net.encode(x)
            logits = torch.stack([net.mask_logits(feats, pooled[k : k + 1])
                                  for k in range(len(classes))], 1)  # fmt: skip
            probs = torch.sigmoid(F.interpolate(logits, size=x.shape[-2:], mode="bilinear",
                                                align_corners=False)).numpy()  # fmt: skip
            objs = store.objects[s]
            for v in range(x.shape[0]):
                for i, c in enumerate(objs.cls):
                    pix = store.mask[s, v] == i + 1
                    if c in classes and pix.sum() >= MIN_PIXELS:
                        yield classes.index(c), probs[v][:, pix].mean(1)
    finally:
        net.train(was)


def class_confusion(net, store, text_encoder, vocab: Vocabulary, n_scenes: int = 150,
                    seed: int = 0) -> np.ndarray:  # fmt: skip
    """(C, C) float: entry [c, a] = the mean over objects of class c (``object_class_scores``
    of n_scenes scenes of ``store`` drawn with ``seed``) of the probability that class word a's
    mask puts on them; the diagonal 0; C = len(vocab.classes)."""
    S = store.rgb.shape[0]
    scenes = np.random.default_rng(seed).choice(S, size=min(n_scenes, S), replace=False)
    C = len(vocab.classes)
    total, count = np.zeros((C, C)), np.zeros(C)
    for ci, score in object_class_scores(net, store, text_encoder, vocab, scenes):
        total[ci] += score
        count[ci] += 1
    conf = total / np.maximum(count, 1)[:, None]
    np.fill_diagonal(conf, 0.0)
    return conf


def class_frequency(store, vocab: Vocabulary) -> np.ndarray:
    """(C,) float: how many (object, view) pairs of each class ``store`` shows (>=
    ``MIN_VISIBLE_PX`` pixels), at least 1 each."""
    classes = list(vocab.classes)
    freq = np.ones(len(classes))
    for objs, counts in zip(store.objects, store.counts, strict=True):
        for i, c in enumerate(objs.cls):
            if c in classes:
                freq[classes.index(c)] += int((counts[:, i] >= MIN_VISIBLE_PX).sum())
    return freq


def lookalike_absent(
    objs: SceneObjects, vocab: Vocabulary, confusion: np.ndarray, rng, split: str = "train",
    p_color: float = 0.5, source_weight: np.ndarray | None = None,
) -> str | None:  # fmt: skip
    """An absent phrase for one view: a class no object of the scene has, drawn with weights
    ``confusion[c]`` of a visible object's class c (uniform where they are all ~0), with that
    object's colour word in front with p_color; None when the view shows no vocabulary object
    or every class is in the scene. objs: the view's objects (``visible`` per view). The
    visible object is drawn with weights ``source_weight[c]`` (C,), uniformly without: the
    inverse of ``class_frequency`` gives a rare class (a novel one, seen in two of the five
    training folders) as many negatives as a common one."""
    classes = list(vocab.classes)
    seen = [i for i in range(len(objs.cls)) if objs.visible[i] and objs.cls[i] in classes]
    free = np.array([c not in set(objs.cls) for c in classes])
    if not seen or not free.any():
        return None
    if source_weight is None:
        i = seen[int(rng.integers(len(seen)))]
    else:
        p = np.array([source_weight[classes.index(objs.cls[j])] for j in seen], float)
        i = seen[int(rng.choice(len(seen), p=p / p.sum()))]
    w = confusion[classes.index(objs.cls[i])] * free
    w = w / w.sum() if w.sum() > 1e-6 else free / free.sum()
    absent = classes[int(rng.choice(len(classes), p=w))]
    color = objs.color[i]
    use_color = (
        rng.random() < p_color and color in vocab.colors and _color_allowed(absent, color, split)
    )
    return _phrase(vocab, absent, color if use_color else None, split, rng)
