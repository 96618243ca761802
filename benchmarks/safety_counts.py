"""How bench runs ended for the arm: successes, motions that stalled on something (a linear
move that could not settle: the gripper met an object), wrong objects lifted, and grasps
refused as blocked before anything moved.

    python benchmarks/safety_counts.py RUN_DIR [RUN_DIR ...]

RUN_DIR: a ``bench`` output (episodes.jsonl) or a ``bench-robustness`` one (one folder per
axis, each with its episodes.jsonl; counted together).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def counts(run: Path) -> dict[str, int]:
    files = (
        [run / "episodes.jsonl"]
        if (run / "episodes.jsonl").is_file()
        else sorted(run.glob("*/episodes.jsonl"))
    )
    if not files:
        raise SystemExit(f"error: no episodes.jsonl in {run} or its folders")
    out = {"episodes": 0, "success": 0, "stalled": 0, "wrong_object": 0, "blocked": 0}
    for f in files:
        for line in f.open():
            r = json.loads(line)
            msg = r.get("failure_message") or ""
            out["episodes"] += 1
            out["success"] += bool(r["success"])
            out["stalled"] += "joint error" in msg and "after settling" in msg
            out["wrong_object"] += r["failure"] == "wrong_object"
            out["blocked"] += r["failure"] == "blocked"
    return out


def main(argv: list[str]) -> int:
    if not argv:
        raise SystemExit(__doc__)
    print("| run | episodes | success | motion stalled | wrong object lifted | refused, blocked |")
    print("|---|---|---|---|---|---|")
    for arg in argv:
        c = counts(Path(arg))
        print(f"| {Path(arg).name} | {c['episodes']} | {c['success']} | {c['stalled']} | "
              f"{c['wrong_object']} | {c['blocked']} |")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
