"""The arm's own body as capsules, for the cameras' keep-out (perception.keep_out).

A view taken while the arm stands at joints q sees the arm: each link is a few capsules fixed
in one DH frame (manipulation.kinematics.joint_frames), placed by forward kinematics of the
measured joints. The figures are the sim's UR10e and gripper (scenes/robots: a test checks
that every point of their collision geoms lies inside, at random joints); the real arm's
housings are within a few millimetres of them, a real cell's gripper and bracket are not:
give their capsules as ``body``.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np

from manipulation.kinematics import check_q, joint_frames
from perception.capture import Capture
from perception.keep_out import Capsule, capsule


class LinkCapsule(NamedTuple):
    """A capsule fixed in DH frame ``frame`` (0 = base, 6 = flange): ends a_m, b_m (3,) [m]
    in that frame and radius_m [m]."""

    frame: int
    a_m: tuple[float, float, float]
    b_m: tuple[float, float, float]
    radius_m: float


UR10E_BODY: tuple[LinkCapsule, ...] = (
    LinkCapsule(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.06), 0.095),  # base
    LinkCapsule(1, (0.0, 0.0, 0.01), (0.0, 0.0, 0.15), 0.076),  # shoulder, along the pan axis
    LinkCapsule(1, (0.0, -0.05, 0.0), (0.0, 0.02, 0.0), 0.075),  # shoulder, along the lift axis
    LinkCapsule(2, (0.08, 0.0, 0.176), (0.52, 0.0, 0.176), 0.06),  # upper arm tube
    LinkCapsule(2, (0.0, 0.0, 0.06), (0.0, 0.0, 0.16), 0.062),  # elbow housing
    LinkCapsule(3, (0.06, 0.0, 0.04), (0.51, 0.0, 0.04), 0.045),  # forearm tube
    LinkCapsule(3, (0.0, 0.0, 0.06), (0.0, 0.0, 0.15), 0.047),  # wrist 1 joint housing
    LinkCapsule(4, (0.0, 0.0, 0.03), (0.0, 0.0, 0.09), 0.047),  # wrist 1
    LinkCapsule(5, (0.0, 0.0, 0.025), (0.0, 0.0, 0.065), 0.047),  # wrist 2
    LinkCapsule(6, (0.0, 0.0, -0.01), (0.0, 0.0, 0.075), 0.055),  # wrist 3, coupling, housing
    LinkCapsule(6, (0.0, -0.04, 0.09), (0.0, 0.04, 0.09), 0.026),  # palm
    # both fingers over their whole stroke (the capsule does not depend on the opening)
    LinkCapsule(6, (0.0, -0.045, 0.127), (0.0, 0.045, 0.127), 0.036),
    LinkCapsule(6, (0.052, 0.0, 0.063), (0.052, 0.0, 0.063), 0.026),  # wrist camera housing
)


def body_capsules(
    q_rad: np.ndarray,
    body: tuple[LinkCapsule, ...] = UR10E_BODY,
    T_frame_base: np.ndarray | None = None,
) -> tuple[Capsule, ...]:
    """The body at joints q_rad (6,) [rad] as Capsules in the base frame, or in the frame
    T_frame_base (4, 4) maps the base frame into (the sim's world where the base is moved)."""
    frames = joint_frames(check_q(np.asarray(q_rad, float)).reshape(6))
    T = np.eye(4) if T_frame_base is None else np.asarray(T_frame_base, float)
    out = []
    for c in body:
        F = T @ frames[c.frame]
        a = F[:3, :3] @ np.asarray(c.a_m) + F[:3, 3]
        b = F[:3, :3] @ np.asarray(c.b_m) + F[:3, 3]
        out.append(capsule(a, b, c.radius_m))
    return tuple(out)


def with_body_keep_out(
    capture: Capture,
    q_rad_per_view,
    body: tuple[LinkCapsule, ...] = UR10E_BODY,
    T_frame_base: np.ndarray | None = None,
) -> Capture:
    """The capture with each view's keep-out set to the body at that view's joints
    (q_rad_per_view: one (6,) [rad] or None per view; None leaves the view as it is)."""
    qs = list(q_rad_per_view)
    if len(qs) != len(capture.views):
        raise ValueError(f"{len(qs)} joint vectors for {len(capture.views)} views")
    views = tuple(
        v if q is None else dataclasses.replace(v, keep_out=body_capsules(q, body, T_frame_base))
        for v, q in zip(capture.views, qs, strict=True)
    )
    return Capture(views, capture.frame, dict(capture.meta))
