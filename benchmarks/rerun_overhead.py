"""What a Rerun recording costs an episode: wall time with and without ``--rerun``, side by side.

Runs the default (demo) episode with the shipped perception at 128 px, alternating a plain run
and a recorded one in the same warm process (``--repeats`` pairs), and prints the median
episode wall time of each, their ratio, and the recording's size.

    .venv/bin/python benchmarks/rerun_overhead.py [--repeats 7] [--perception trianguLang]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from sim.episodes.perception_modes import ModeSpec, build_mode  # noqa: E402
from sim.episodes.run import EpisodeConfig, run_episode  # noqa: E402
from sim.episodes.spec import default_episode  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--perception", default="trianguLang")
    args = ap.parse_args()
    mode = build_mode(ModeSpec(args.perception, "calibrated", None))
    spec = default_episode()
    run_episode(spec, mode, EpisodeConfig(report=False))  # warm-up: models, GL, caches
    plain, recorded, sizes = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.repeats):
            t0 = time.perf_counter()
            a = run_episode(spec, mode, EpisodeConfig(report=False))
            plain.append(time.perf_counter() - t0)
            path = Path(tmp) / f"demo{k}.rrd"
            t0 = time.perf_counter()
            b = run_episode(spec, mode, EpisodeConfig(report=False, rerun=str(path)))
            recorded.append(time.perf_counter() - t0)
            sizes.append(path.stat().st_size)
            assert a["success"] == b["success"], "a recording must not change the episode"
    p, r = statistics.median(plain), statistics.median(recorded)
    print(f"default episode ({args.perception}, 128 px), {args.repeats} pairs side by side:")
    print(f"  without --rerun: median {p:.3f} s (range {min(plain):.3f}-{max(plain):.3f})")
    print(f"  with --rerun:    median {r:.3f} s (range {min(recorded):.3f}-{max(recorded):.3f})")
    print(f"  overhead: {100 * (r / p - 1):+.1f}% of the episode; recording "
          f"{statistics.median(sizes) / 1e6:.2f} MB")  # fmt: skip


if __name__ == "__main__":
    main()
