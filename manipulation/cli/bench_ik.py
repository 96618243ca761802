"""``triangulang bench-ik``: closed-form IK, mink IK and the pinocchio / MuJoCo check
(library: manipulation/bench.py).
"""

from __future__ import annotations

import argparse

import numpy as np

from manipulation.bench import bench_closed_form, bench_mink, pin_vs_mujoco


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--n-closed-form", type=int, default=10_000)
    parser.add_argument("--n-mink", type=int, default=1_000)
    parser.add_argument("--n-unreachable", type=int, default=50)
    parser.add_argument("--n-pin", type=int, default=1_000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--skip-mink", action="store_true")


def _print(title: str, values: dict[str, float]) -> None:
    print(f"[{title}]")
    for key, value in values.items():
        print(f"  {key:34s} {value:.6g}" if isinstance(value, float) else f"  {key:34s} {value}")


def run(args: argparse.Namespace) -> int:
    rng = np.random.default_rng(args.seed)
    _print("closed-form IK (own, manipulation.ik)", bench_closed_form(args.n_closed_form, rng))
    if not args.skip_mink:
        _print(
            "mink DiffIK (arm + gripper + table MJCF)",
            bench_mink(args.n_mink, args.n_unreachable, rng),
        )
    _print("pinocchio vs MuJoCo, DH vs MuJoCo (flange site)", pin_vs_mujoco(args.n_pin, rng))
    return 0
