"""``triangulang bench-locate``: per-stage latency of whole localization queries
(library: sim/bench_locate.py)."""

from __future__ import annotations

import argparse
import json


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default=None, help="scene YAML (default: packaged tabletop)")
    p.add_argument("--geometry", nargs="+", default=["calibrated", "posefree"])
    p.add_argument("--runs", type=int, default=5, help="fresh captures per provider")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", default=None, help="also write the numbers here")


def run(args: argparse.Namespace) -> int:
    from sim.bench_locate import STAGES, measure_locate

    report = measure_locate(args.scene, args.geometry, args.runs, args.threads)
    w, h = report["size"]
    print(f"{report['views']} views {w}x{h}, {report['threads']} threads, "
          f"load average {report['load_avg']:.2f}")  # fmt: skip
    for geo, prov in report["providers"].items():
        failures = prov["failures"]
        print(f"\n{geo}: median over {prov['captures']} captures [ms], {len(failures)} failed")
        for f in failures[:3]:
            print(f"  failure: {f}")
        print(f"  {'stage':<14}{'first query':>12}{'second query':>14}")
        for s in STAGES:
            f, g = prov[s]["first_ms"], prov[s]["second_ms"]
            fs = "-" if f is None else f"{f:.1f}"
            gs = "-" if g is None else f"{g:.1f}"
            print(f"  {s:<14}{fs:>12}{gs:>14}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)
    return 0
