"""``triangulang calib-sim``: hand-eye calibration against the sim mount
(library: sim/calib_sim.py).
"""

from __future__ import annotations

import argparse

from manipulation.calibration import (
    MODES,
    CalibrationError,
)
from sim.calib_scene import CalibSimConfig, CalibSimError
from sim.calib_sim import run_mode


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--mode", choices=(*MODES, "both"), default="both")
    parser.add_argument("--poses", type=int, default=12, help="robot poses (shots) per mode")
    parser.add_argument("--width", type=int, default=640, help="render width [px]")
    parser.add_argument("--height", type=int, default=480, help="render height [px]")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--pixel-noise", type=float, default=0.0, help="image noise std [grey levels]"
    )
    parser.add_argument(
        "--joint-noise-deg",
        type=float,
        default=0.0,
        help="std of the joint error the solver sees [deg]",
    )
    parser.add_argument("--save", default=None, help="folder for the calibration files")


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    cfg = CalibSimConfig(
        width=args.width,
        height=args.height,
        n_poses=args.poses,
        seed=args.seed,
        pixel_noise=args.pixel_noise,
        joint_noise_deg=args.joint_noise_deg,
    )
    modes = MODES if args.mode == "both" else (args.mode,)
    ok = True
    for mode in modes:
        try:
            r = run_mode(mode, cfg)
        except (CalibSimError, CalibrationError) as e:
            print(f"{mode}: FAILED: {e}")
            ok = False
            continue
        res = r.calibration.residuals
        print(
            f"{mode}: {r.n_shots} shots at {cfg.width}x{cfg.height}, noise {cfg.pixel_noise} "
            f"grey / {cfg.joint_noise_deg} deg, {r.seconds:.1f} s; "
            f"DH FK vs MuJoCo flange site <= {r.fk_site_mm:.4f} mm"
        )
        for name, (et, er) in r.per_method.items():
            mark = "  <- chosen" if name == r.calibration.method else ""
            print(f"  {name:<11} error {et:7.3f} mm {er:7.4f} deg{mark}")
        print(
            f"  residuals: reprojection {res.reprojection_rms_px:.3f} px rms, board-pose spread "
            f"{res.trans_rms_mm:.3f} mm / {res.rot_rms_deg:.4f} deg rms"
        )
        passed = r.trans_err_mm <= 2.0 and r.rot_err_deg <= 0.2
        ok &= passed
        print(
            f"  RESULT {mode}: {r.trans_err_mm:.3f} mm, {r.rot_err_deg:.4f} deg "
            f"(target 2 mm, 0.2 deg): {'PASS' if passed else 'FAIL'}"
        )
        if args.save:
            path = r.calibration.save(Path(args.save) / f"{mode}.json")
            print(f"  wrote {path}")
    return 0 if ok else 1
