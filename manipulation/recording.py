"""Rerun recordings of a pick: what the cameras saw, what perception chose, what the arm did.

``open_recording(path)`` gives a Recorder that writes one ``.rrd`` file (the optional
``rerun-sdk``, extra ``triangulang[rerun]``, imported only here and only when a recording is
asked for). Everything is logged in the robot base frame, entity paths named as in the code:

- ``world/base``: the base frame's axes;
- ``world/cameras/<name>``: the camera pose ``T_world_cam`` (OpenCV frame: x right, y down,
  z forward) and its pinhole K; under it ``image`` (rgb), ``depth`` [m] and ``masks/<kind>``
  (the chosen target's and, when given, the ground truth's masks as segmentation images);
- ``world/perception/``: ``target/points`` (the chosen instance's points), ``target/centroid``
  (the fused centroid), ``target/grasp_point`` (where the pick aimed, when it differs),
  ``target/extent`` (its box), ``neighbours/points``,
  ``candidates`` (every candidate instance's box, coloured by instance, the chosen one
  highlighted), ``references``; ``parse`` (the command's typed parse) and ``selection`` (the
  reason) as text;
- ``world/plan/{pregrasp,grasp,lift}``: the planned grasp frames, ``world/plan/opening_m``;
- ``world/robot/tcp`` (a frame per state), ``world/robot/tcp_path``, ``world/robot/links``
  (the arm as line segments from forward kinematics), ``robot/q_rad/<joint>`` and
  ``robot/gripper_opening_m`` as scalars; on the ``time_s`` timeline (the backend's clock);
- ``outcome``: success, failure code and errors, as text at the end.

With the capture, the recording carries its own layout (a Rerun blueprint): the 3D base frame
beside each camera's image with the target's mask over it, the outcome, the selection and the
parse as text, the joints and the gripper over time.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from manipulation.gripper import DEFAULT_GRIPPER
from manipulation.kinematics import JOINT_NAMES, fk, joint_frames

CANDIDATE_COLOURS = np.array(
    [[230, 159, 0], [86, 180, 233], [0, 158, 115], [240, 228, 66], [0, 114, 178],
     [213, 94, 0], [204, 121, 167], [150, 150, 150]], np.uint8,
)  # fmt: skip
CHOSEN_COLOUR = (255, 40, 40)


def _target_classes(rr):
    """A target mask's classes: 0 see-through, 1 the chosen object's colour, half opaque."""
    return rr.AnnotationContext([(0, "background", (0, 0, 0, 0)),
                                 (1, "target", (*CHOSEN_COLOUR, 140))])  # fmt: skip


class RecordingUnavailable(RuntimeError):
    """A recording was asked for but rerun-sdk is not installed (one-line reason)."""


def require_rerun():
    """The rerun module; RecordingUnavailable (one line) when rerun-sdk is not installed."""
    try:
        import rerun as rr
    except ImportError as e:
        raise RecordingUnavailable(
            "--rerun needs the optional rerun-sdk: pip install 'triangulang[rerun]'"
        ) from e
    return rr


class Recorder:
    """Logs one pick to ``path`` (an .rrd file). Methods take the project's own records."""

    def __init__(self, path: str | Path, name: str = "triangulang") -> None:
        rr = require_rerun()
        self.rr = rr
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = rr.RecordingStream(name)
        self.rec.save(str(self.path))
        self.rec.log("world/base", rr.TransformAxes3D(0.2), static=True)

    # ---- perception ------------------------------------------------------------------------
    def log_capture(self, capture, masks: dict | None = None, target_masks=None) -> None:
        """Every view of a perception Capture: pose, pinhole, image, depth; ``masks``: name ->
        (H, W) int instance ids (e.g. the ground truth); target_masks (N, H, W) bool: the
        chosen object's mask per view."""
        rr = self.rr
        for k, v in enumerate(capture.views):
            base = f"world/cameras/{v.name}"
            if v.T_world_cam is not None:
                T = np.asarray(v.T_world_cam, float)
                self.rec.log(base, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                             static=True)  # fmt: skip
            if v.K is not None:
                h, w = v.hw
                self.rec.log(base, rr.Pinhole(image_from_camera=np.asarray(v.K, float),
                                              resolution=[w, h]), static=True)  # fmt: skip
            self.rec.log(f"{base}/image", rr.Image(v.rgb), static=True)
            if v.depth_m is not None:
                self.rec.log(f"{base}/depth", rr.DepthImage(np.asarray(v.depth_m, np.float32),
                                                            meter=1.0), static=True)  # fmt: skip
            if masks is not None and v.name in masks:
                self.rec.log(f"{base}/masks/truth",
                             rr.SegmentationImage(np.asarray(masks[v.name], np.uint16)),
                             static=True)  # fmt: skip
            if target_masks is not None and k < len(target_masks):
                m = np.asarray(target_masks[k], np.uint8)
                self.rec.log(f"{base}/masks/target", _target_classes(rr), rr.SegmentationImage(m),
                             static=True)  # fmt: skip
        self.rec.send_blueprint(layout([v.name for v in capture.views]))

    def log_perception(self, perceived, parse_json: dict | None = None) -> None:
        """A Perceived-like answer (status, centroid_m, extent_m, points_m, obstacles_xy_m,
        detail with candidates / chosen_index / references / selection_reason)."""
        rr, rec = self.rr, self.rec
        p = "world/perception"
        if perceived.points_m is not None and len(perceived.points_m):
            rec.log(f"{p}/target/points", rr.Points3D(np.asarray(perceived.points_m),
                                                       colors=CHOSEN_COLOUR, radii=0.002),
                    static=True)  # fmt: skip
        obs = perceived.obstacles_xy_m
        if obs is not None and len(obs) and np.shape(obs)[1] == 3:
            rec.log(f"{p}/neighbours/points", rr.Points3D(np.asarray(obs), colors=(160, 160, 160),
                                                           radii=0.0015), static=True)  # fmt: skip
        c = perceived.centroid_m
        if c is not None:
            rec.log(f"{p}/target/centroid", rr.Points3D([np.asarray(c, float)],
                                                         colors=CHOSEN_COLOUR, radii=0.006),
                    static=True)  # fmt: skip
            if perceived.grasp_center_m is not None:
                rec.log(f"{p}/target/grasp_point",
                        rr.Points3D([np.asarray(perceived.grasp_center_m, float)],
                                    colors=(255, 255, 255), radii=0.005), static=True)  # fmt: skip
            if perceived.extent_m is not None:
                rec.log(f"{p}/target/extent", rr.Boxes3D(
                    centers=[np.asarray(perceived.centroid_m, float)],
                    sizes=[np.asarray(perceived.extent_m, float)], colors=CHOSEN_COLOUR),
                    static=True)  # fmt: skip
        detail = perceived.detail or {}
        for key in ("candidates", "references"):
            boxes = [b for b in detail.get(key) or [] if b.get("center_m") is not None]
            if not boxes:
                continue
            chosen = detail.get("chosen_index" if key == "candidates" else "reference_index")
            colours = [CHOSEN_COLOUR if i == chosen else tuple(CANDIDATE_COLOURS[i % 8])
                       for i in range(len(boxes))]  # fmt: skip
            rec.log(f"{p}/{key}", rr.Boxes3D(
                centers=[b["center_m"] for b in boxes], sizes=[b["extent_m"] for b in boxes],
                colors=colours, labels=[f"{key[:-1]} {i}" for i in range(len(boxes))]),
                static=True)  # fmt: skip
        text = {"status": perceived.status, "message": perceived.message,
                "selection": detail.get("selection_reason")}  # fmt: skip
        rec.log(f"{p}/selection", rr.TextDocument(json.dumps(text, indent=1)), static=True)
        if parse_json is not None:
            rec.log(f"{p}/parse", rr.TextDocument(json.dumps(parse_json, indent=1)), static=True)

    # ---- manipulation ----------------------------------------------------------------------
    def log_plan(self, plan) -> None:
        """A GraspPlan's pre-grasp, grasp and lift frames and its opening [m]."""
        rr = self.rr
        for name, T in (("pregrasp", plan.T_base_pregrasp), ("grasp", plan.T_base_grasp),
                        ("lift", plan.T_base_lift)):  # fmt: skip
            T = np.asarray(T, float)
            self.rec.log(f"world/plan/{name}",
                         rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]),
                         rr.TransformAxes3D(0.05), static=True)  # fmt: skip
        self.rec.log("world/plan/opening_m", rr.TextDocument(f"{plan.opening_m:.4f} m"),
                     static=True)  # fmt: skip

    def log_states(self, samples) -> None:
        """Robot states over time: rows with t_s, q_rad (6,), T_base_tcp (4, 4) and
        gripper_opening_m (the sim trace, or states read from RTDE), sent as columns (one
        batch per entity, not a log call per state: a long trace costs milliseconds)."""
        rr, rec = self.rr, self.rec
        if not samples:
            return
        t = np.array([float(s.t_s) for s in samples])
        q = np.array([np.asarray(s.q_rad, float) for s in samples])
        T = np.array([np.asarray(s.T_base_tcp, float) for s in samples])
        grip = np.array([float(s.gripper_opening_m) for s in samples])
        times = [rr.TimeColumn("time_s", duration=t)]
        rec.send_columns("world/robot/tcp", indexes=times,
                         columns=rr.Transform3D.columns(translation=T[:, :3, 3],
                                                        mat3x3=T[:, :3, :3]))  # fmt: skip
        links = joint_frames(q)[:, :, :3, 3]  # (N, 7, 3): base, then each joint frame
        rec.send_columns("world/robot/links", indexes=times,
                         columns=rr.LineStrips3D.columns(strips=list(links)).partition(
                             [1] * len(t)))  # fmt: skip
        for j, name in enumerate(JOINT_NAMES):
            rec.send_columns(f"robot/q_rad/{name}", indexes=times,
                             columns=rr.Scalars.columns(scalars=q[:, j]))  # fmt: skip
        rec.send_columns("robot/gripper_opening_m", indexes=times,
                         columns=rr.Scalars.columns(scalars=grip))  # fmt: skip
        rec.log("world/robot/links", rr.LineStrips3D.from_fields(colors=(80, 140, 220)),
                static=True)  # fmt: skip
        rec.log("world/robot/tcp_path", rr.LineStrips3D([T[:, :3, 3]], colors=(255, 255, 255)),
                static=True)  # fmt: skip

    def log_outcome(self, outcome: dict) -> None:
        text = json.dumps(outcome, indent=1, default=str)
        self.rec.log("outcome", self.rr.TextDocument(text), static=True)

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()

    def __enter__(self) -> Recorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


# the 3D view's eye: in front of the table, to the right of the arm and above it [m]
EYE_POSITION_M = (1.25, -0.7, 0.6)
EYE_TARGET_M = (0.6, 0.0, 0.05)


def layout(camera_names: list[str]):
    """A Rerun blueprint for one pick: the base frame in 3D (left, large: the camera frusta,
    perception's points and boxes, the plan, the arm; not the images and depth clouds, which
    would bury them), one 2D view per camera (image and the target's mask), the outcome /
    selection / parse as text and the robot's scalars over time."""
    import rerun.blueprint as rrb

    cams = [rrb.Spatial2DView(name=n, origin=f"world/cameras/{n}",
                              contents=["$origin/image", "$origin/masks/target"])
            for n in camera_names]  # fmt: skip
    hide = [f"- $origin/cameras/{n}/{sub}" for n in camera_names
            for sub in ("image", "depth", "masks/**")]  # fmt: skip
    space = rrb.Spatial3DView(
        name="base frame", origin="world", contents=["+ $origin/**", *hide],
        eye_controls=rrb.EyeControls3D(position=EYE_POSITION_M, look_target=EYE_TARGET_M,
                                       eye_up=(0.0, 0.0, 1.0)))  # fmt: skip
    text = rrb.Horizontal(
        rrb.TextDocumentView(name="outcome", origin="outcome"),
        rrb.TextDocumentView(name="selection", origin="world/perception/selection"),
        rrb.TextDocumentView(name="parse", origin="world/perception/parse"),
    )
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(space, text, row_shares=[3, 1]),
            rrb.Vertical(rrb.Grid(*cams), rrb.TimeSeriesView(name="joints [rad], gripper [m]",
                                                             origin="robot"),
                         row_shares=[3, 1]),
            column_shares=[3, 2]),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )  # fmt: skip


def open_recording(path: str | Path, name: str = "triangulang") -> Recorder:
    """A Recorder writing ``path``; raises RecordingUnavailable without rerun-sdk."""
    return Recorder(path, name)


def viewer_command(path: str | Path, display: bool) -> tuple[list[str] | None, str]:
    """(the command that opens ``path`` in a viewer, or None; what to tell the user). With a
    display: the native viewer; without one: how to serve it to a browser."""
    require_rerun()
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no such recording")
    exe = [sys.executable, "-m", "rerun"]
    if display:
        return [*exe, str(p)], f"opening {p} in the Rerun viewer"
    return None, (
        f"no display here: serve {p} to a browser with `{' '.join(exe)} --web-viewer {p}` "
        "(it prints the URL; forward the port over ssh), or copy the file to a machine with a "
        f"display and run `rerun {p.name}`"
    )


class StateRow(NamedTuple):
    """One robot state for ``Recorder.log_states``: t_s [s], q_rad (6,), T_base_tcp (4, 4),
    gripper_opening_m [m]."""

    t_s: float
    q_rad: np.ndarray
    T_base_tcp: np.ndarray
    gripper_opening_m: float


def planned_states(trajectories, q_start_rad, T_flange_tcp, openings_m) -> list[StateRow]:
    """The rows of a plan's sampled joint trajectories end to end (a dry run's motion), the
    gripper opening of each segment from ``openings_m`` (one per trajectory; None for a
    gripper command, drawn as 0.5 s standing still)."""
    rows, t0, q = [], 0.0, np.asarray(q_start_rad, float)
    for traj, opening in zip(trajectories, openings_m, strict=True):
        if traj is None:  # a gripper command: the arm holds still while the fingers move
            rows.append(StateRow(t0, q, fk(q, T_flange_tcp), float(opening)))
            t0 += 0.5
            continue
        for t, qk in zip(traj.t_s, traj.q_rad, strict=True):
            rows.append(StateRow(t0 + float(t), qk, fk(qk, T_flange_tcp), float(opening)))
        t0 += float(traj.t_s[-1]) + 1e-3
        q = traj.q_rad[-1]
    if not rows:
        rows.append(StateRow(0.0, q, fk(q, T_flange_tcp), float("nan")))
    return rows


class StatePoller:
    """Reads ``backend.get_arm_state()`` every period_s [s] on a thread while a pick runs (the
    RTDE state stream of a real arm), as StateRows on the poller's own clock."""

    def __init__(self, backend, period_s: float = 0.05) -> None:
        self.backend, self.period_s = backend, period_s
        self.rows: list[StateRow] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        t0 = time.monotonic()
        while not self._stop.is_set():
            try:
                s = self.backend.get_arm_state()
            except Exception:  # noqa: BLE001 - a lost state read ends the log, not the pick
                return
            self.rows.append(StateRow(time.monotonic() - t0, np.asarray(s.q_rad, float),
                                      np.asarray(s.T_base_tcp, float),
                                      float(s.gripper_opening_m)))  # fmt: skip
            self._stop.wait(self.period_s)

    def __enter__(self) -> StatePoller:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)


class Located(NamedTuple):
    """A perception LocateResult as ``Recorder.log_perception`` reads it."""

    status: str
    message: str
    centroid_m: np.ndarray | None
    extent_m: np.ndarray | None
    detail: dict
    points_m: np.ndarray | None = None
    obstacles_xy_m: np.ndarray | None = None
    grasp_center_m: np.ndarray | None = None


def located_view(result) -> Located:
    """The fields of a perception LocateResult the recording logs."""
    return Located(result.status, result.message, result.centroid_m, result.extent_m,
                   result.to_json())  # fmt: skip


def openings(staged_commands, start_opening_m: float = DEFAULT_GRIPPER.stroke_m) -> list[float]:
    """The gripper opening [m] during each (stage, command) of a pick's command list: the last
    GripperMove's opening (``start_opening_m`` before the first)."""
    out, now = [], start_opening_m
    for _, c in staged_commands:
        now = float(getattr(c, "opening_m", now))
        out.append(now)
    return out
