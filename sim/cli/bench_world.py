"""``triangulang bench-world``: shifted-world render rate with the sensor model, physics with
dense clutter, settling stability (library: sim/bench_world.py)."""

from __future__ import annotations

import json
import os
from pathlib import Path


def add_arguments(parser) -> None:
    parser.add_argument("--n", type=int, default=20, help="shifted scenes to measure")
    parser.add_argument("--seed", type=int, default=2_000_000, help="first scene seed")
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")


def run(args) -> int:
    from sim.bench_world import densest_physics, render_rates, stability

    if args.n < 1:
        raise SystemExit("--n must be >= 1")
    res: dict = {"load_avg_1min": os.getloadavg()[0], "cpus": os.cpu_count(), "n": args.n}
    r = render_rates(min(args.n, 5), args.seed)
    res.update(r)
    print(f"render 640x480 RGB+depth+mask: {r['views_per_s_640x480']:.1f} views/s wall, "
          f"{r['views_per_cpu_s_640x480']:.1f} per CPU s; with the D435 sensor model: "
          f"{r['views_per_s_640x480_sensor']:.1f} views/s wall, "
          f"{r['views_per_cpu_s_640x480_sensor']:.1f} per CPU s")  # fmt: skip
    p = densest_physics(args.n, args.seed)
    res.update(p)
    print(f"physics with {p['objects']} objects + robot: {p['physics_rtf']:.1f}x real time wall, "
          f"{p['physics_rtf_cpu']:.1f}x per CPU s")  # fmt: skip
    st = stability(args.n, args.seed)
    res["stability"] = st._asdict()
    print(f"stability: {st.scenes} cluttered scenes, {st.objects} objects ({st.stacked} stacked):"
          f" largest drift in the second after settling {1e3 * st.max_drift_m:.3f} mm "
          f"(scene seed, object: {st.worst}); MuJoCo warnings: "
          f"{st.warnings or 'none'}")  # fmt: skip
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
        print(f"wrote {args.json}")
    return 0
