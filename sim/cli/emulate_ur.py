"""``triangulang emulate-ur``: serve an emulated UR10e controller on a loopback alias."""

from __future__ import annotations

import argparse
import signal
import threading
import time


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--host",
        default="127.0.0.2",
        help="loopback alias to bind (not 127.0.0.1: ur_rtde's ports are fixed)",
    )
    parser.add_argument(
        "--arm",
        choices=("kinematic", "mujoco", "world"),
        default="kinematic",
        help="kinematic joint integrator, the MuJoCo UR10e (sim.robot_model), or a full "
        "sim.world.World (table, objects; the gripper drives its fingers)",
    )
    parser.add_argument("--scene", default=None, help="scene file of --arm world (default scene)")
    parser.add_argument("--seed", type=int, default=None, help="seed of --arm world's scene")
    parser.add_argument("--rate-hz", type=float, default=500.0, help="control loop rate [Hz]")
    parser.add_argument(
        "--duration-s", type=float, default=0.0, help="stop after this many seconds (0: Ctrl-C)"
    )


def run(args: argparse.Namespace) -> int:
    from sim.emulator.arm import ArmError
    from sim.emulator.controller import DEFAULT_Q_RAD, ControllerConfig
    from sim.emulator.server import Emulator, EmulatorConfig, EmulatorError, make_arm

    try:
        emu = Emulator(
            EmulatorConfig(host=args.host),
            arm=make_arm(args.arm, DEFAULT_Q_RAD, scene=args.scene, seed=args.seed),
            controller_config=ControllerConfig(rate_hz=args.rate_hz),
        ).start()
    except (EmulatorError, ArmError, ValueError) as err:
        print(f"emulate-ur: {err}")
        return 2
    done = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    try:
        print(
            f"UR10e emulator ({args.arm} arm, {args.rate_hz:.0f} Hz) on {args.host}: "
            f"RTDE 30004, dashboard 29999, script 30003, gripper 63352. Ctrl-C stops.",
            flush=True,
        )
        t_end = time.monotonic() + args.duration_s if args.duration_s > 0 else float("inf")
        while not done.wait(0.2) and time.monotonic() < t_end:
            pass
    finally:
        emu.stop()
    for line in emu.controller.events[-20:]:
        print(line)
    return 0
