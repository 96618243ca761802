"""Look again: a moving (wrist) camera can take more views of what it is unsure about.

When an answer is ``not_found`` with some evidence (a candidate, or one the class competition
dropped, whose consensus is at least ``LookAgainConfig.min_evidence`` of the presence
threshold), ``ambiguous``, found but seen in fewer than ``min_views`` views, or (off by
default, ``LookAgainConfig.contested``) found while the class competition gave another
instance the query's word matched to another class, the arm takes
closer views around the candidate(s) (``distance_m`` from each, looking down at
``elevation_deg``, from the robot side and both flanks), the new views join the old ones in
the base frame, and perception decides again. At most ``rounds`` rounds, each reported. One
loop for the sim's wrist rig and ``robot --scan``: the caller supplies the scan and the
decision; viewpoint planning is pure numpy here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from manipulation.ik import ik_nearest

Viewpoint = tuple[tuple[float, float, float], tuple[float, float, float]]  # (camera, look-at) [m]


@dataclass(frozen=True)
class LookAgainConfig:
    """rounds: extra scan rounds at most; distance_m: camera distance from the candidate [m];
    elevation_deg: viewing elevation; azimuths_deg: around the candidate, 0 = from the robot's
    side; min_evidence: the share of the presence threshold a not-found candidate needs to be
    looked at again; max_candidates: how many to look at; min_views: a found object seen in
    fewer views than this is looked at again; contested: a found object is looked at again,
    with the best instance the class competition took from the query's class, when there is
    one (off: on fresh shifted wrist episodes the closer views lost 5 of 100 and won none, the
    novel classes read worse up close; benchmarks/results/gripper_body_lookagain_2026-12-25)."""

    rounds: int = 1
    distance_m: float = 0.36
    elevation_deg: float = 58.0
    azimuths_deg: tuple[float, ...] = (-50.0, 0.0, 50.0)
    min_evidence: float = 0.5
    max_candidates: int = 2
    min_views: int = 2
    contested: bool = False


def look_at_rotation(p_world: np.ndarray, target_world: np.ndarray) -> np.ndarray:
    """R_world_cam (3, 3), OpenCV axes, of a camera at p looking at target, world +z 'up'."""
    z = np.asarray(target_world, float) - np.asarray(p_world, float)
    z /= np.linalg.norm(z)
    up = np.array([0.0, 0.0, 1.0]) if abs(z[2]) < 0.999 else np.array([1.0, 0.0, 0.0])
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def camera_joints(p_cam, target, q_now: np.ndarray, T_flange_cam: np.ndarray):
    """Joints (6,) [rad] that put the wrist camera at p_cam [m] looking at target, the roll
    about the optical axis chosen so the move from q_now is shortest; None if unreachable."""
    R0 = look_at_rotation(np.asarray(p_cam, float), np.asarray(target, float))
    best = None
    for roll in np.deg2rad([0.0, 90.0, 180.0, -90.0]):
        c, s = math.cos(roll), math.sin(roll)
        T = np.eye(4)
        T[:3, :3] = R0 @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        T[:3, 3] = p_cam
        q = ik_nearest(T, q_now, T_flange_cam)
        if q is not None and (best is None or np.abs(q - q_now).max() < np.abs(best - q_now).max()):
            best = q
    return best


def scan_joints(viewpoints, q_start: np.ndarray, T_flange_cam: np.ndarray):
    """[(viewpoint, q (6,))] of the viewpoints the camera can reach, IK chained from q_start."""
    out, q = [], np.asarray(q_start, float)
    for vp in viewpoints:
        sol = camera_joints(vp[0], vp[1], q, T_flange_cam)
        if sol is not None:
            out.append((vp, sol))
            q = sol
    return out


def look_again_targets(status: str, detail: dict, threshold: float,
                       cfg: LookAgainConfig) -> list[np.ndarray]:  # fmt: skip
    """Candidate centres [m, base frame] worth another look, best first ([] = none), from an
    answer's status and its LocateResult JSON (candidates, contested, chosen_index, frame): a
    not-found target's candidates include those another class word explained better (a close,
    partial view of a mug may read as a cup of another class until seen from more sides)."""
    detail = detail if isinstance(detail, dict) else {}
    cands = list(detail.get("candidates", []))
    if status == "not_found":  # the class competition's dropped candidates are evidence too
        cands += detail.get("contested", [])
    cands.sort(key=lambda c: -float(c.get("score", 0.0)))
    if status == "ambiguous":
        keep = cands[: cfg.max_candidates]
    elif status == "not_found":
        keep = [c for c in cands if float(c.get("score", 0.0)) >= cfg.min_evidence * threshold]
        keep = keep[: cfg.max_candidates]
    elif status == "found":
        i = detail.get("chosen_index")
        chosen = detail.get("candidates", [])[i] if i is not None else None
        if chosen is None:
            return []
        rivals = sorted(detail.get("contested", []), key=lambda c: -float(c.get("score", 0.0)))
        if len(chosen.get("views", [])) < cfg.min_views:
            keep = [chosen]  # seen in too few views to trust: look at it from more sides
        elif cfg.contested and rivals:
            keep = [chosen, *rivals][: cfg.max_candidates]  # which one is the query's class?
        else:
            return []
    else:
        return []
    if detail.get("frame") not in (None, "world", "base"):
        return []  # a pose-free answer in a camera frame: its candidates are not in the base frame
    return [np.asarray(c["center_m"], float) for c in keep if c.get("center_m") is not None]


def viewpoints_around(points, cfg: LookAgainConfig) -> list[Viewpoint]:
    """(camera position, look-at) pairs around each point, closer than the first scan."""
    out = []
    e = math.radians(cfg.elevation_deg)
    for c in points:
        for az in cfg.azimuths_deg:
            a = math.radians(az)
            d = np.array([-math.cos(a) * math.cos(e), math.sin(a) * math.cos(e), math.sin(e)])
            cam = tuple(float(v) for v in c + cfg.distance_m * d)
            out.append((cam, tuple(float(v) for v in c)))
    return out


def look_again(answer, *, status_detail: Callable, scan_more: Callable, decide: Callable,
               q_now: Callable[[], np.ndarray], T_flange_cam: np.ndarray, threshold: float,
               cfg: LookAgainConfig = LookAgainConfig(), errors: tuple = ()):  # fmt: skip
    """(answer, rounds) after up to cfg.rounds extra views. status_detail(answer) -> (status,
    LocateResult JSON); scan_more(viewpoints) takes and keeps the views (raises one of
    ``errors`` when it cannot: the round is reported and the loop ends); decide() -> the new
    answer on every view so far. rounds: [{round, targets_m, viewpoints, views, status_before,
    status_after, time_s | note}]."""
    rounds: list[dict] = []
    for k in range(cfg.rounds):
        status, detail = status_detail(answer)
        targets = look_again_targets(status, detail, threshold, cfg)
        if not targets:
            break
        t0 = time.perf_counter()
        reach = scan_joints(viewpoints_around(targets, cfg), q_now(), T_flange_cam)
        vps = [vp for vp, _ in reach]
        entry = {"round": k + 1, "targets_m": [t.tolist() for t in targets],
                 "viewpoints": [list(v[0]) for v in vps], "status_before": status}  # fmt: skip
        if not vps:
            rounds.append({**entry, "views": 0, "status_after": status, "note": "unreachable"})
            break
        try:
            scan_more(vps)
        except errors as e:
            rounds.append({**entry, "views": 0, "status_after": status, "note": str(e)})
            break
        answer = decide()
        rounds.append({**entry, "views": len(vps), "status_after": status_detail(answer)[0],
                       "time_s": time.perf_counter() - t0})  # fmt: skip
    return answer, rounds
