"""``triangulang bench-robustness``: every shift axis and ``all``, the same modes, one table
(library: sim/robustness.py)."""

from __future__ import annotations

from pathlib import Path


def add_arguments(parser) -> None:
    from sim.episodes.generate import HELD_OUT_SEED
    from sim.episodes.modes import MODES
    from sim.robustness import MODES as DEFAULT_MODES
    from sim.robustness import ROWS

    parser.add_argument("--n", type=int, required=True, help="episodes per shift axis")
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED, help="first scene seed")
    parser.add_argument("--perception", nargs="+", default=list(DEFAULT_MODES), choices=MODES)
    parser.add_argument("--axes", nargs="+", default=list(ROWS), choices=ROWS,
                        help="rows of the table (default: every axis, none and all)")  # fmt: skip
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    parser.add_argument("--resume", action="store_true", help="skip finished episodes")
    parser.add_argument("--checkpoints", default=None, help="checkpoint folder (default: shipped)")
    parser.add_argument("--out", type=Path, required=True, help="output folder")


def run(args) -> int:
    from sim.robustness import markdown, run_robustness

    if args.n < 1 or args.workers < 1:
        raise SystemExit("--n and --workers must be >= 1")
    doc = run_robustness(args.n, args.seed, args.out, tuple(args.perception), tuple(args.axes),
                         workers=args.workers, resume=args.resume,
                         checkpoints=args.checkpoints)  # fmt: skip
    print(markdown(doc))
    print(f"wrote {args.out / 'robustness.md'}, robustness.json, robustness.png")
    return 0
