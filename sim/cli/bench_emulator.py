"""``triangulang bench-emulator``: RTDE timing and ur_rtde move accuracy against the emulator
(library: sim/emulator/bench.py)."""

from __future__ import annotations

import argparse

import numpy as np


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--host", default="127.0.0.12", help="loopback alias for the emulator")
    parser.add_argument("--arm", choices=("kinematic", "mujoco"), default="kinematic")
    parser.add_argument("--seconds", type=float, default=5.0, help="timing window [s]")
    parser.add_argument("--moves", type=int, default=10, help="moves of each kind")
    parser.add_argument("--seed", type=int, default=0)


def run(args: argparse.Namespace) -> int:
    from sim.emulator.bench import measure_emulator

    m = measure_emulator(args.host, args.arm, args.seconds, args.moves, args.seed)
    client, loop, rate_meas = m["client"], m["loop"], m["rate_hz"]
    ej, el = m["movej_err_rad"], m["movel_err_m"]
    print(f"emulator bench ({args.arm} arm, arm moving during timing, {args.seconds:.0f} s)")
    print(
        f"RTDE client arrivals: {rate_meas:.1f} Hz over {client['n']:.0f} intervals; "
        f"|interval - 2 ms| median {client['median']:.3f} ms, p95 {client['p95']:.3f} ms, "
        f"max {client['max']:.2f} ms"
    )
    print(
        f"controller loop period: |dt - 2 ms| median {loop['median']:.3f} ms, "
        f"p95 {loop['p95']:.3f} ms, max {loop['max']:.2f} ms"
    )
    print(
        f"moveJ x{ej.size}: max joint error median {np.median(ej):.2e} rad, max {ej.max():.2e} rad"
    )
    print(
        f"moveL x{el.size}: TCP position error median {np.median(el) * 1e3:.4f} mm, "
        f"max {el.max() * 1e3:.4f} mm"
    )
    ok = client["median"] <= 2.0 and el.max() < 1e-3
    print("targets (median jitter <= 2 ms, moves within 1 mm):", "met" if ok else "NOT met")
    return 0 if ok else 1
