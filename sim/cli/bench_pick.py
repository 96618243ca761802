"""``triangulang bench-pick``: ground-truth picks on seeded random scenes
(library: sim/bench_pick.py).
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from sim.bench_pick import pick_worker, summarize
from sim.jsonio import json_default


def add_arguments(parser) -> None:
    parser.add_argument("--n", type=int, default=200, help="number of episodes (scenes)")
    parser.add_argument("--seed", type=int, default=0, help="scene seed of episode 0")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument("--out", type=Path, default=None, help="write episodes.jsonl + summary")
    parser.add_argument("--scene", default=None, help="scene file (default: random tabletop)")
    parser.add_argument(
        "--noise-mm",
        type=float,
        default=0.0,
        help="Gaussian sigma [mm] added to the target's x and y (a perception error stand-in)",
    )
    parser.add_argument(
        "--no-obstacles",
        action="store_true",
        help="do not tell pick where the other objects are (their GT plan-view outlines)",
    )
    parser.add_argument(
        "--input",
        choices=("extent", "centroid"),
        default="extent",
        help="what pick gets besides the centre (see module doc)",
    )


def run(args) -> int:
    if args.n < 1 or args.workers < 1:
        raise SystemExit("--n and --workers must be >= 1")
    noise = args.noise_mm * 1e-3
    jobs = [
        (args.seed + i, args.scene, args.input, not args.no_obstacles, noise) for i in range(args.n)
    ]
    t0 = time.perf_counter()
    records: list[dict] = []
    if args.workers == 1:
        records = [pick_worker(j) for j in jobs]
    else:
        import multiprocessing as mp

        os.environ.setdefault("OMP_NUM_THREADS", "1")
        with mp.get_context("spawn").Pool(args.workers) as pool:
            for k, rec in enumerate(pool.imap(pick_worker, jobs, chunksize=1)):
                records.append(rec)
                if (k + 1) % 25 == 0:
                    print(f"  {k + 1}/{args.n} episodes", flush=True)
    summary = summarize(records, time.perf_counter() - t0)
    _print(summary, args)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        with open(args.out / "episodes.jsonl", "w") as f:
            for r in records:
                f.write(json.dumps(r, default=json_default) + "\n")
        (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
        print(f"wrote {args.out / 'episodes.jsonl'} and {args.out / 'summary.json'}")
    return 0


def _print(s: dict, args) -> None:
    print(
        f"bench-pick: {s['n']} episodes, seeds {args.seed}..{args.seed + s['n'] - 1}, "
        f"input={args.input}, noise={args.noise_mm} mm, obstacles={not args.no_obstacles}, "
        f"workers={args.workers}"
    )
    print(
        f"success: {s['success']}/{s['n']} = {100 * s['success_rate']:.1f}%  "
        f"(GT: lifted >= 5 cm and held 1 s)"
    )
    for key, label in (
        ("err_h_body", "body grasps"),
        ("err_h_rim", "rim grasps"),
        ("err_h_all", "all"),
    ):
        e = s[key]
        if e["n"]:
            print(
                f"horizontal TCP error at grasp, {label} (n={e['n']}): median "
                f"{e['median_mm']:.2f} mm, p90 {e['p90_mm']:.2f} mm, max {e['max_mm']:.2f} mm"
            )
    print(
        f"table contacts: {s['table_contacts']}; episodes where another object moved > 5 mm: "
        f"{s['neighbours_disturbed']}"
    )
    print(
        "per class: "
        + ", ".join(f"{c} {v['success']}/{v['n']}" for c, v in sorted(s["per_class"].items()))
    )
    if s["failures"]:
        print("failures: " + ", ".join(f"{k} x{v}" for k, v in sorted(s["failures"].items())))
    print(
        f"episode wall time median {s['episode_wall_s_median']:.2f} s (world build, pick, 1 s "
        f"hold); total {s['total_wall_s']:.1f} s"
    )
    print(
        f"speed: mj_step alone {s['physics_rtf_median']:.1f}x real time (median); pick commands "
        f"incl. planning {s['sim_over_command_wall']:.1f}x; episodes {s['sim_over_wall']:.1f}x"
    )
    if not math.isfinite(s["success_rate"]):
        print("no episodes")
