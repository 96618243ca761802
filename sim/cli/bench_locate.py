"""``triangulang bench-locate``: per-stage latency of whole localization queries
(library: sim/bench_locate.py)."""

from __future__ import annotations

import argparse
import json


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        msg = f"size must be WIDTHxHEIGHT, e.g. 640x480: {text!r}"
        raise argparse.ArgumentTypeError(msg) from None
    if not (8 <= w <= 4096 and 8 <= h <= 4096):
        raise argparse.ArgumentTypeError(f"size must be 8..4096 px each way: {text!r}")
    return w, h


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scene", default=None, help="scene YAML (default: packaged tabletop)")
    p.add_argument("--geometry", nargs="+", default=["calibrated", "posefree"])
    p.add_argument("--runs", type=int, default=5, help="fresh captures per provider")
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--size", type=_size, default=None,
                   help="render the views at WIDTHxHEIGHT (e.g. 640x480); the pipeline fits "
                        "them to the backbone's trained size (timed as 'fit')")  # fmt: skip
    p.add_argument("--json", default=None, help="also write the numbers here")


def run(args: argparse.Namespace) -> int:
    from sim.bench_locate import STAGES, measure_locate

    if args.runs < 1:
        raise SystemExit("error: --runs must be >= 1")
    report = measure_locate(args.scene, args.geometry, args.runs, args.threads, args.size)
    w, h = report["size"]
    fitted = report.get("fitted")
    fit = "" if fitted is None or fitted == [w, h] else f" (fitted to {fitted[0]}x{fitted[1]})"
    print(f"{report['views']} views {w}x{h}{fit}, {report['threads']} threads, "
          f"load average {report['load_avg']:.2f}")  # fmt: skip
    for kind, q in report["queries"].items():
        print(f"  {kind:<12} {q!r}")
    kinds = list(report["queries"])
    for geo, prov in report["providers"].items():
        failures = prov["failures"]
        print(f"\n{geo}: median over {prov['captures']} captures [ms], {len(failures)} failed")
        for f in failures[:3]:
            print(f"  failure: {f}")
        print(f"  {'stage':<14}" + "".join(f"{k:>13}" for k in kinds))
        for s in STAGES:
            vals = [prov[k][s] for k in kinds]
            if all(v is None for v in vals):
                continue
            print(f"  {s:<14}" + "".join(f"{'-' if v is None else f'{v:.1f}':>13}" for v in vals))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=1)
    return 0
