"""Two bench runs of the same episodes, paired: success before and after, the episodes won and
lost, and an exact two-sided sign test over the ones that changed (the same episodes, so a
change counts only where it beats chance among the discordant pairs).

    python benchmarks/paired_episodes.py BEFORE/episodes.jsonl AFTER/episodes.jsonl [--list]

Episodes are matched by id, mode and geometry; those in one run only are counted and left
out. Groups as in ``shift_failures.py``: a novel class of the shapes axis, a trained class,
nothing to pick.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

from shift_failures import GROUPS, _group, read_records

from sim.objects import load_vocabulary


def sign_test_p(won: int, lost: int) -> float:
    """Exact two-sided binomial p-value of won vs lost discordant pairs under p = 1/2."""
    n = won + lost
    if n == 0:
        return 1.0
    k = min(won, lost)
    tail = sum(math.comb(n, i) for i in range(k + 1)) / 2.0**n
    return min(1.0, 2.0 * tail)


def _load(path: str) -> dict[tuple, dict]:
    """(id, mode, geometry) -> record: a run of several modes holds each episode once per mode."""
    return {(r["id"], r.get("mode"), r.get("geometry")): r for r in read_records(path)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before")
    ap.add_argument("after")
    ap.add_argument("--list", action="store_true", help="print every changed episode")
    args = ap.parse_args()
    a, b = _load(args.before), _load(args.after)
    common = [k for k in a if k in b]
    novel = set(load_vocabulary().of_kind("novel"))
    c: Counter = Counter()
    for k in common:
        g = _group(a[k], novel)
        sa, sb = bool(a[k]["success"]), bool(b[k]["success"])
        c[g, "n"] += 1
        c[g, "before"] += sa
        c[g, "after"] += sb
        c[g, "won"] += sb and not sa
        c[g, "lost"] += sa and not sb
        if args.list and (sa != sb or a[k].get("failure") != b[k].get("failure")):
            print(f"{k[0]}: {a[k].get('failure') or 'ok'} -> {b[k].get('failure') or 'ok'}  "
                  f"{a[k]['command']!r}")  # fmt: skip
    print(
        f"{len(common)} episodes in both ({len(a) - len(common)} / {len(b) - len(common)} in one)"
    )
    print("group             n  before  after  won  lost")
    for g in (*GROUPS, "all"):
        keys = GROUPS if g == "all" else (g,)
        fields = ("n", "before", "after", "won", "lost")
        n, before, after, won, lost = (sum(c[x, f] for x in keys) for f in fields)
        if n:
            print(f"{g:15s} {n:3d}  {100 * before / n:5.1f}%  {100 * after / n:5.1f}%  {won:3d}  "
                  f"{lost:4d}")  # fmt: skip
    won, lost = (sum(c[g, f] for g in GROUPS) for f in ("won", "lost"))
    print(f"sign test over {won + lost} changed episodes: p = {sign_test_p(won, lost):.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
