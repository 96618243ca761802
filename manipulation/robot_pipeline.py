"""The robot pipeline of ``triangulang robot`` (and ``triangulang rehearse``), one route:
language -> capture -> 3D target -> a checked pick plan for a UR10e -> (confirmed) execution.

Capture (a capture folder, RealSense / OpenCV cameras, or a wrist-camera scan), the Localizer,
the centroid mapped into the robot base frame with the hand-eye calibration file(s), grasp
planning and the full safety check with the real-robot envelope
(``manipulation.backends.rtde.conservative_safety``). By default a DRY RUN: it prints the plan
(target, distances, speeds, joint goals) and saves a picture; nothing connects to the arm.
``execute`` connects through the ``connect`` seam, re-plans from the arm's measured joints,
repeats the target and moves only after the ``confirm`` seam says yes. Everything perception
needs (weights, depth from every camera) is checked before the first motion.
Exit codes: 0 done (dry run or picked), 1 nothing to pick (not found, unplannable), 2 refused
(no confirmation / not interactive / bad input), 3 the robot failed.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manipulation.calibration import CalibrationError
from manipulation.pick_target import PickTarget
from manipulation.place import PlaceError
from manipulation.recording import StatePoller, located_view, openings, planned_states
from manipulation.robot_execute import Execution, execute_pick
from manipulation.robot_io import (
    PipelineError,
    load_calibrations,
)
from manipulation.robot_plan import describe_plan, plan_pick, real_pick_config
from manipulation.robot_steps import (
    acquire,
    depth_preflight,
    look_again_scan,
    parse_q,
    place_hook,
    target_of,
)
from perception.capture import CaptureError
from perception.cli.options import perception_fields
from perception.language import describe

EXIT_OK, EXIT_NOTHING, EXIT_REFUSED, EXIT_ROBOT = 0, 1, 2, 3


@dataclass(frozen=True)
class RobotRequest:
    """What to do: the ``robot`` command's options (units as there: joints [rad])."""

    host: str
    command: str
    calibration: list[str]
    capture: str | None = None
    cameras: list[str] | None = None
    scan: str | None = None
    scan_camera: str | None = None
    backbone: str = "sim"
    backbone_weights: str | None = None
    geometry: str = "calibrated"
    geometry_weights: str | None = None
    geometry_preset: str | None = None
    q_start: str = "home"
    out: str = "robot_plan"
    execute: bool = False
    rerun: str | None = None
    retries: int = 1
    look_again: int = 1


@dataclass(frozen=True)
class RobotSeams:
    """The parts a caller supplies: the Localizer of a LocalizerConfig, the connected backend of
    a host, the operator's confirmation (p_base, host, action) -> bool, whether there is an
    operator at all, and what to do before each capture (a rehearsal renders its emulated
    world into its software cameras there; live cameras need nothing), and the wrist camera
    of a scan from (name, source, calibration) (default manipulation.robot_io.make_camera)."""

    build_localizer: Callable
    connect: Callable
    confirm: Callable[..., bool]
    interactive: Callable[[], bool]
    before_capture: Callable[[], None] | None = None
    make_camera: Callable | None = None


@dataclass(frozen=True)
class RobotOutcome:
    """code: the exit code; parsed / result: the command and its LocateResult; p_base (3,):
    the target in the base frame [m]; pick: the last PickResult when the arm moved; refusal: why
    a found target was not picked (a GraspError reason such as too_wide, or "unsafe"); target:
    the PickTarget of the last perception; execution: every attempt and the return to the safe
    pose (manipulation.robot_execute)."""

    code: int
    parsed: object | None = None
    result: object | None = None
    p_base: np.ndarray | None = None
    pick: object | None = None
    refusal: str | None = None
    target: PickTarget | None = None
    execution: Execution | None = None


def run_robot(args: RobotRequest, seams: RobotSeams) -> RobotOutcome:  # noqa: C901
    """The robot pipeline (module doc); returns the exit code and what it found and did."""
    parsed = result = p_base = target = None

    def out_(code: int, pick=None, refusal: str | None = None, execution=None) -> RobotOutcome:
        return RobotOutcome(code=code, parsed=parsed, result=result, p_base=p_base, pick=pick,
                            refusal=refusal, target=target, execution=execution)  # fmt: skip

    from manipulation.backends.base import BackendError
    from manipulation.grasp import GraspError
    from manipulation.safety import SafetyViolation
    from perception.backbones import BackboneError
    from perception.cameras import CameraError
    from perception.geometry import GeometryError
    from perception.language.parse import NotUnderstood
    from perception.localizer import LocalizerConfig
    from perception.weights import WeightsError

    bad_input = (
        PipelineError,
        CalibrationError,
        CaptureError,
        CameraError,
        GeometryError,
        WeightsError,
        BackboneError,
    )

    if args.execute and not seams.interactive():
        print("REFUSED: --execute needs an interactive terminal to confirm; nothing moved")
        return out_(EXIT_REFUSED)
    if args.scan and not args.execute:
        print("REFUSED: a wrist scan moves the arm; run it with --execute")
        return out_(EXIT_REFUSED)
    try:
        why = depth_preflight(args)
    except PipelineError as e:
        why = str(e)
    if why is not None:
        print(f"REFUSED: {why}; nothing moved")
        return out_(EXIT_REFUSED)
    backend = recorder = None
    # perception, planning and prompts while a scan's session is open: the arm holds still
    # (a relaxed watchdog between moves, RobotBackend.idle), up to the pick's first move
    still = contextlib.ExitStack()
    if args.rerun is not None:
        from manipulation.recording import RecordingUnavailable, open_recording

        try:
            recorder = open_recording(args.rerun, "triangulang robot")
        except RecordingUnavailable as e:
            print(f"error: {e}")
            return out_(EXIT_REFUSED)
    try:
        localizer = seams.build_localizer(LocalizerConfig(**perception_fields(args)))
        try:  # understood, or refused before anything connects or moves
            parsed = localizer.understand(args.command)
        except NotUnderstood as e:
            print(f"NOT UNDERSTOOD ({e.code}): {e}; nothing moved")
            return out_(EXIT_NOTHING)
        print(f"command: {args.command!r} -> {parsed.compact()}")
        cals = load_calibrations(args.calibration)
        config = real_pick_config()
        if args.scan:
            backend = seams.connect(args.host)
            still.enter_context(backend.idle())
            q_safe = np.asarray(backend.get_state().q_rad, float)
            tcp = np.asarray(backend.get_state().T_base_tcp)[:3, 3]
            if not seams.confirm(
                tcp,
                args.host,
                f"wrist scan {args.scan} (and up to {args.look_again} "
                "look-again rounds) starting from the TCP at",
            ):
                return out_(EXIT_REFUSED)
        capture = acquire(args, cals, backend, localizer, seams, say=print)
        result = localizer.locate(capture, parsed)
        print(f"perception: {result.status}: {result.message}")
        if args.scan and args.look_again > 0:  # a moving camera can look again, before any grasp
            result, capture, _ = look_again_scan(args, cals, backend, localizer, parsed, capture,
                                             result, seams)  # fmt: skip
            print(f"perception after looking again: {result.status}: {result.message}")
        if recorder is not None:
            recorder.log_capture(capture, target_masks=result.masks)
            recorder.log_perception(located_view(result), parsed.to_json())
        for line in describe(result.substitutions):  # before anything moves
            print(f"  {line}")
        if not result.found:
            return out_(EXIT_NOTHING)
        target, how = target_of(localizer, result, capture, cals, parsed)
        p_base = target.centroid_m
        print(
            f"centroid {np.round(result.centroid_m, 4).tolist()} in {result.frame!r} -> base "
            f"{np.round(p_base, 4).tolist()} m ({how}); grasp at "
            f"{np.round(target.grasp_point_m, 4).tolist()} m"
        )
        place = None
        if parsed.place is not None:  # pick and place: the reference, located the same way
            place = place_hook(localizer, capture, cals, parsed, target, config)
            if place is None:
                return out_(EXIT_NOTHING)
        q_start = np.asarray(backend.get_state().q_rad) if backend else parse_q(args.q_start)
        plan, cmds, trajs = plan_pick(target, q_start, config, place)
        lines = describe_plan(p_base, plan, cmds, trajs, q_start, config)
        if recorder is not None:
            recorder.log_plan(plan)
            if not args.execute:  # the planned motion, as it would run
                recorder.log_states(planned_states(trajs, q_start, config.safety.T_flange_tcp,
                                                   openings(cmds)))  # fmt: skip
        print("\n".join(["PLAN" + ("" if args.execute else " (dry run: nothing moves)")] + lines))
        out_dir = Path(args.out)
        out_dir.mkdir(parents=True, exist_ok=True)
        from manipulation.robot_plot import save_plan_picture

        pic = save_plan_picture(
            out_dir / "plan.png", capture, result, p_base, cmds, trajs, q_start, config, cals
        )
        (out_dir / "plan.json").write_text(
            json.dumps(
                {
                    "command": args.command,
                    "target_base_m": p_base.tolist(),
                    "frame_map": how,
                    "q_start_rad": q_start.tolist(),
                    "lines": lines,
                    "perception": result.to_json(),
                },
                indent=1,
                default=float,
            )
        )
        print(f"saved {pic} and {out_dir / 'plan.json'}")
        if not args.execute:
            print("DRY RUN: nothing moved (add --execute to move the robot)")
            return out_(EXIT_OK)
        if backend is None:
            backend = seams.connect(args.host)
            q_safe = q_now = np.asarray(backend.get_state().q_rad, float)
            if np.max(np.abs(q_now - q_start)) > 1e-6:  # plan again from where the arm really is
                plan, cmds, trajs = plan_pick(target, q_now, config, place)
                print(
                    "\n".join(
                        ["PLAN from the measured joints"]
                        + describe_plan(p_base, plan, cmds, trajs, q_now, config)
                    )
                )
        if not seams.confirm(p_base, args.host):
            return out_(EXIT_REFUSED)

        def perceive_again():
            with backend.idle():
                cap = acquire(args, cals, backend, localizer, seams, say=print)
                res = localizer.locate(cap, parsed)
            print(f"perception again: {res.status}: {res.message}")
            if not res.found:
                return None
            nonlocal capture
            capture = cap
            return target_of(localizer, res, cap, cals, parsed)[0]

        def confirm_retry(t) -> bool:
            q = np.asarray(backend.get_state().q_rad, float)
            plan, cmds, trajs = plan_pick(t, q, config)  # the grasp, checked; the place follows
            print("\n".join(["PLAN (retry)"] + describe_plan(t.centroid_m, plan, cmds, trajs,
                                                              q, config)))  # fmt: skip
            return seams.confirm(t.centroid_m, args.host, "retry: pick at")

        def place_for(t):
            if parsed.place is None:
                return None
            if t is first:
                return place
            hook = place_hook(localizer, capture, cals, parsed, t, config)
            if hook is None:
                from manipulation.place import PlaceError

                raise PlaceError("not_found", "the place reference is not found again")
            return hook

        first = target
        poller_rows = []

        def run(f):
            if recorder is None:
                return f()
            with StatePoller(backend) as poller:  # the arm's own state stream, while it moves
                res = f()
            poller_rows.extend(poller.rows)
            return res

        still.close()  # the pick's moves: the strict watchdog throughout
        ex = execute_pick(backend, target, config=config, q_safe_rad=q_safe,
                          place_for=place_for, perceive_again=perceive_again,
                          confirm_retry=confirm_retry, retries=args.retries, run=run)  # fmt: skip
        res = ex.last
        if recorder is not None:
            recorder.log_states(poller_rows)
            outcome = {"success": res.success, "stage": res.stage, "reason": res.reason,
                       "message": res.message, "attempts": len(ex.attempts),
                       "returned": ex.returned}  # fmt: skip
            recorder.log_outcome(outcome)
        return out_(EXIT_OK if res.success else EXIT_ROBOT, pick=res, execution=ex)
    except bad_input as e:
        print(f"error: {e}")
        return out_(EXIT_REFUSED)
    except (GraspError, SafetyViolation) as e:
        print(f"cannot plan the pick: {e}")
        return out_(EXIT_NOTHING, refusal=getattr(e, "reason", "unsafe"))
    except PlaceError as e:
        print(f"cannot place ({e.reason}): {e}; nothing moved")
        return out_(EXIT_NOTHING)
    except BackendError as e:
        print(f"robot error: {e}")
        return out_(EXIT_ROBOT)
    finally:
        with contextlib.suppress(BackendError):
            still.close()
        if backend is not None:
            backend.disconnect()
        if recorder is not None:
            recorder.close()
            print(f"rerun recording: {args.rerun}")
