"""``triangulang rehearse``: the real-robot route (``robot --execute``) on an emulated cell.

RealSense software devices fed by the emulated World at 640x480 through the D435 sensor model,
the real ur_rtde client against the controller emulator, the Robotiq client (sim/rehearse.py).
Writes ``episodes.jsonl`` and ``summary.json`` (the bench's keys) in --out; resumable.
"""

from __future__ import annotations

import argparse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from perception.cli.options import add_perception_options
    from sim.episodes.generate import HELD_OUT_SEED

    parser.add_argument("--n", type=int, default=10, help="episodes (held-out generator)")
    parser.add_argument("--seed", type=int, default=HELD_OUT_SEED + 7_000_000,
                        help="first scene seed of the episode generator")  # fmt: skip
    parser.add_argument("--episodes", default=None, metavar="FILE.yaml",
                        help="an episode file instead of generated episodes")  # fmt: skip
    parser.add_argument("--out", default="out/rehearse", help="output folder")
    parser.add_argument("--host", default="127.0.0.70", help="loopback address of the emulator")
    parser.add_argument("--cameras", default="fixed", choices=("fixed", "wrist"),
                        help="a RealSense on each fixed camera, or one on the wrist moved by "
                        "`robot --scan` (default fixed)")  # fmt: skip
    parser.add_argument(
        "--scan-views",
        type=int,
        default=6,
        metavar="N",
        help="wrist: N viewpoints planned for the camera's field of view "
        "(manipulation.scan_plan); 0: the sim wrist rig's four (default 6)",
    )
    parser.add_argument("--rerun", action="store_true",
                        help="a Rerun recording of every episode: DIR/<id>/robot.rrd "
                        "(the optional rerun-sdk)")  # fmt: skip
    add_perception_options(parser)


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from perception.cli.options import perception_fields
    from perception.localizer import Localizer, LocalizerConfig
    from sim.episodes.generate import generate_episodes
    from sim.episodes.spec import EpisodeSpecError, load_episodes
    from sim.rehearse import RehearseConfig, run_rehearsal

    try:
        if args.episodes:
            specs = load_episodes(args.episodes)
        else:
            specs = generate_episodes(args.n, seed=args.seed)
        localizer = Localizer.from_config(LocalizerConfig(**perception_fields(args)))
        localizer.prepare()
    except (EpisodeSpecError, ValueError, OSError) as e:
        print(f"error: {e}")
        return 2
    try:
        cfg = RehearseConfig(host=args.host, cameras=args.cameras, scan_views=args.scan_views,
                             rerun=args.rerun)  # fmt: skip
        if args.rerun:
            from manipulation.recording import require_rerun

            require_rerun()
    except (ValueError, RuntimeError) as e:  # RecordingUnavailable is a RuntimeError
        print(f"error: {e}")
        return 2
    s = run_rehearsal(specs, Path(args.out), localizer, cfg)

    def mm(x):
        return "-" if x is None else f"{1000 * x:.1f} mm"

    print(f"rehearsal ({args.cameras} cameras): {s['episodes']} episodes, success "
          f"{s['success_rate']:.1%}, grounding "
          f"{s['grounding_accuracy']:.1%}, median localization "
          f"{mm(s['median_localization_error_m'])}, median grasp "
          f"{mm(s['median_grasp_error_m'])}; outcomes {s['failures']}")  # fmt: skip
    print(f"wrote {Path(args.out) / 'summary.json'}")
    return 0
