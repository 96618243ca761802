"""``triangulang datagen``: multi-view training shards (library: sim/datagen.py)."""

from __future__ import annotations

from sim.datagen import VIEWPOINTS, generate
from sim.executors import ExecutorError, add_ray_argument
from sim.shift import CHOICES, ShiftError, parse_axes


def add_arguments(parser) -> None:
    parser.add_argument("--scenes", type=int, required=True, help="number of scenes N")
    parser.add_argument("--views", type=int, default=8, help="views per scene V")
    parser.add_argument("--seed", type=int, default=0, help="scene i uses seed S + i")
    parser.add_argument("--out", required=True, help="output folder (resumable)")
    parser.add_argument(
        "--scene",
        default=None,
        help="scene file with a `sample` block (default scenes/tabletop_random.yaml)",
    )
    parser.add_argument("--shard-size", type=int, default=100, help="scenes per shard")
    parser.add_argument("--workers", type=int, default=1, help="worker processes")
    add_ray_argument(parser, "shards")
    parser.add_argument("--shift", nargs="+", default=["none"], choices=CHOICES, metavar="AXIS",
                        help=f"draw from a shifted world: {', '.join(CHOICES)}")  # fmt: skip
    parser.add_argument("--viewpoints", default="default", choices=sorted(VIEWPOINTS),
                        help="default: the rig's cameras, then random views 0.55-0.95 m away; "
                        "wrist: every view as a wrist camera takes it, 0.28-0.70 m")  # fmt: skip


def run(args) -> int:
    try:
        shift = parse_axes(args.shift)
        paths = generate(
            args.out, args.scenes, args.views, args.seed, args.scene, args.shard_size,
            args.workers, use_ray=args.ray is not None, ray_address=args.ray, shift=shift,
            viewpoints=args.viewpoints,
        )  # fmt: skip
    except (ExecutorError, ShiftError) as e:
        print(f"error: {e}")
        return 2
    print(f"{len(paths)} shard(s) in {args.out}")
    return 0
