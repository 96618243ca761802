"""Why a pick failed at the grasp: rerun chosen episodes of a bench and print, per episode, the
perceived target against the truth, the grasp plan, and the fingers' clearance to what the
planner counts as obstacles at the planned opening and at wider ones.

    python benchmarks/grasp_probe.py RUN/episodes.yaml ID [ID ...] [--geometry calibrated]

Episodes are deterministic, so the rerun is the run that failed (trianguLang perception, the
fixed rig). Made for the approach stalls of shifted episodes ("linear move: joint error
after settling"): a finger coming down on the target itself, where its masks missed part of
it (the planned width short of the true one, or the closing axis along the object's length).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import sim.episodes.run as episode_run  # noqa: E402
from manipulation.clearance import finger_clearance_m  # noqa: E402
from manipulation.pick_config import PickConfig  # noqa: E402
from sim.episodes.perception_modes import ModeSpec, build_mode  # noqa: E402
from sim.episodes.run import EpisodeConfig, run_episode  # noqa: E402
from sim.episodes.spec import load_episodes  # noqa: E402

WIDER_M = (0.075, 0.08, 0.085)  # openings tried besides the planned one [m]


def _yaw_deg(quat_wxyz) -> float:
    w, x, y, z = quat_wxyz
    return float(np.degrees(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))))


def describe(c, target, plan, truth, config: PickConfig) -> list[str]:
    """Lines for one pick: c (3,) the grasp target [m, base]; target: its PickTarget; plan:
    the GraspPlan (or None); truth: the expected object's ObjectState (or None)."""
    ext = None if target.extent_m is None else np.round(target.extent_m, 3)
    out = [f"  perceived: grasp centre {np.round(c, 4)} extent {ext} class {target.class_hint}"]
    if truth is not None:
        yaw = _yaw_deg(truth.quat_wxyz)
        out.append(f"  truth {truth.name}: centre {np.round(truth.center_world, 4)} size "
                   f"{np.round(truth.size_m, 4)} yaw {yaw:.1f} deg")  # fmt: skip
    if plan is None:
        return out
    out.append(f"  plan: {plan.source}, opening {1e3 * plan.opening_m:.1f} mm, width "
               f"{1e3 * plan.width_m:.1f}, length {1e3 * plan.length_m:.1f}, closing yaw "
               f"{np.degrees(plan.yaw_rad):.1f} deg, slack {1e3 * plan.slack_m:.1f}")  # fmt: skip
    obs = target.obstacles_xy_m
    if obs is None:
        return out + ["  no obstacle points"]
    obs = np.asarray(obs)
    opens = (plan.opening_m, *WIDER_M)
    clear = [finger_clearance_m(plan.T_base_grasp, o, obs, config.gripper) for o in opens]
    out.append("  finger clearance [mm] at " + ", ".join(
        f"{1e3 * o:.1f}: {1e3 * k:.1f}" for o, k in zip(opens, clear, strict=True)
    ) + f" (needed {1e3 * config.min_finger_clearance_m:.1f})")  # fmt: skip
    d = np.linalg.norm(obs[:, :2] - c[:2], axis=1)
    out.append(f"  nearest obstacle point {1e3 * d.min():.1f} mm from the centre "
               f"({len(obs)} points; the target's circle hides nearer ones)")  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("episodes", type=Path, help="a bench's episodes.yaml")
    ap.add_argument("ids", nargs="+", help="episode ids")
    ap.add_argument("--geometry", default="calibrated", choices=("calibrated", "posefree"))
    args = ap.parse_args(argv)
    if not args.episodes.is_file():
        print(f"error: no episode file {args.episodes}", file=sys.stderr)
        return 2
    specs = {s.id: s for s in load_episodes(args.episodes)}
    missing = [i for i in args.ids if i not in specs]
    if missing:
        print(f"error: not in {args.episodes}: {', '.join(missing)}", file=sys.stderr)
        return 2
    mode = build_mode(ModeSpec("trianguLang", args.geometry, None))
    config = PickConfig()
    pick_part = episode_run._pick
    lines: list[str] = []

    def probed(cfg, world, backend, p, c, by_name, expect, data, timings, hook=None):
        part = pick_part(cfg, world, backend, p, c, by_name, expect, data, timings, hook)
        lines.extend(describe(c, p.pick_target(), data.get("plan"), by_name.get(expect), config))
        return part

    episode_run._pick = probed
    try:
        for i in args.ids:
            lines.clear()
            rec = run_episode(specs[i], mode, EpisodeConfig(rig="fixed"))
            print(f"{i}: {specs[i].command!r}")
            print("\n".join(lines))
            print(f"  -> {rec['failure'] or 'ok'}: {str(rec['failure_message'])[:150]}")
    finally:
        episode_run._pick = pick_part
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
