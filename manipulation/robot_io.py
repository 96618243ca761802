"""Inputs of the robot pipeline: calibration files, captures, and perception's frame -> base.

Frames: "base" is the robot base frame; "world" equals it by the project convention; a
"cam:<view>" frame (pose-free geometry) is placed through that view's calibration: eye-to-hand
gives ``T_base_cam``; eye-in-hand needs the joints of the shot (``capture.meta["q_rad"]``, as
``manipulation.wrist_scan`` records them) for ``fk_flange(q) @ T_flange_cam``.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from manipulation.calibration import HandEyeCalibration
from manipulation.kinematics import fk_flange
from manipulation.robot_body import body_capsules
from perception.cameras import (
    Camera,
    CameraIntrinsics,
    OpenCVCamera,
    RealSenseCamera,
    RealSenseConfig,
    capture_from_cameras,
)
from perception.capture import Capture, View


class PipelineError(ValueError):
    """Bad input to the robot pipeline (frames, calibrations, capture)."""


def load_calibrations(paths: list[str]) -> dict[str, HandEyeCalibration]:
    cals: dict[str, HandEyeCalibration] = {}
    for p in paths:
        c = HandEyeCalibration.load(p)
        if c.camera in cals:
            raise PipelineError(f"two calibration files for camera {c.camera!r}")
        cals[c.camera] = c
    return cals


def _camera_of(view_name: str, cals: dict[str, HandEyeCalibration]) -> HandEyeCalibration | None:
    """The calibration of a view: exact name, or '<camera>_<i>' (wrist-scan views)."""
    if view_name in cals:
        return cals[view_name]
    stem = view_name.rsplit("_", 1)[0]
    return cals.get(stem) if stem != view_name else None


def _q_of_view(capture: Capture, index: int) -> np.ndarray | None:
    q = capture.meta.get("q_rad")
    if isinstance(q, list) and index < len(q):
        return np.asarray(q[index], dtype=float)
    return None


def apply_calibrations(capture: Capture, cals: dict[str, HandEyeCalibration]) -> Capture:
    """Fill missing K and T_world_cam of views from their calibration (frame becomes "base").

    Views that already carry poses keep them; their frame must then be "base" or "world"
    (world = robot base frame by the project convention). A view whose joints were recorded
    (``meta["q_rad"]``) and that has no keep-out gets the arm's body at them."""
    views, filled = [], False
    for i, v in enumerate(capture.views):
        cal = _camera_of(v.name, cals)
        K, T = v.K, v.T_world_cam
        if cal is not None and K is None and cal.K is not None:
            K = cal.K
        if cal is not None and T is None:
            if cal.mode == "eye_to_hand":
                T = cal.T_base_cam
            elif _q_of_view(capture, i) is not None:
                T = cal.T_base_cam_at(fk_flange(_q_of_view(capture, i)))
            filled = filled or T is not None
        views.append(View(v.name, v.rgb, v.depth_m, K, T, v.keep_out))
    if filled and capture.frame not in ("base", "world"):
        if any(v.T_world_cam is not None for v in capture.views):
            raise PipelineError(
                f"capture mixes poses in frame {capture.frame!r} with calibrated base-frame poses"
            )
    frame = "base" if filled and capture.frame not in ("base", "world") else capture.frame
    if frame in ("base", "world"):  # the body's capsules are in the base frame
        qs = [_q_of_view(capture, i) for i in range(len(views))]
        views = [
            v if v.keep_out or q is None else dataclasses.replace(v, keep_out=body_capsules(q))
            for v, q in zip(views, qs, strict=True)
        ]
    return Capture(tuple(views), frame, dict(capture.meta))


def T_base_frame(
    frame: str, capture: Capture, cals: dict[str, HandEyeCalibration]
) -> tuple[np.ndarray, str]:
    """(T_base_frame (4, 4), how) for perception's frame: "base"/"world" (world = base by
    convention) unchanged; "cam:<view>" through that view's pose where the capture holds it in
    the base frame (what perception was given), else through its calibration (eye-to-hand, or
    eye-in-hand with the view's joints in capture.meta["q_rad"]). The sim's episodes and the
    robot map frames here alike."""
    if frame in ("base", "world"):
        return np.eye(4), f"frame {frame!r} is the robot base frame"
    if frame.startswith("cam:"):
        name = frame[4:]
        if name not in capture.names:
            raise PipelineError(f"result frame {frame!r} names no view of the capture")
        view = capture.views[capture.names.index(name)]
        if view.T_world_cam is not None and capture.frame in ("base", "world"):
            return np.asarray(view.T_world_cam, float), f"the pose of view {name!r}"
        cal = _camera_of(name, cals)
        if cal is None:
            raise PipelineError(f"no calibration for camera {name!r}; files cover {sorted(cals)}")
        if cal.mode == "eye_to_hand":
            T = cal.T_base_cam
        else:
            q = _q_of_view(capture, capture.names.index(name))
            if q is None:
                raise PipelineError(
                    f"view {name!r} is from a wrist camera but the capture holds "
                    "no joints (meta q_rad) to place it"
                )
            T = cal.T_base_cam_at(fk_flange(q))
        return np.asarray(T, float), f"{cal.mode} calibration of {name!r}"
    raise PipelineError(
        f"cannot map frame {frame!r} to the base frame; expected base, world, or cam:<view>"
    )


def to_base_frame(
    p_m: np.ndarray, frame: str, capture: Capture, cals: dict[str, HandEyeCalibration]
) -> tuple[np.ndarray, np.ndarray, str]:
    """(p_base (3,), R_base_frame (3, 3), how) for a point p_m given in perception's frame
    (see T_base_frame)."""
    T, how = T_base_frame(frame, capture, cals)
    p = np.asarray(p_m, dtype=float)
    return T[:3, :3] @ p + T[:3, 3], T[:3, :3], how


def split_source(item: str) -> tuple[str, int | str]:
    """'NAME=SOURCE' -> (name, source): a device index, a URL/path, or 'realsense[:SERIAL]'."""
    name, sep, source = item.partition("=")
    if not sep or not name or not source:
        raise PipelineError(
            f"camera {item!r}: expected NAME=SOURCE (device index, URL, or realsense:SERIAL)"
        )
    return name, OpenCVCamera.parse_source(source)


def is_realsense(source: int | str) -> bool:
    return isinstance(source, str) and (source == "realsense" or source.startswith("realsense:"))


def make_camera(name: str, source: int | str, cal: HandEyeCalibration | None) -> Camera:
    """The camera of one NAME=SOURCE: a RealSense (colour + aligned depth, the device's own
    intrinsics, at the calibration's image size) or an OpenCV source (colour only; needs the
    calibration's intrinsics)."""
    if is_realsense(source):
        serial = str(source).partition(":")[2] or None
        w, h = cal.image_size if cal is not None and cal.image_size else (640, 480)
        return RealSenseCamera(name, RealSenseConfig(serial=serial, width=w, height=h))
    if cal is None or cal.K is None:
        raise PipelineError(f"camera {name!r} has no calibration file with intrinsics (K)")
    return live_camera(name, source, CameraIntrinsics(cal.K, cal.dist, cal.image_size))


def live_camera(name: str, source: int | str, intrinsics):
    """An OpenCVCamera; devices and streams drop frames (warm-up, stale buffers), files don't."""

    live = isinstance(source, int) or "://" in source
    n = (5, 2) if live else (0, 0)
    return OpenCVCamera(name, source, intrinsics, warmup_frames=n[0], flush_frames=n[1])


def check_intrinsics(cam: Camera, cal: HandEyeCalibration | None, rel_tol: float = 0.02) -> None:
    """A connected camera's own K against its calibration file's K: a file made with another
    camera (or another resolution) is refused. rel_tol: allowed relative difference of fx, fy,
    cx, cy (factory and chessboard intrinsics of one camera agree to ~1%)."""
    if cal is None or cal.K is None or cam.K is None:
        return
    a, b = np.asarray(cam.K, float), np.asarray(cal.K, float)
    pairs = ((a[0, 0], b[0, 0]), (a[1, 1], b[1, 1]), (a[0, 2], b[0, 2]), (a[1, 2], b[1, 2]))
    worst = max(abs(x - y) / max(abs(y), 1.0) for x, y in pairs)
    if worst > rel_tol:
        serial = getattr(cam, "serial", None)
        raise PipelineError(
            f"camera {cam.name!r}{f' ({serial})' if serial else ''}: its intrinsics (fx "
            f"{a[0, 0]:.1f}, cx {a[0, 2]:.1f}) do not match calibration file's (fx {b[0, 0]:.1f}, "
            f"cx {b[0, 2]:.1f}): a file from another camera or resolution?"
        )


def cameras_from_arg(items: list[str], cals: dict[str, HandEyeCalibration]) -> list[Camera]:
    """The cameras of NAME=SOURCE items, each covered by a calibration file (checked here,
    before anything opens)."""
    cams = []
    for item in items:
        name, source = split_source(item)
        if name not in cals:
            raise PipelineError(f"camera {name!r} has no calibration file; files: {sorted(cals)}")
        cams.append(make_camera(name, source, cals[name]))
    return cams


def colour_only(items: list[str]) -> list[str]:
    """Names of the NAME=SOURCE cameras that deliver no depth (every non-RealSense source)."""
    return [n for n, s in (split_source(i) for i in items) if not is_realsense(s)]


def capture_from_cameras_arg(items: list[str], cals: dict[str, HandEyeCalibration]) -> Capture:
    """One shot of every camera into a base-frame capture (eye-to-hand poses filled)."""
    cams = cameras_from_arg(items, cals)
    poses = {c.name: cals[c.name].T_base_cam for c in cams if cals[c.name].mode == "eye_to_hand"}
    opened = []
    try:
        for c in cams:
            c.connect()
            opened.append(c)
            check_intrinsics(c, cals[c.name])
        return capture_from_cameras(cams, poses, frame="base")
    finally:
        for c in opened:
            c.disconnect()
