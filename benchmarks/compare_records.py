"""Compare two bench runs' episode records, apart from timings (a refactor must not change
what an episode does). Prints the differing fields of each differing episode; exit 1 if any.

    .venv/bin/python benchmarks/compare_records.py BEFORE/episodes.jsonl AFTER/episodes.jsonl
"""

from __future__ import annotations

import json
import sys

# wall-clock and run-specific fields: not behaviour
IGNORED = {"timings_s", "report", "worker", "out_dir"}


def _strip(x):
    if isinstance(x, dict):
        return {k: _strip(v) for k, v in x.items() if k not in IGNORED and "timing" not in k}
    if isinstance(x, list):
        return [_strip(v) for v in x]
    return x


def _load(path: str) -> dict:
    recs = [json.loads(line) for line in open(path)]
    return {(r["id"], r["mode"], r["geometry"]): _strip(r) for r in recs}


def main() -> int:
    a, b = _load(sys.argv[1]), _load(sys.argv[2])
    bad = 0
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            bad += 1
            ra, rb = a.get(key) or {}, b.get(key) or {}
            diff = sorted(k for k in set(ra) | set(rb) if ra.get(k) != rb.get(k))
            print(f"{key}: {diff}")
    print(f"{len(a)} vs {len(b)} records, {bad} differ (timings ignored)")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
