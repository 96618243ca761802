"""report.png of one episode (matplotlib, Agg; no pyplot state).

Row 1: every view, with the predicted mask (cyan fill) and the expected object's true mask
(magenta outline). Row 2: a top-down map of the table as the operator behind the robot sees it
(base frame x up the page, y to the left) with every object's true footprint, the true centre
of the expected object, the predicted centroid, and the TCP at gripper closure; then the command,
its parse and the outcome.
"""

from __future__ import annotations

import json
import textwrap
import threading
from pathlib import Path

import numpy as np


def _views_row(fig, gs, sc, perceived, expect_id):
    views = sc.capture.views
    for k, v in enumerate(views):
        ax = fig.add_subplot(gs[0, k])
        img = v.rgb.astype(float) / 255.0
        if perceived is not None and perceived.masks is not None and perceived.masks[k].any():
            m = perceived.masks[k]
            img[m] = 0.45 * img[m] + 0.55 * np.array([0.0, 0.9, 1.0])
        ax.imshow(img, interpolation="nearest")
        if expect_id is not None:
            gt = (sc.masks[v.name] == expect_id).astype(float)
            if gt.any():
                ax.contour(gt, levels=[0.5], colors="magenta", linewidths=0.8)
        ax.set_title(v.name, fontsize=8)
        ax.set_xticks([])
        ax.set_yticks([])


def _map(ax, rec, data):
    from matplotlib.patches import Polygon, Rectangle

    def uv(p):  # base (x, y) -> page (-y, x)
        return -p[1], p[0]

    ax.add_patch(Rectangle((-0.40, 0.40), 0.80, 0.50, fill=False, ls=":", color="grey", lw=0.8))
    expect = rec.get("expected_object")
    for s in data["states"]:
        lo, hi = s.aabb_min_world, s.aabb_max_world
        corners = [(lo[0], lo[1]), (lo[0], hi[1]), (hi[0], hi[1]), (hi[0], lo[1])]
        col = (
            "magenta"
            if s.name == expect
            else ("tab:orange" if s.name == rec.get("chosen_object") else "black")
        )
        ax.add_patch(Polygon([uv(c) for c in corners], closed=True, fill=False, color=col, lw=1))
        ax.annotate(
            s.name,
            uv(s.center_world),
            fontsize=6,
            ha="center",
            va="bottom",
            xytext=(0, 6),
            textcoords="offset points",
        )
        if s.name == expect:
            ax.plot(*uv(s.center_world), "x", color="magenta", ms=8, label="true centre")
    p = data.get("perceived")
    if p is not None and p.centroid_m is not None:
        ax.plot(*uv(p.centroid_m), "o", mfc="none", color="tab:cyan", ms=9, label="predicted")
        for cand in p.detail.get("candidates", []) if isinstance(p.detail, dict) else []:
            ax.plot(*uv(cand["center_m"]), ".", color="tab:cyan", ms=4)
    cl = data.get("closure")
    if cl is not None:
        ax.plot(*uv(cl["tcp"]), "+", color="tab:green", ms=10, mew=2, label="TCP at closure")
    ax.plot(0, 0, "s", color="grey", ms=6)
    ax.annotate("robot base", (0, 0), fontsize=6, xytext=(4, 4), textcoords="offset points")
    ax.set_xlim(-0.5, 0.5)
    ax.set_ylim(-0.05, 1.0)
    ax.set_aspect("equal")
    ax.set_xlabel("-y (right) [m]", fontsize=7)
    ax.set_ylabel("x (forward) [m]", fontsize=7)
    ax.tick_params(labelsize=6)
    ax.legend(fontsize=6, loc="lower right")
    ax.set_title("top-down (operator's view)", fontsize=8)


def _fmt(v, unit=" m", scale=1.0, prec=4):
    return "-" if v is None else f"{v * scale:.{prec}f}{unit}"


def _text(ax, rec):
    ax.axis("off")
    parse = rec.get("parse", {})
    q = parse.get("query") or {}
    keep = {k: v for k, v in q.items() if v not in (None, 0) and k != "text"}
    t = rec.get("timings_s", {})
    lines = [
        f"command: {rec['command']!r}",
        f"parse: verb={parse.get('verb')!r} phrase={parse.get('phrase')!r}",
        "query: " + json.dumps(keep),
        f"mode: {rec.get('mode')} ({rec.get('weights')}), geometry: {rec.get('geometry')}, "
        f"rig: {rec.get('rig')}",
        "",
        f"SUCCESS: {rec.get('success')}   failure: {rec.get('failure')}",
        f"  {rec.get('failure_message', '')}",
        f"expected: {rec.get('expected_object')}   chosen: {rec.get('chosen_object')}   "
        f"lifted: {rec.get('lifted_object')}",
        f"localization error: {_fmt(rec.get('localization_error_m'), ' mm', 1e3, 1)}   "
        f"grasp error: {_fmt(rec.get('grasp_error_m'), ' mm', 1e3, 1)} "
        f"(horizontal {_fmt(rec.get('grasp_error_h_m'), ' mm', 1e3, 1)})",
        "timings: "
        + ", ".join(
            f"{k} {t[k]:.2f} s"
            for k in ("capture", "perception", "planning", "execution", "total")
            if k in t
        ),
    ]
    wrapped = [w for line in lines for w in (textwrap.wrap(line, 80) or [""])]
    ax.text(0.0, 1.0, "\n".join(wrapped), va="top", ha="left", fontsize=7, family="monospace")


def preload() -> threading.Thread:
    """Import matplotlib and load its fonts in a background thread, so that a fresh process
    that will write a report overlaps that cost with the episode (whose rendering, physics
    and torch work run outside the GIL). Returns the started thread."""

    def work() -> None:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(1, 1), dpi=20)
        FigureCanvasAgg(fig)
        fig.text(0.5, 0.5, "x", fontsize=8)
        fig.canvas.draw()  # the font cache and the text engine

    t = threading.Thread(target=work, name="report-preload", daemon=True)
    t.start()
    return t


def write_report(path: str | Path, rec: dict, data: dict) -> Path:
    """Write the figure to ``path`` (PNG) and return it."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    sc = data["capture"]
    n = len(sc.capture.views)
    cols = max(n, 3)
    fig = Figure(figsize=(2.2 * cols, 6.2), dpi=110)
    FigureCanvasAgg(fig)
    gs = fig.add_gridspec(2, cols, height_ratios=[1.0, 1.6])
    expect = rec.get("expected_object")
    expect_id = next((i for i, nm in sc.id_to_name.items() if nm == expect), None)
    _views_row(fig, gs, sc, data.get("perceived"), expect_id)
    _map(fig.add_subplot(gs[1, : max(1, cols // 3 + (1 if cols > 3 else 0))]), rec, data)
    _text(fig.add_subplot(gs[1, max(1, cols // 3 + (1 if cols > 3 else 0)) :]), rec)
    fig.suptitle("cyan: predicted mask / centroid   magenta: expected object (truth)", fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path)
    return path
