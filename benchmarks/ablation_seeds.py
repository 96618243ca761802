"""Training-seed noise of the decoder ablations. Groups the variants of eval-perception
``metrics.json`` files (of one protocol; a variant in several files counts once) by name, with
``NAME_sK`` the same ablation trained with seed K (plain ``NAME`` is the default seed), and
prints mean ± std over training seeds of the per-variant means (each already a mean over query
seeds) for the main metrics.

    .venv/bin/python benchmarks/ablation_seeds.py runs/evals/abl_train/metrics.json [MORE.json]
"""

from __future__ import annotations

import json
import re
import sys

import numpy as np

KEYS = ("miou", "grounding", "grounding_qualifier", "grounding_relation", "false_rejection")


def main(paths: list[str]) -> None:
    variants: dict = {}
    for path in paths:
        for name, geos in json.load(open(path))["variants"].items():
            variants.setdefault(name, geos)
    groups: dict[str, list[dict]] = {}
    for name, geos in variants.items():
        groups.setdefault(re.sub(r"_s\d+$", "", name), []).append(geos["calibrated"]["mean"])
    print("| variant | seeds | " + " | ".join(KEYS) + " |")
    print("|---|---|" + "---|" * len(KEYS))
    for name, runs in groups.items():
        cells = []
        for k in KEYS:
            v = np.array([r[k] for r in runs], float)
            scale = 1.0 if k == "miou" else 100.0
            cells.append(f"{scale * v.mean():.3g} ± {scale * v.std():.2g}")
        print(f"| {name} | {len(runs)} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
