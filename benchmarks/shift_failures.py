"""Where a shifted-world bench fails: its episodes split by what the command asks for (a novel
class of the shapes axis, a trained class, or nothing to pick: an absent target or a typed
refusal), with the failure reasons of each, per perception mode and geometry.

    python benchmarks/shift_failures.py runs/bench/all/episodes.jsonl [--markdown]

Reads the bench's own records (``episodes.jsonl``); the novel classes are those of
``scenes/objects.yaml``'s ``novel_classes``.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter, defaultdict
from pathlib import Path

from sim.objects import load_vocabulary

GROUPS = ("novel class", "trained class", "nothing to pick")


def _group(record: dict, novel: set[str]) -> str:
    expected = record.get("expected_object")
    if not expected:
        return "nothing to pick"
    return "novel class" if expected.rsplit("_", 1)[0] in novel else "trained class"


def split_failures(records: list[dict], novel: set[str]) -> dict:
    """-> {(mode, geometry): {group: {"n", "success", "failures": Counter}}}."""
    out: dict = defaultdict(dict)
    for r in records:
        key = (r["mode"], r["geometry"])
        g = out[key].setdefault(_group(r, novel), {"n": 0, "success": 0, "failures": Counter()})
        g["n"] += 1
        g["success"] += bool(r["success"])
        if not r["success"]:
            g["failures"][str(r["failure"])] += 1
    return dict(out)


def read_records(path: str | Path) -> list[dict]:
    """A bench's episodes.jsonl; SystemExit with a one-line error for a missing or bad file."""
    path = Path(path)
    if not path.is_file():
        raise SystemExit(f"error: no file {path}")
    try:
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    except json.JSONDecodeError as err:
        raise SystemExit(f"error: {path} is not a bench's episodes.jsonl ({err})") from None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("episodes", help="a bench's episodes.jsonl")
    ap.add_argument("--markdown", action="store_true", help="a markdown table")
    args = ap.parse_args()
    records = read_records(args.episodes)
    novel = set(load_vocabulary().of_kind("novel"))
    res = split_failures(records, novel)
    if args.markdown:
        print("| mode | commands | n | success | failures |\n|---|---|---|---|---|")
    for (mode, geometry), groups in sorted(res.items()):
        for name in GROUPS:
            if name not in groups:
                continue
            g = groups[name]
            fails = ", ".join(f"{k} {v}" for k, v in g["failures"].most_common())
            rate = g["success"] / g["n"]
            if args.markdown:
                print(f"| {mode}/{geometry} | {name} | {g['n']} | {rate:.1%} | {fails} |")
            else:
                print(f"{mode}/{geometry:10s} {name:15s} n={g['n']:3d} {rate:6.1%}  {fails}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
