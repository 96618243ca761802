"""Training curves of decoder runs side by side (issue 18: convergence and the selection metrics).

    python benchmarks/decoder_curves.py NAME=RUN_DIR [NAME=RUN_DIR ...] --out curves.png

RUN_DIR is a run's ``decoder/`` folder (its ``loss_curve.csv``, written by the training loop).
Panels: the total loss (mean over 250-step windows), and the validation metrics the loop logs
(perception/training/quick_eval.py): confident recall, the top query's IoU with the named
instance it covers, and confident queries per view.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

PANELS = (("val_recall_conf", "confident recall (IoU >= 0.5)"),
          ("val_top_phrase_iou", "top query IoU"),
          ("val_confident_per_view", "confident queries per view"))  # fmt: skip


def read(path: Path) -> list[dict]:
    with open(path / "loss_curve.csv", newline="") as f:
        return list(csv.DictReader(f))


def windowed(rows: list[dict], width: int = 250) -> tuple[np.ndarray, np.ndarray]:
    step = np.array([float(r["step"]) for r in rows])
    loss = np.array([float(r["loss"]) for r in rows])
    edges = np.arange(0, step.max() + width, width)
    mids, means = [], []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sel = (step > a) & (step <= b)
        if sel.any():
            mids.append(b)
            means.append(loss[sel].mean())
    return np.array(mids), np.array(means)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+", metavar="NAME=RUN_DIR")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    runs = []
    for spec in args.runs:
        name, _, d = spec.partition("=")
        if not d or not (Path(d) / "loss_curve.csv").is_file():
            raise SystemExit(f"error: {spec!r}: want NAME=RUN_DIR with a loss_curve.csv")
        runs.append((name, read(Path(d))))
    fig, axes = plt.subplots(1, 1 + len(PANELS), figsize=(4.2 * (1 + len(PANELS)), 3.4))
    for name, rows in runs:
        x, y = windowed(rows)
        axes[0].plot(x, y, label=name)
        val = [r for r in rows if r.get("val_recall_conf")]
        for ax, (key, _) in zip(axes[1:], PANELS, strict=True):
            ax.plot([float(r["step"]) for r in val], [float(r[key]) for r in val], marker=".",
                    label=name)  # fmt: skip
    axes[0].set_title("training loss (250-step means)")
    for ax, (_, title) in zip(axes[1:], PANELS, strict=True):
        ax.set_title(title)
    for ax in axes:
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
