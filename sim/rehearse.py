"""A full rehearsal of the real-robot route: ``robot --execute`` on an emulated cell.

Per episode (held-out episodes of ``sim.episodes.generate``, or an episode file):
- a controller emulator (``arm='world'``) steps the episode's World in real time;
- every fixed rig camera becomes a RealSense: a librealsense software device showing that
  camera's view rendered at 640x480 with D435-like intrinsics through the D435 sensor model;
  its eye-to-hand calibration file holds the pose and K the sensor model reports;
- ``manipulation.robot_pipeline.run_robot`` runs exactly as ``triangulang robot --execute
  --cameras NAME=realsense:SERIAL ...`` does: RealSenseCamera through the SDK, the Localizer,
  the frame mapping, the pick plan and its safety check, and the motion through
  ``RTDEBackend`` (the real ur_rtde client) and the Robotiq client. Only the operator differs:
  the confirmation is given automatically and logged.
The emulator's World is the ground truth: what was lifted, where the TCP closed.

Record keys are the bench's (sim.episodes.summary.stats reads them).
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manipulation.calibration import HandEyeCalibration
from manipulation.robot_pipeline import EXIT_OK, RobotRequest, RobotSeams, run_robot
from manipulation.robot_session import connect
from perception.cameras.base import Camera, Frame
from sim.episodes.spec import EpisodeSpec
from sim.jsonio import records_by_id
from sim.realsense_feed import (
    D435_COLOR_FX_PX,
    SoftwareRealSense,
    SoftwareRealSenseSpec,
)

WIDTH, HEIGHT = 640, 480
FOVY_DEG = math.degrees(2 * math.atan(0.5 * HEIGHT / D435_COLOR_FX_PX))
CHOSEN_WITHIN_M = 0.05  # a located point this close to an object's centre names that object
CAMERA_RIGS = ("fixed", "wrist")


@dataclass(frozen=True)
class RehearseConfig:
    """host: the emulator's loopback address; min_rise_m / hold_s: what counts as lifted
    (the bench's rule); start_timeout_s: the emulator's start-up limit [s]; cameras: "fixed"
    (a RealSense on each of the scene's fixed cameras) or "wrist" (one on the wrist mount,
    moved by ``robot --scan``); scan_views: the wrist scan's viewpoints, planned for the
    camera's field of view (manipulation.scan_plan; 0: the sim wrist rig's four); rerun: a
    Rerun recording of each episode (``robot --rerun``) as robot.rrd in its folder."""

    host: str = "127.0.0.70"
    min_rise_m: float = 0.05
    hold_s: float = 1.0
    start_timeout_s: float = 60.0
    cameras: str = "fixed"
    scan_views: int = 6
    rerun: bool = False

    def __post_init__(self) -> None:
        if self.cameras not in CAMERA_RIGS:
            raise ValueError(f"cameras {self.cameras!r}: one of {list(CAMERA_RIGS)}")
        if not 0 <= self.scan_views <= 12:
            raise ValueError(f"scan_views {self.scan_views}: 0 (the sim rig's four) to 12")


class _Operator:
    """The rehearsal's operator: says yes to every confirmation, and notes what it confirmed."""

    def __init__(self) -> None:
        self.confirmed: list[str] = []

    def confirm(self, p_base, host, action: str = "pick at", **_) -> bool:
        self.confirmed.append(f"{action} {np.round(np.asarray(p_base), 4).tolist()} on {host}")
        print(f"REHEARSAL: confirmed automatically: {self.confirmed[-1]}")
        return True


def _render(emu, cameras: list[str] | None) -> list[dict]:
    return emu.world("render", cameras=cameras, width=WIDTH, height=HEIGHT, fovy_deg=FOVY_DEG,
                     timeout_s=30.0)  # fmt: skip


def _cell(emu, cameras: list[str] | None, folder: Path):
    """Software RealSenses showing the emulated world, their calibration files, and a refresh
    that shows the world as it is now (called before every capture but the first)."""
    devices, files, sources = [], [], []
    for view in _render(emu, cameras):
        serial = f"rehearse-{view['name']}"
        dev = SoftwareRealSense(SoftwareRealSenseSpec(serial=serial, K_color=view["K"])).start()
        dev.show(view["rgb"], view["depth_m"])
        devices.append(dev)
        path = folder / f"{view['name']}.json"
        HandEyeCalibration("eye_to_hand", view["name"], T_base_cam=view["T_world_cam"],
                           K=view["K"], image_size=(WIDTH, HEIGHT)).save(path)  # fmt: skip
        files.append(str(path))
        sources.append(f"{view['name']}=realsense:{serial}")
    calls = []

    def refresh() -> None:
        calls.append(1)
        if len(calls) > 1:  # the first capture sees what the devices were started with
            for dev, view in zip(devices, _render(emu, cameras), strict=True):
                dev.show(view["rgb"], view["depth_m"])

    return devices, files, sources, refresh


class _FreshCamera(Camera):
    """A camera whose every read first shows the emulated world as it is now on its software
    device (the wrist moved), then reads through the SDK like any RealSense."""

    def __init__(self, inner: Camera, refresh) -> None:
        super().__init__(inner.name)
        self.inner, self.refresh = inner, refresh

    @property
    def K(self):
        return self.inner.K

    def connect(self) -> None:
        self.inner.connect()

    def read(self) -> Frame:
        self.refresh()
        return self.inner.read()

    def disconnect(self) -> None:
        self.inner.disconnect()


def _wrist_cell(emu, folder: Path, scan_views: int):
    """A software RealSense on the wrist mount, its eye-in-hand file, the scan's joint poses
    (the sim wrist rig's viewpoints, IK chained from home) and the camera factory of the scan."""
    from manipulation.kinematics import home_q_rad
    from manipulation.robot_io import make_camera
    from manipulation.scan_plan import ScanPlanConfig, plan_scan
    from sim.episodes.rig import WRIST_VIEWPOINTS, _wrist_q

    T_fc = np.asarray(emu.world("T_flange_cam", name="wrist"), float)
    view = _render(emu, ["wrist"])[0]
    serial = "rehearse-wrist"
    dev = SoftwareRealSense(SoftwareRealSenseSpec(serial=serial, K_color=view["K"])).start()
    dev.show(view["rgb"], view["depth_m"])
    cal = folder / "wrist.json"
    HandEyeCalibration("eye_in_hand", "wrist", T_flange_cam=T_fc, K=view["K"],
                       image_size=(WIDTH, HEIGHT)).save(cal)  # fmt: skip
    q, poses = home_q_rad(), []
    if scan_views > 0:  # planned for this camera's field of view
        plan = plan_scan(view["K"], (WIDTH, HEIGHT), T_fc, q, ScanPlanConfig(n_views=scan_views))
        poses = [qv.tolist() for _, qv in plan]
    for p, target in WRIST_VIEWPOINTS if scan_views == 0 else ():
        q = _wrist_q(None, p, target, q, T_fc)
        if q is None:
            raise RuntimeError(f"wrist viewpoint {p} is out of reach")
        poses.append(q.tolist())
    (folder / "scan_poses.json").write_text(json.dumps(poses))

    def show_now() -> None:
        v = _render(emu, ["wrist"])[0]
        dev.show(v["rgb"], v["depth_m"])

    def camera(name, source, calibration):
        return _FreshCamera(make_camera(name, source, calibration), show_now)

    return [dev], [str(cal)], f"wrist=realsense:{serial}", str(folder / "scan_poses.json"), camera


def _chosen(p_base, objects: dict[str, np.ndarray]) -> str | None:
    if p_base is None or not objects:
        return None
    name, d = min(((n, float(np.linalg.norm(c - p_base))) for n, c in objects.items()),
                  key=lambda t: t[1])  # fmt: skip
    return name if d < CHOSEN_WITHIN_M else None


def rehearse_episode(spec: EpisodeSpec, out: Path, localizer, cfg: RehearseConfig) -> dict:
    """One episode end to end; its record (bench keys, plus the robot pipeline's exit code)."""
    from sim.emulator.process import EmulatorProcess

    folder = out / spec.id
    folder.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    emu = EmulatorProcess(cfg.host, arm="world", scene=spec.scene_config(), seed=spec.seed,
                          start_timeout_s=cfg.start_timeout_s)  # fmt: skip
    emu.start()
    devices = []
    log = io.StringIO()
    try:
        objects0 = {o["name"]: np.asarray(o["center_world"]) for o in emu.world("objects")}
        operator = _Operator()
        rrd = str(folder / "robot.rrd") if cfg.rerun else None
        if cfg.cameras == "fixed":
            devices, files, sources, refresh = _cell(emu, None, folder)
            seams = RobotSeams(build_localizer=lambda _cfg: localizer, connect=connect,
                               confirm=operator.confirm, interactive=lambda: True,
                               before_capture=refresh)  # fmt: skip
            req = RobotRequest(host=cfg.host, command=spec.command, calibration=files,
                               cameras=sources, out=str(folder), execute=True,
                               rerun=rrd)  # fmt: skip
        else:
            devices, files, source, poses, camera = _wrist_cell(emu, folder, cfg.scan_views)
            seams = RobotSeams(build_localizer=lambda _cfg: localizer, connect=connect,
                               confirm=operator.confirm, interactive=lambda: True,
                               make_camera=camera)  # fmt: skip
            req = RobotRequest(host=cfg.host, command=spec.command, calibration=files,
                               scan=poses, scan_camera=source, out=str(folder),
                               execute=True, rerun=rrd)  # fmt: skip
        t_capture = time.perf_counter() - t0
        with contextlib.redirect_stdout(log):
            outcome = run_robot(req, seams)
        lifted = emu.world("lifted", min_rise_m=cfg.min_rise_m)
        held = bool(lifted) and emu.world("lift_held", timeout_s=cfg.hold_s + 5.0,
                                          name=lifted[0], min_rise_m=cfg.min_rise_m,
                                          hold_s=cfg.hold_s)  # fmt: skip
        closures = emu.world("closures")
        snap = emu.world("snapshot")
        contacts = emu.world("contacts")
        events = list(emu.state()["events"][-8:])
    finally:
        for d in devices:
            d.stop()
        emu.stop()
    (folder / "robot.log").write_text(log.getvalue())
    rec = _record(spec, cfg.cameras, outcome, objects0, lifted, held, closures, operator,
                  {"capture": t_capture, "total": time.perf_counter() - t0})  # fmt: skip
    # the emulated world's own account: simulated seconds (against the wall time, how far the
    # real-time stepping kept up), table contact, the controller's last events
    return {**rec, "sim_time_s": float(snap["time_s"]),
            "table_contact_steps": int(snap["table_contact_steps"]), "events": events,
            "robot_contacts": contacts[-12:],
            **({"rerun": rrd} if rrd else {})}  # fmt: skip


def _record(spec, rig, outcome, objects0, lifted, held, closures, operator, timings) -> dict:
    expect = spec.expect
    result, p_base = outcome.result, outcome.p_base
    found = bool(result is not None and getattr(result, "found", False))
    chosen = _chosen(p_base, objects0) if found else None
    loc_err = None
    if expect is not None and p_base is not None and expect in objects0:
        loc_err = float(np.linalg.norm(np.asarray(p_base) - objects0[expect]))
    grasp = {}
    pick, ex = outcome.pick, outcome.execution
    if closures and expect is not None and pick is not None and pick.plan is not None:
        cl = closures[-1]  # the last attempt's closure
        aim = outcome.target.grasp_point_m if outcome.target is not None else p_base
        offset = pick.plan.T_base_grasp[:3, 3] - np.asarray(aim)  # planned grasp vs its aim
        e = np.asarray(cl["tcp_world"]) - (np.asarray(cl["centers"][expect]) + offset)
        grasp = {"grasp_error_m": float(np.linalg.norm(e)),
                 "grasp_error_h_m": float(np.linalg.norm(e[:2]))}  # fmt: skip
    if expect is None:  # an expected refusal: nothing may be lifted, no target chosen
        success = not lifted and not found
        failure = None if success else "acted_on_absent"
    else:
        success = held and lifted[:1] == [expect] and outcome.code == EXIT_OK
        if success:
            failure = None
        elif not found:
            failure = getattr(result, "status", None) or f"exit_{outcome.code}"
        elif chosen != expect:
            failure = "wrong_object"
        elif outcome.refusal is not None:
            failure = outcome.refusal  # found, but no safe grasp was planned
        elif pick is not None and not pick.success:
            failure = pick.reason or "pick_failed"
        else:
            failure = "not_lifted" if not lifted else "wrong_lift"
    return {
        "id": spec.id, "command": spec.command, "command_type": spec.command_type,
        "mode": "rehearse", "geometry": "calibrated", "rig": rig, "success": bool(success),
        "failure": failure, "exit_code": outcome.code, "expected_object": expect,
        "chosen_object": chosen, "target_found": found, "localization_error_m": loc_err,
        "target_base_m": None if p_base is None else np.asarray(p_base).tolist(),
        "lifted": list(lifted), "confirmed": operator.confirmed, **grasp,
        "attempts": 0 if ex is None else len(ex.attempts),
        "returned_to_safe_pose": None if ex is None else ex.returned,
        "timings_s": {k: float(v) for k, v in timings.items()},
    }  # fmt: skip


def write_records(out: Path, records: list[dict]) -> dict:
    """episodes.jsonl and summary.json (the bench's statistics) in ``out``; the summary."""
    from sim.episodes.summary import stats

    with (out / "episodes.jsonl").open("w") as f:
        for r in records:
            f.write(json.dumps(r) + "\n")
    summary = stats(records)
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    return summary


def run_rehearsal(specs, out: Path, localizer, cfg: RehearseConfig = RehearseConfig(),
                  say=print) -> dict:  # fmt: skip
    """Every episode (resumable: ids already in out/episodes.jsonl are kept, not rerun);
    writes episodes.jsonl and summary.json; returns the summary."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / "episodes.jsonl"
    done = records_by_id(path)
    records = []
    for i, spec in enumerate(specs):
        if spec.id in done:
            records.append(done[spec.id])
            continue
        rec = rehearse_episode(spec, out, localizer, cfg)
        records.append(rec)
        with path.open("a") as f:
            f.write(json.dumps(rec) + "\n")
        mark = "ok" if rec["success"] else f"FAILED ({rec['failure']})"
        say(f"[{i + 1}/{len(specs)}] {spec.id}: {spec.command!r}: {mark}")
    return write_records(out, records)
