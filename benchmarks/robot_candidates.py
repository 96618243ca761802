"""How often perception took the arm for an object: episodes of a bench whose candidates
(targets or references) stand on the arm's body at the pose the fixed rig captures from.

    python benchmarks/robot_candidates.py RUN/episodes.jsonl [MORE.jsonl ...]

A candidate counts when its centre lies within --within-m of the body's capsules at the
home pose (manipulation.robot_body; the fixed rig's views are taken there). Prints, per
file, the episodes, those with such a candidate, and how many of them failed.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import NamedTuple

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from manipulation.kinematics import home_q_rad  # noqa: E402
from manipulation.robot_body import body_capsules  # noqa: E402
from perception.keep_out import capsule_distance  # noqa: E402


class ArmCount(NamedTuple):
    episodes: int
    on_arm: int
    on_arm_failed: int


def count(lines, within_m: float = 0.03, q_rad: np.ndarray | None = None) -> ArmCount:
    """ArmCount over episode records (JSON lines)."""
    caps = body_capsules(home_q_rad() if q_rad is None else q_rad)
    n = hit = failed = 0
    for line in lines:
        if not line.strip():
            continue
        r = json.loads(line)
        n += 1
        det = (r.get("perception") or {}).get("detail") or {}
        centres = [c["center_m"] for c in det.get("candidates", []) + det.get("references", [])
                   if c.get("center_m") is not None]  # fmt: skip
        if centres and capsule_distance(np.array(centres, float), caps).min() < within_m:
            hit += 1
            failed += not r.get("success", False)
    return ArmCount(n, hit, failed)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episodes", nargs="+", help="a bench's episodes.jsonl")
    ap.add_argument("--within-m", type=float, default=0.03, help="centre to body [m]")
    args = ap.parse_args(argv)
    for f in args.episodes:
        try:
            with open(f) as fh:
                c = count(fh, args.within_m)
        except (OSError, json.JSONDecodeError) as e:
            print(f"error: {f}: {e}")
            return 2
        print(f"{f}: {c.episodes} episodes, {c.on_arm} with a candidate on the arm, "
              f"{c.on_arm_failed} of them failed")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
