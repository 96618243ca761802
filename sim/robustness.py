"""The robustness table: every shift axis, the same perception modes, one table.

Like a corruption benchmark: for each axis (``none``, every axis of sim/shift.py, ``all``) it
generates ``n`` held-out episodes of that shifted world (hand-written commands, seeds from
``seed``), runs every perception mode on them (``sim.bench.run_bench``) and reads success,
grounding, median and p90 localization error and median grasp error from each summary. Each
axis keeps its bench folder (episodes.yaml, episodes.jsonl, summary.json) under OUT/<axis>, so
a killed run resumes axis by axis. Writes OUT/robustness.json, OUT/robustness.md and
OUT/robustness.png.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import NamedTuple

from sim.bench import bench_specs, run_bench
from sim.episodes.commands import TYPES
from sim.shift import AXES, parse_axes

ROWS = ("none", *AXES, "all")
MODES = ("trianguLang", "gt_masks", "oracle")
METRICS = (
    ("success_rate", "success", "pct"),
    ("grounding_accuracy", "grounding", "pct"),
    ("median_localization_error_m", "loc. median [mm]", "mm"),
    ("p90_localization_error_m", "loc. p90 [mm]", "mm"),
    ("median_grasp_error_m", "grasp median [mm]", "mm"),
)


class Cell(NamedTuple):
    episodes: int
    success_rate: float | None
    grounding_accuracy: float | None
    median_localization_error_m: float | None
    p90_localization_error_m: float | None
    median_grasp_error_m: float | None
    failures: dict


def cell(stats: dict) -> Cell:
    return Cell(**{k: stats.get(k) for k in Cell._fields})


def run_robustness(n: int, seed: int, out: Path, modes=MODES, rows=ROWS, geometry="calibrated",
                   workers: int = 1, resume: bool = False, hold_s: float = 1.0,
                   checkpoints=None, progress: bool = True) -> dict:  # fmt: skip
    """Bench every row (shift axis) and return the table document {row: {mode: Cell}}."""
    table: dict = {}
    for row in rows:
        axes = parse_axes([row])
        d = out / row
        d.mkdir(parents=True, exist_ok=True)
        specs, _ = bench_specs(None, d, resume, n, seed, TYPES, axes)
        print(f"robustness: {row}: {len(specs)} episodes")
        res = run_bench(specs, list(modes), [geometry], "fixed", hold_s, False, checkpoints,
                        workers, 1, resume, d, f"random n={n} seed={seed} shift={row}",
                        progress=progress, shift=row)  # fmt: skip
        by_mode = res.doc["by_mode"]
        table[row] = {m: cell(by_mode[f"{m}/{geometry}"])._asdict() for m in modes}
    doc = {"n": n, "seed": seed, "geometry": geometry, "modes": list(modes), "table": table}
    out.mkdir(parents=True, exist_ok=True)
    (out / "robustness.json").write_text(json.dumps(doc, indent=1))
    (out / "robustness.md").write_text(markdown(doc))
    write_plot(out / "robustness.png", doc)
    return doc


def _fmt(v, kind: str) -> str:
    if v is None:
        return "-"
    return f"{100 * v:.1f}%" if kind == "pct" else f"{1e3 * v:.1f}"


def markdown(doc: dict) -> str:
    """One table: a row per shift axis, for each mode its success, grounding and errors."""
    modes = doc["modes"]
    head = ["shift"] + [f"{m} {label}" for m in modes for _, label, _ in METRICS[:2]]
    head += [f"{m} {label}" for m in modes if m != "oracle" for _, label, _ in METRICS[2:]]
    head += ["oracle grasp median [mm]"] if "oracle" in modes else []
    lines = [
        f"Robustness: n = {doc['n']} episodes per shift (seed {doc['seed']}, "
        f"{doc['geometry']} geometry)",
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for row, cells in doc["table"].items():
        vals = [row]
        vals += [_fmt(cells[m][k], kind) for m in modes for k, _, kind in METRICS[:2]]
        vals += [_fmt(cells[m][k], kind) for m in modes if m != "oracle"
                 for k, _, kind in METRICS[2:]]  # fmt: skip
        if "oracle" in modes:
            vals.append(_fmt(cells["oracle"]["median_grasp_error_m"], "mm"))
        lines.append("| " + " | ".join(vals) + " |")
    return "\n".join(lines) + "\n"


def write_plot(path: Path, doc: dict) -> Path:
    """Success per shift axis, a bar per mode."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    rows = list(doc["table"])
    modes = doc["modes"]
    x = np.arange(len(rows))
    w = 0.8 / len(modes)
    fig, ax = plt.subplots(figsize=(1.1 * len(rows) + 2, 3.6))
    for k, m in enumerate(modes):
        v = [100 * (doc["table"][r][m]["success_rate"] or 0.0) for r in rows]
        ax.bar(x + (k - (len(modes) - 1) / 2) * w, v, w, label=m)
    ax.set_xticks(x, rows, rotation=20)
    ax.set_ylabel("success [%]")
    ax.set_ylim(0, 105)
    ax.set_title(f"Success by shift axis (n = {doc['n']} each)")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
