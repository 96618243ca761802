"""The operator and the real robot: whether there is a terminal to confirm on, the typed
confirmation before any motion, and the connection to a UR10e with its Robotiq gripper (the
SDK loads only on connect). Shared by the `robot` and `calibrate` commands."""

from __future__ import annotations

import sys

import numpy as np


def interactive(stdin=None) -> bool:
    stdin = sys.stdin if stdin is None else stdin
    try:
        return stdin is not None and not stdin.closed and stdin.isatty()
    except (AttributeError, ValueError):
        return False


def confirm(
    p_base: np.ndarray, host: str, action: str = "pick at", stdin=None, input_fn=None
) -> bool:
    """Ask the operator, repeating the target; True only for an exact 'yes' typed on an
    interactive terminal (no terminal, end of input or anything else refuses)."""
    if not interactive(stdin):
        print("REFUSED: --execute needs an interactive terminal to confirm; nothing moved")
        return False
    prompt = (
        f"Move the UR10e at {host}: {action} x={p_base[0]:+.4f} y={p_base[1]:+.4f} "
        f"z={p_base[2]:+.4f} m (base frame)? Type 'yes' to move: "
    )
    try:
        answer = (input if input_fn is None else input_fn)(prompt)
    except (EOFError, KeyboardInterrupt):
        answer = ""
    if answer.strip() != "yes":
        print("REFUSED: not confirmed; nothing moved")
        return False
    return True


def connect(host: str):
    """RTDEBackend with the Robotiq 2F-85 on the same controller (URCap socket), connected."""
    from manipulation.backends.gripper_robotiq import RobotiqConfig, RobotiqGripper
    from manipulation.backends.rtde import RTDEBackend, RTDEConfig

    backend = RTDEBackend(RTDEConfig(host=host), gripper=RobotiqGripper(RobotiqConfig(host)))
    backend.connect()
    return backend
