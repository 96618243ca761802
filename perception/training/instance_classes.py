"""Training the instance classifier (perception/backbones/instance_classes.py) on datagen folders.

    python -m perception.training.instance_classes --out runs/instance_classes \\
        --train data/train data/shift data/shift_shapes data/wrist data/shift_shapes_wrist \\
        --val data/val data/val_shift_shapes data/val_shift_wrist [--steps 6000]

Every object view with at least MIN_PX ground-truth pixels is one sample; its mask is jittered
as the Localizer's masks differ from the truth (grown or shrunk by a pixel or two, cut by a
half-plane as an occluder or a split would), so the classifier learns what it will be shown.
Objects outside the trained classes (the clutter axis's distractors) are OTHER. The run writes
``classifier.pt`` (resumable: ``state.pt`` every ``--save-every`` steps), ``metrics.json``
(per-view accuracy by folder and class on the validation folders) and ``loss.csv``.
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from perception.backbones.instance_classes import (
    OTHER,
    InstanceClassNet,
    instance_crop,
    save_instance_classifier,
)
from perception.training.data import ShardStore
from perception.training.vocab import load_vocabulary

MIN_PX = 12
_KERNEL = np.ones((3, 3), np.uint8)


def jitter_mask(mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A ground-truth mask (H, W) bool as a predicted one may look (never empty)."""
    m = mask.astype(np.uint8)
    r = rng.random()
    if r < 0.25:
        m = cv2.dilate(m, _KERNEL, iterations=int(rng.integers(1, 3)))
    elif r < 0.45:
        e = cv2.erode(m, _KERNEL, iterations=1)
        m = e if e.sum() >= MIN_PX // 2 else m
    if rng.random() < 0.2:  # a half-plane cut through the mask's centre region
        rows, cols = np.nonzero(m)
        a = rng.uniform(0, 2 * math.pi)
        c = np.array([rows.mean(), cols.mean()]) + rng.normal(0, 0.25, 2) * max(np.ptp(rows), 1)
        rr, cc = np.mgrid[: m.shape[0], : m.shape[1]]
        keep = (rr - c[0]) * math.cos(a) + (cc - c[1]) * math.sin(a) > 0
        cut = m & keep
        m = cut if cut.sum() >= MIN_PX // 2 else m
    return m.astype(bool)


def folder_samples(
    root,
    classes: tuple[str, ...],
    rng,
    max_samples: int | None = None,
    jitter: bool = True,
    colours: tuple[str, ...] = (),
) -> dict[str, np.ndarray]:
    """Every object view of a datagen folder as a crop -> {"x" (n, C, S, S) float16, "side_m"
    (n,), "y" (n,) class index (OTHER last), "colour" (n,) index in colours (-1: none of
    them), "scene" (n,) scene seed}."""
    index = {c: i for i, c in enumerate(classes)}
    cindex = {c: i for i, c in enumerate(colours)}
    xs, sides, ys, cols, seeds = [], [], [], [], []
    store = ShardStore(root)
    for k in range(len(store)):
        for sc in store.scenes(k):
            for v in range(sc.n_views):
                fx = float(sc.K[v][0, 0])
                for j, cls in enumerate(sc.objects.cls, start=1):
                    m = sc.mask[v] == j
                    if m.sum() < MIN_PX:
                        continue
                    if jitter:
                        m = jitter_mask(m, rng)
                    crop = instance_crop(sc.rgb[v], sc.depth_m[v], m, fx)
                    xs.append(crop.image.astype(np.float16))
                    sides.append(crop.side_m)
                    ys.append(index.get(cls, len(classes) - 1))
                    cols.append(cindex.get(sc.objects.color[j - 1], -1))
                    seeds.append(sc.seed)
    n = len(ys)
    pick = np.arange(n) if max_samples is None or n <= max_samples else np.sort(
        rng.choice(n, max_samples, replace=False))  # fmt: skip
    return {
        "x": np.stack(xs)[pick], "side_m": np.array(sides, np.float32)[pick],
        "y": np.array(ys, np.int64)[pick], "colour": np.array(cols, np.int64)[pick],
        "scene": np.array(seeds, np.int64)[pick],
    }  # fmt: skip


def accuracy_table(net, data: dict, classes, colours=()) -> dict:
    """Per-view accuracy of net on samples, overall and by true class (and of the colour head
    on the samples with a named colour)."""
    cls, col = predict(net, data["x"], data["side_m"], len(classes))
    y = data["y"]
    by = {classes[c]: float((cls[y == c] == c).mean()) for c in np.unique(y)}
    out = {"n": int(y.size), "accuracy": float((cls == y).mean()), "by_class": by}
    named = data["colour"] >= 0
    if colours and named.any():
        out["colour_accuracy"] = float((col[named] == data["colour"][named]).mean())
    return out


def predict(net, x, side_m, n_classes: int, batch: int = 1024):
    """-> (n,) predicted class and (n,) predicted colour (-1 without the colour head)."""
    net.eval()
    cls, col = [], []
    with torch.inference_mode():
        for i in range(0, len(x), batch):
            xb = torch.from_numpy(x[i : i + batch].astype(np.float32))
            logits = net(xb, torch.from_numpy(side_m[i : i + batch]))
            cls.append(logits[:, :n_classes].argmax(1).numpy())
            col.append(logits[:, n_classes:].argmax(1).numpy() if net.n_colours else
                       np.full(len(xb), -1))  # fmt: skip
    net.train()
    if not cls:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    return np.concatenate(cls), np.concatenate(col)


def _augment(xb: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
    """Random horizontal flips and a brightness / contrast change of the RGB channels."""
    flip = torch.rand(xb.shape[0], generator=gen) < 0.5
    xb = torch.where(flip[:, None, None, None], xb.flip(-1), xb)
    gain = 1 + 0.2 * (torch.rand(xb.shape[0], 1, 1, 1, generator=gen) - 0.5)
    bias = 0.1 * (torch.rand(xb.shape[0], 1, 1, 1, generator=gen) - 0.5)
    rgb = (xb[:, :3] + 0.5) * gain + bias - 0.5
    return torch.cat([rgb, xb[:, 3:]], dim=1)


def train(args) -> dict:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    vocab = load_vocabulary()
    classes = tuple(vocab.with_novel().classes) + (OTHER,)
    colours = tuple(vocab.colors)
    rng = np.random.default_rng(args.seed)
    torch.manual_seed(args.seed)
    t0 = time.perf_counter()
    parts = [folder_samples(r, classes, rng, args.max_per_folder, colours=colours)
             for r in args.train]  # fmt: skip
    data = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    vals = {Path(r).name: folder_samples(r, classes, np.random.default_rng(1), args.max_val,
                                         colours=colours)
            for r in args.val}  # fmt: skip
    t_data = time.perf_counter() - t0
    print(f"{len(data['y'])} training crops, {t_data:.0f} s", flush=True)
    counts = np.bincount(data["y"], minlength=len(classes)).astype(np.float64)
    weight = torch.tensor((counts.sum() / np.maximum(counts, 1) / len(classes)) ** 0.5,
                          dtype=torch.float32)  # fmt: skip
    net = InstanceClassNet(len(classes), args.width, len(colours))
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4)
    step, state = 0, out / "state.pt"
    if state.exists():
        ck = torch.load(state, map_location="cpu", weights_only=False)
        net.load_state_dict(ck["net"])
        opt.load_state_dict(ck["opt"])
        step = int(ck["step"])
        print(f"resumed at step {step}", flush=True)
    gen = torch.Generator().manual_seed(args.seed + step)
    x_all, s_all, y_all, c_all = data["x"], data["side_m"], data["y"], data["colour"]
    log = open(out / "loss.csv", "a", newline="")
    writer = csv.writer(log)
    t_train = time.perf_counter()
    while step < args.steps:
        lr = args.lr * 0.5 * (1 + math.cos(math.pi * step / args.steps))
        for g in opt.param_groups:
            g["lr"] = lr
        idx = torch.randint(0, len(y_all), (args.batch,), generator=gen).numpy()
        xb = _augment(torch.from_numpy(x_all[idx].astype(np.float32)), gen)
        logits = net(xb, torch.from_numpy(s_all[idx]))
        nc = len(classes)
        loss = F.cross_entropy(logits[:, :nc], torch.from_numpy(y_all[idx]), weight=weight,
                               label_smoothing=0.05)  # fmt: skip
        loss = loss + F.cross_entropy(logits[:, nc:], torch.from_numpy(c_all[idx]),
                                      ignore_index=-1, label_smoothing=0.05)  # fmt: skip
        opt.zero_grad()
        loss.backward()
        opt.step()
        step += 1
        if step % 50 == 0:
            writer.writerow([step, f"{loss.item():.4f}", f"{lr:.2e}"])
            log.flush()
        if step % args.save_every == 0 or step == args.steps:
            torch.save({"net": net.state_dict(), "opt": opt.state_dict(), "step": step}, state)
            acc = {k: (round(a["accuracy"], 4), round(a.get("colour_accuracy", -1), 4))
                   for k, v in vals.items()
                   for a in [accuracy_table(net, v, classes, colours)]}  # fmt: skip
            print(f"step {step} loss {loss.item():.3f} val {acc} "
                  f"{time.perf_counter() - t_train:.0f} s", flush=True)  # fmt: skip
    log.close()
    metrics = {
        "classes": list(classes), "steps": step, "train_crops": int(len(y_all)),
        "train_folders": [str(r) for r in args.train], "data_s": round(t_data, 1),
        "train_s_this_run": round(time.perf_counter() - t_train, 1),
        "colours": list(colours),
        "val": {k: accuracy_table(net, v, classes, colours) for k, v in vals.items()},
    }  # fmt: skip
    save_instance_classifier(out / "classifier.pt", net, classes, colours, {"steps": step})
    (out / "metrics.json").write_text(json.dumps(metrics, indent=1))
    return metrics


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", required=True)
    p.add_argument("--train", nargs="+", required=True)
    p.add_argument("--val", nargs="*", default=[])
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--width", type=int, default=32)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-per-folder", type=int, default=80000)
    p.add_argument("--max-val", type=int, default=20000)
    p.add_argument("--save-every", type=int, default=1000)
    args = p.parse_args(argv)
    for r in [*args.train, *args.val]:
        if not any(Path(r).glob("shard_*.npz")):
            p.error(f"{r}: not a datagen folder (no shard_*.npz)")
    torch.set_num_threads(2)
    m = train(args)
    print(json.dumps({k: v["accuracy"] for k, v in m["val"].items()}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
