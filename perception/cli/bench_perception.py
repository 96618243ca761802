"""``triangulang bench-perception``: decoder parameters and latency
(library: perception/benchmarks.py).
"""

from __future__ import annotations

import argparse
import os

from perception.benchmarks import (
    CLOCKS,
    PAPER_PARAMS,
    decoder_latency_ms,
    parameter_breakdown,
    spatial_latency_ms,
)


def _fmt(t: tuple[float, ...]) -> str:
    return f"{t[0]:.1f} / {t[1]:.1f} / {t[2]:.1f}"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--configs",
        nargs="+",
        default=["paper", "sim_full", "sim"],
        help="decoder registry configs to measure",
    )
    parser.add_argument("--views", type=int, default=4)
    parser.add_argument(
        "--grids",
        type=int,
        nargs="+",
        default=[16, 24],
        help="token grid sides per view (L = grid^2)",
    )
    parser.add_argument(
        "--pix", type=int, nargs="+", default=[32, 64], help="pixel-embedding resolutions (square)"
    )
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument(
        "--clock",
        choices=sorted(CLOCKS),
        default="wall",
        help="wall time, or this process's CPU time (use with --threads 1 on a shared CPU)",
    )


def run(args: argparse.Namespace) -> int:
    import torch

    from perception.modeling.build import build_decoder

    global clock
    clock = CLOCKS[args.clock]
    torch.set_num_threads(args.threads)
    load = os.getloadavg()
    print(
        f"torch {torch.__version__}, {args.threads} threads, {os.cpu_count()} CPUs, "
        f"load average {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} (1 / 5 / 15 min), "
        f"{args.clock} clock"
    )
    for name in args.configs:
        counts = parameter_breakdown(build_decoder(name))
        total = sum(counts.values())
        print(f"\n== decoder '{name}': {total:,} trainable parameters ({total / 1e6:.2f} M)")
        print(f"{'component':28s} {'measured':>12s} {'paper':>10s}")
        for comp, n in counts.items():
            paper = PAPER_PARAMS.get(comp)
            paper_s = f"{paper / 1e6:.3f} M" if paper and name == "paper" else ""
            print(f"{comp:28s} {n / 1e6:10.3f} M {paper_s:>10s}")
        if name == "paper":
            print(f"{'total':28s} {total / 1e6:10.3f} M {'13.7 M':>10s}")
    print(
        f"\n== decoder latency, batch 1, {args.views} views, {args.threads} threads "
        f"(median / p90 / min of {args.runs} runs, ms; the CPU may be shared, see min)"
    )
    print(
        f"{'config':12s} {'tokens/view':>12s} {'pixels':>8s} {'full':>21s} {'GFLOP':>6s} "
        f"{'PE cached':>21s}"
    )
    for name in args.configs:
        for grid in args.grids:
            for pix in args.pix:
                full = decoder_latency_ms(name, args.views, grid, pix, args.runs)
                cached = decoder_latency_ms(name, args.views, grid, pix, args.runs, True)
                print(
                    f"{name:12s} {f'{grid}x{grid}':>12s} {f'{pix}x{pix}':>8s} "
                    f"{_fmt(full):>21s} {full[3]:6.2f} {_fmt(cached):>21s}"
                )
    print("\n== spatial parse + select (median / p90 / min of 500 runs, ms)")
    for text, t in spatial_latency_ms(500).items():
        print(f"{text!r:45s} {t[0]:.3f} / {t[1]:.3f} / {t[2]:.3f}")
    return 0
