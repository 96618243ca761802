"""One episode: build the scene, capture, perceive, map to the base frame, plan, check, execute
on the SimBackend, verify with ground truth, score and write ``episode.json`` / ``report.png``.

Definitions (the record's keys):
- ``chosen_object``: the object the predicted centroid lands on: the one whose true world AABB,
  grown by ``EpisodeConfig.chosen_margin_m``, contains it (nearest true centre among several);
  null when perception found nothing or the centroid is on no object.
- ``localization_error_m``: |predicted centroid - true centre of the expected object| at
  capture time (``_h_m``: horizontal part; ``_view_m``: the paper's chosen-view centroid).
- ``grasp_error_m``: at gripper closure, |TCP - (true centre + planned grasp offset)|: the
  grasp point the plan would have used had perception been exact (the offset is zero in plan
  view for body grasps, the rim radius for rim grasps), i.e. localization plus control error;
  ``grasp_error_h_m`` its horizontal part. ``tcp_to_center_m``: plain TCP-to-centre distances.
- ``failure``: null or one of spec.FAILURES, or ``error`` (a crash, with its message).
  Refusals happen before any motion toward the target: perception not found / ambiguous, a
  target off the table (``unsafe``), grasp planning or the safety check (``unreachable`` /
  ``unsafe``). ``wrong_object``: the robot lifted another object than expected, or closed the
  gripper at a centroid that is on another object or on none (chosen_object != expected).
- success: expected object lifted >= ``min_rise_m`` and held ``hold_s``; for expect = null:
  the expected failure (not_found unless the spec says otherwise) and the gripper never closed.
"""

from __future__ import annotations

import json
import math
import time
import traceback
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manipulation.pick import pick
from perception.geometry.base import GeometryError
from perception.language.parse import NotUnderstood
from sim.backend import SimBackend
from sim.episodes.grounding import chosen_object, ground, visible_objects
from sim.episodes.perception_modes import Observation
from sim.episodes.report import write_report
from sim.episodes.rig import RIGS, RigError, capture_fixed, capture_wrist
from sim.episodes.spec import EpisodeSpec, infer_command_type
from sim.jsonio import json_default
from sim.world import World

TABLE_MARGIN_M = 0.02
MAX_OBJECT_EXTENT_M = 0.30  # plan-view size of the largest graspable object, with margin [m]
CLOSE_OPENING_M = 1e-3  # a gripper command at most this wide [m] is a closure


@dataclass(frozen=True)
class EpisodeConfig:
    """rig: fixed | wrist; hold_s: ground-truth hold check after the lift [s]; min_rise_m: lift
    needed [m]; chosen_margin_m: AABB growth for chosen_object [m]; max_target_height_m: a
    target centre above this is refused [m]; auto_expect: take the expected object from the
    ground-truth grounding of the command (ad-hoc commands); report: write report.png."""

    rig: str = "fixed"
    hold_s: float = 1.0
    min_rise_m: float = 0.05
    chosen_margin_m: float = 0.02
    max_target_height_m: float = 0.35
    auto_expect: bool = False
    report: bool = True

    def __post_init__(self) -> None:
        if self.rig not in RIGS:
            raise ValueError(f"EpisodeConfig.rig {self.rig!r}; allowed: {list(RIGS)}")
        for name in ("hold_s", "min_rise_m", "chosen_margin_m", "max_target_height_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"EpisodeConfig.{name} must be finite >= 0, got {v}")


def _vec(x):
    return None if x is None else [float(v) for v in np.asarray(x).ravel()]


def probe_backend(world):
    """A SimBackend that records the TCP and every object's centre when the gripper is told to
    close (pick closes to 0; the pre-grasp "open" to the planned width is not a closure)."""

    class ProbeBackend(SimBackend):
        closures: list = []

        def set_gripper(self, opening_m, speed_m_s=0.1, force_n=60.0):
            if opening_m <= CLOSE_OPENING_M:
                self.closures.append(
                    {
                        "tcp": self.world.T_world_tcp()[:3, 3].copy(),
                        "centers": {
                            s.name: s.center_world.copy() for s in self.world.object_states()
                        },
                    }
                )
            return super().set_gripper(opening_m, speed_m_s, force_n)

    b = ProbeBackend(world)
    b.closures = []
    return b


def _failure_from_pick(reason: str | None, message: str) -> str:
    if reason == "unreachable":
        return "unreachable"
    if reason in ("unsafe", "not_connected") or (reason == "backend_fault" and "table" in message):
        return "unsafe"  # refused by the envelope, or the arm touched the table (halted)
    return "grasp_failed"  # too_wide / too_flat / too_small / bad_input / grasp_failed / dropped


def target_check(c: np.ndarray, world, cfg: EpisodeConfig) -> tuple[str, str] | None:
    """Refuse a target that is not on the table top (no motion toward it)."""
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        return "unsafe", f"target {c.tolist()} is not a finite 3D point"
    t = world.config.table
    lo = np.array(t.center_xy_m) - np.array(t.size_xy_m) / 2 + TABLE_MARGIN_M
    hi = np.array(t.center_xy_m) + np.array(t.size_xy_m) / 2 - TABLE_MARGIN_M
    if np.any(c[:2] < lo) or np.any(c[:2] > hi):
        return "unreachable", (
            f"target at {np.round(c, 3).tolist()} m is off the table top "
            f"(x {np.round([lo[0], hi[0]], 3).tolist()}, y {np.round([lo[1], hi[1]], 3).tolist()})"
        )
    if not -0.03 <= c[2] <= cfg.max_target_height_m:
        return "unsafe", (
            f"target height {c[2]:.3f} m is not that of an object on the table "
            f"([-0.03, {cfg.max_target_height_m}] m)"
        )
    return None


def _extent_check(extent_m) -> tuple[str, str] | None:
    """Refuse a perceived object larger than anything graspable (a mask that bled over the
    table would otherwise send the fingers to a far-away 'rim')."""
    if extent_m is None:
        return None
    w = float(np.max(np.asarray(extent_m, float)[:2]))
    if not w <= MAX_OBJECT_EXTENT_M:
        return "unsafe", (
            f"the perceived object is {w:.3f} m across, more than any graspable object "
            f"({MAX_OBJECT_EXTENT_M} m): refusing to plan a grasp"
        )
    return None


def run_episode(
    spec: EpisodeSpec,
    perception,
    config: EpisodeConfig = EpisodeConfig(),
    out_dir: str | Path | None = None,
) -> dict:
    """Run one episode with a perception mode object (sim.episodes.perception_modes); returns
    the record (also written to out_dir/episode.json, with out_dir/report.png)."""
    t_start = time.perf_counter()
    rec: dict = {
        "id": spec.id,
        "command": spec.command,
        "mode": perception.name,
        "geometry": perception.geometry,
        "weights": perception.weights,
        "rig": config.rig,
    }
    try:
        data = _run(spec, perception, config, rec, t_start)
    except Exception as e:  # a crash is this episode's failure, never the bench's
        rec.update(
            success=False,
            failure="error",
            failure_message=f"{type(e).__name__}: {e}",
            traceback=traceback.format_exc(limit=8),
        )
        rec.setdefault("target_found", False)
        data = None
    rec.setdefault("timings_s", {})["total"] = time.perf_counter() - t_start
    for k in ("chosen_object", "expected_object", "localization_error_m", "grasp_error_m"):
        rec.setdefault(k, None)
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        (out / "episode.json").write_text(json.dumps(rec, indent=1, default=json_default))
        if config.report and data is not None:
            write_report(out / "report.png", rec, data)
            rec["report"] = str(out / "report.png")
    return rec


def _run(spec: EpisodeSpec, perception, cfg: EpisodeConfig, rec: dict, t_start: float) -> dict:
    timings = rec.setdefault("timings_s", {})
    rec.update(expected_object=spec.expect, expected_failure=spec.expected_failure)
    t0 = time.perf_counter()
    try:  # parsed once, before anything is built or moved; the parse goes down to perception
        parsed = perception.understand(spec.command)
        rec["parse"] = parsed.to_json()
    except NotUnderstood as e:
        rec["parse"] = {"refusal": e.to_json()}
        timings["parse"] = time.perf_counter() - t0
        return _not_understood(rec, spec, cfg, e)
    timings["parse"] = time.perf_counter() - t0
    world = World(spec.scene_config(), seed=spec.seed)
    backend = tcp0 = None
    try:
        backend = probe_backend(world)
        backend.connect()
        rec["scene"] = {
            "name": world.config.name,
            "base": spec.scene_base,
            "seed": spec.seed,
            "objects": [o.name for o in world.objects],
        }
        t0 = time.perf_counter()
        try:
            sc = capture_fixed(world) if cfg.rig == "fixed" else capture_wrist(world, backend)
        except RigError as e:
            timings["capture"] = time.perf_counter() - t0
            return _refuse(rec, spec, "unsafe", f"capture: {e}", None)
        timings["capture"] = time.perf_counter() - t0
        states = world.object_states()
        by_name = {s.name: s for s in states}
        obs = Observation(sc.capture, sc.masks, sc.id_to_name, states)
        expect, exp_fail = spec.expect, spec.expected_failure
        if cfg.auto_expect:
            g = ground(parsed, states, visible_objects(sc.masks, sc.id_to_name))
            expect = g.name if g.status == "found" else None
            exp_fail = None if expect is not None else g.status
            rec["expected_reason"] = g.reason
        rec.update(
            expected_object=expect,
            expected_failure=exp_fail,
            command_type=spec.command_type or infer_command_type(spec.command, expect, exp_fail),
        )
        data = {"capture": sc, "states": states, "perceived": None, "closure": None, "plan": None}
        backend.clear_trace()
        tcp0 = world.T_world_tcp()[:3, 3].copy()
        t0 = time.perf_counter()
        try:
            p = perception.locate(obs, parsed)
        except GeometryError as e:  # e.g. pose-free views that do not overlap: nothing located
            timings["perception"] = time.perf_counter() - t0
            return _refuse(rec, spec, "not_found", f"perception geometry: {e}", data)
        timings["perception"] = time.perf_counter() - t0
        timings["perception_stages"] = {k: float(v) for k, v in p.timings_s.items()}
        data["perceived"] = p
        rec["perception"] = {"status": p.status, "message": p.message, "detail": p.detail}
        rec["predicted"] = {
            "centroid_m": _vec(p.centroid_m),
            "centroid_view_m": _vec(p.centroid_view_m),
            "extent_m": _vec(p.extent_m),
        }
        rec["target_found"] = p.status == "found"
        rec["chosen_object"] = chosen_object(p.centroid_m, states, cfg.chosen_margin_m)
        if expect is not None and p.centroid_m is not None:
            d = np.asarray(p.centroid_m) - by_name[expect].center_world
            rec["localization_error_m"] = float(np.linalg.norm(d))
            rec["localization_error_h_m"] = float(np.linalg.norm(d[:2]))
            if p.centroid_view_m is not None:
                dv = np.asarray(p.centroid_view_m) - by_name[expect].center_world
                rec["localization_error_view_m"] = float(np.linalg.norm(dv))
        if expect is not None and p.masks is not None:
            rec["mask_iou"] = _mask_iou(p.masks, sc, expect)
        if p.status != "found":
            return _refuse(rec, spec, p.status, p.message, data)
        c = np.asarray(p.centroid_m if p.grasp_center_m is None else p.grasp_center_m, float)
        rec["grasp_target_m"] = _vec(c)
        bad = target_check(c, world, cfg) or _extent_check(p.extent_m)
        if bad is not None:
            return _refuse(rec, spec, bad[0], bad[1], data)
        return _pick_and_verify(rec, spec, cfg, world, backend, p, c, by_name, expect, data)
    finally:
        if backend is not None and tcp0 is not None:  # motion after the capture, measured
            travel = [float(np.linalg.norm(s.T_base_tcp[:3, 3] - tcp0)) for s in backend.trace]
            rec["motion"] = {
                "trace_samples": len(backend.trace),
                "tcp_travel_m": max(travel, default=0.0),
                "gripper_closures": len(backend.closures),
            }
        world.close()


def _not_understood(rec: dict, spec, cfg: EpisodeConfig, err) -> None:
    """A command that was not understood: no scene is built, no camera moves, nothing moves."""
    if cfg.auto_expect:  # an ad-hoc command: refusing it is the right outcome
        rec.update(expected_object=None, expected_failure="not_understood")
        rec["expected_reason"] = str(err)
    rec["command_type"] = spec.command_type or infer_command_type(
        spec.command, rec["expected_object"], rec["expected_failure"]
    )
    rec["scene"] = {"base": spec.scene_base, "seed": spec.seed}
    rec["motion"] = {"trace_samples": 0, "tcp_travel_m": 0.0, "gripper_closures": 0}
    return _refuse(rec, spec, "not_understood", str(err), None)


def _refuse(rec: dict, spec, failure: str, message: str, data) -> dict | None:
    """No motion toward any target: the episode ends here."""
    exp_fail = rec.get("expected_failure", spec.expected_failure)
    rec.update(
        failure=failure,
        failure_message=message,
        gripper_closed=False,
        pick=None,
        success=rec.get("expected_object") is None and failure == exp_fail,
    )
    rec.setdefault("target_found", False)
    rec.setdefault("timings_s", {}).update(planning=0.0, execution=0.0)
    rec.setdefault("timings_s", {}).setdefault("perception", 0.0)
    return data


def _pick_and_verify(rec, spec, cfg, world, backend, p, c, by_name, expect, data) -> dict:
    timings = rec["timings_s"]
    kw = {
        "extent_m": None if p.extent_m is None else tuple(float(v) for v in p.extent_m),
        "principal_axis_xy": p.principal_axis_xy,
        "class_hint": p.class_hint,
        "obstacles_xy_m": p.obstacles_xy_m,
        "object_points_m": p.points_m,
    }
    if (
        kw["extent_m"] is not None
        and kw["principal_axis_xy"] is None
        and kw["object_points_m"] is None
    ):
        kw["extent_m"] = None  # an axis-free extent is not a grasp frame
    res = pick(c, backend, **kw)
    data["plan"] = res.plan
    st = res.timings_s
    timings["planning"] = st.get("plan", 0.0) + st.get("check", 0.0)
    execution = sum(v for k, v in st.items() if k not in ("plan", "check"))
    closed = bool(backend.closures)
    rec["gripper_closed"] = closed
    rec["pick"] = {
        "success": res.success,
        "stage": res.stage,
        "reason": res.reason,
        "message": res.message,
        "grasp_mode": None if res.plan is None else res.plan.source,
        "opening_m": res.gripper_opening_m,
        "object_detected": res.object_detected,
    }
    if closed and res.plan is not None:
        cl = backend.closures[0]
        data["closure"] = cl
        if expect is not None:
            offset = res.plan.T_base_grasp[:3, 3] - c  # planned grasp point relative to the target
            e = cl["tcp"] - (cl["centers"][expect] + offset)
            rec["grasp_error_m"] = float(np.linalg.norm(e))
            rec["grasp_error_h_m"] = float(np.linalg.norm(e[:2]))
            d = cl["tcp"] - cl["centers"][expect]
            rec["tcp_to_center_m"] = {
                "3d": float(np.linalg.norm(d)),
                "horizontal": float(np.linalg.norm(d[:2])),
            }
    t0 = time.perf_counter()
    lifted = [n for n in by_name if world.is_lifted(n, cfg.min_rise_m)] if res.success else []
    held = bool(lifted) and world.check_lift_held(lifted[0], cfg.min_rise_m, cfg.hold_s)
    execution += time.perf_counter() - t0
    timings["execution"] = execution
    rec["lifted_object"] = lifted[0] if lifted else None
    rec["held"] = held
    went_for = rec["chosen_object"]
    if lifted and lifted[0] != expect:
        failure, msg = "wrong_object", f"lifted {lifted[0]!r}, expected {expect!r}"
    elif lifted and held:
        failure, msg = None, f"picked {expect!r}"
    elif closed and went_for != expect:  # the grasp went for another object, or for no object
        where = "no object" if went_for is None else repr(went_for)
        failure, msg = "wrong_object", f"the grasp went for {where}, expected {expect!r}"
    elif not res.success:
        failure, msg = _failure_from_pick(res.reason, res.message), f"pick: {res.message}"
    elif not held:
        failure, msg = (
            "grasp_failed",
            f"{expect!r} was not lifted {cfg.min_rise_m} m and held {cfg.hold_s} s",
        )
    else:
        failure, msg = None, f"picked {expect!r}"
    exp_fail = rec.get("expected_failure")
    success = failure is None if expect is not None else (failure == exp_fail and not closed)
    rec.update(failure=failure, failure_message=msg, success=bool(success))
    return data


def _mask_iou(pred: np.ndarray, sc, name: str) -> float | None:
    iid = next(i for i, n in sc.id_to_name.items() if n == name)
    inter = union = 0
    for k, v in enumerate(sc.capture.views):
        gt = sc.masks[v.name] == iid
        inter += int(np.sum(pred[k] & gt))
        union += int(np.sum(pred[k] | gt))
    return None if union == 0 else inter / union
