"""Candidate pairs of a bench whose 3D centres lie close, and whether each pair is one object.

    python benchmarks/close_candidates.py RUN [--within-m 0.03]

RUN is a bench's output folder (episodes.yaml and episodes.jsonl). For every episode, the
pairs of target candidates (and of reference candidates) whose centres lie within --within-m
of each other; each candidate is named by the ground-truth object within 2 cm of its centre
(the episode's scene rebuilt from its spec). What InstanceConfig.same_object_m was set from.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sim.episodes.grounding import chosen_object  # noqa: E402
from sim.episodes.spec import load_episodes  # noqa: E402
from sim.world import World  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run", help="a bench's output folder")
    ap.add_argument("--within-m", type=float, default=0.03, help="centre distance [m]")
    args = ap.parse_args(argv)
    run = Path(args.run)
    try:
        specs = {s.id: s for s in load_episodes(run / "episodes.yaml")}
        lines = (run / "episodes.jsonl").read_text().splitlines()
    except (OSError, ValueError) as e:
        print(f"error: {run}: {e}")
        return 2
    one = other = 0
    for line in lines:
        r = json.loads(line)
        det = (r.get("perception") or {}).get("detail") or {}
        for key in ("candidates", "references"):
            c = [np.asarray(x["center_m"], float) for x in det.get(key, [])]
            pairs = [(i, j) for i in range(len(c)) for j in range(i + 1, len(c))
                     if np.linalg.norm(c[i] - c[j]) < args.within_m]  # fmt: skip
            if not pairs or r["id"] not in specs:
                continue
            s = specs[r["id"]]
            with World(s.scene_config(), seed=s.seed) as w:
                states = w.object_states()
            for i, j in pairs:
                a, b = (chosen_object(c[k], states, 0.02) for k in (i, j))
                same = a is not None and a == b
                one += same
                other += not same
                print(f"{r['id']} {key}: {np.linalg.norm(c[i] - c[j]):.3f} m apart, {a} / {b}, "
                      f"episode {'ok' if r['success'] else r['failure']}")  # fmt: skip
    print(f"{one + other} pairs within {args.within_m} m: {one} one object, {other} two or unknown")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
