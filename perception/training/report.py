"""Markdown tables of eval.py results (mean +- std over query-sampling seeds)."""

from __future__ import annotations

import math

from perception.training.queries import KINDS

MAIN = [
    ("miou", "mIoU"),
    ("oracle_miou", "oracle mIoU"),
    ("oracle_gap", "gap"),
    ("macc", "mAcc"),
    ("grounding", "grounding"),
    ("absent_rejected", "absent rejected"),
    ("false_rejection", "false rejection"),
    ("ambiguous", "ambiguous"),
]
LOC = [
    ("median_cm", "median [cm]"),
    ("p90_cm", "p90 [cm]"),
    ("within_1cm", "<1 cm"),
    ("within_2cm", "<2 cm"),
    ("within_5cm", "<5 cm"),
]


def _fmt(mean: float, std: float, pct: bool = False) -> str:
    if mean is None or (isinstance(mean, float) and math.isnan(mean)):
        return "-"
    if pct:
        return f"{100 * mean:.1f} ± {100 * std:.1f}"
    return f"{mean:.3f} ± {std:.3f}" if abs(mean) < 10 else f"{mean:.1f} ± {std:.1f}"


def write_markdown(res: dict) -> str:
    v = res["variants"]
    lines = [
        f"# Perception evaluation ({res['scenes']} scenes of {res.get('data', 'data/val')}, "
        "4 rig views, "
        f"{res.get('phrasing', 'val')} phrasing, seeds {res['seeds']}; mean ± std over seeds)",
        "",
    ]
    lines += [
        "## Segmentation, grounding, absent handling (calibrated geometry)",
        "",
        "| variant | " + " | ".join(h for _, h in MAIN) + " |",
        "|---|" + "---|" * len(MAIN),
    ]
    for name, geos in v.items():
        g = geos["calibrated"]
        cells = [
            _fmt(
                g["mean"][k],
                g["std"][k],
                pct=k not in ("miou", "oracle_miou", "oracle_gap", "macc"),
            )
            for k, _ in MAIN
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Grounding accuracy by query type [%] (calibrated)",
        "",
        "| variant | " + " | ".join(KINDS) + " |",
        "|---|" + "---|" * len(KINDS),
    ]
    for name, geos in v.items():
        g = geos["calibrated"]
        lines.append(
            f"| {name} | "
            + " | ".join(
                _fmt(g["mean"][f"grounding_{k}"], g["std"][f"grounding_{k}"], True) for k in KINDS
            )
            + " |"
        )
    lines += [
        "",
        "## By vocabulary: queries with a held-out colour/class word against the others",
        "",
        "| variant | share held-out | grounding seen [%] | grounding held-out [%] "
        "| mIoU seen | mIoU held-out |",
        "|---|---|---|---|---|---|",
    ]
    for name, geos in v.items():
        g = geos["calibrated"]
        keys = [
            ("share_held_out_words", True),
            ("grounding_seen_words", True),
            ("grounding_held_out_words", True),
            ("miou_seen_words", False),
            ("miou_held_out_words", False),
        ]
        cells = [_fmt(g["mean"].get(k), g["std"].get(k, 0.0), pct) for k, pct in keys]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "## Localization error of correctly grounded queries",
        "",
        "| variant | geometry | centroid | " + " | ".join(h for _, h in LOC) + " |",
        "|---|---|---|" + "---|" * len(LOC),
    ]
    for name, geos in v.items():
        for gname, g in geos.items():
            for src in ("view", "fused"):
                if f"loc_{src}_median_cm" not in g["mean"]:
                    continue
                cells = [
                    _fmt(
                        g["mean"][f"loc_{src}_{k}"],
                        g["std"][f"loc_{src}_{k}"],
                        pct=k.startswith("within"),
                    )
                    for k, _ in LOC
                ]
                label = {"view": "chosen view", "fused": "fused"}[src]
                lines.append(f"| {name} | {gname} | {label} | " + " | ".join(cells) + " |")
    if res.get("posefree_scenes_tried"):
        lines += [
            "",
            f"Pose-free geometry (PoseFreeProvider, view-0 frame): failed on "
            f"{res['posefree_failures']} of {res['posefree_scenes_tried']} scenes; "
            f"first errors: {res.get('posefree_first_errors')}.",
        ]
    if res.get("query_ms_median") is not None:
        lines += [
            "",
            f"Median Localizer.locate time per query in this evaluation (first variant, "
            f"features cached per scene, shared CPU): {res['query_ms_median']:.1f} ms.",
        ]
    return "\n".join(lines) + "\n"
