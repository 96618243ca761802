"""``triangulang bench-pick``: picks with ground-truth targets on seeded random scenes.

Episode i uses scene seed S + i of the random tabletop (default vocabulary); a random object of
it (``np.random.default_rng(seed)``) is picked by ``manipulation.pick.pick`` on a SimBackend.
Inputs to pick (``--input``): ``extent`` (default) = the ground-truth centre, the object-frame
extent, its x axis as principal axis and the class hint; ``centroid`` = the centre and the class
hint only. Unless ``--no-obstacles``, pick also gets the other objects' GT plan-view outlines
(``obstacles_xy_m``) so it can turn a round/square grasp or a rim point away from a neighbour.
``--noise-mm`` perturbs the target's x, y (seeded): the error then includes that offset.
Success is judged on World ground truth: ``is_lifted`` then ``check_lift_held``
(1 s). Horizontal error at grasp: TCP xy when the approach ends (fingers about to close) minus
the planned grasp point re-anchored on the object's true centre at that moment (the object
centre for body grasps; centre + the planned rim offset for rim grasps, reported separately).
"""

from __future__ import annotations

import math
import time

import numpy as np

from sim.ground_truth import obstacle_outlines

DEFAULT_SCENE = "tabletop_random.yaml"


def _scene_path(scene: str | None) -> str:
    if scene:
        return scene
    from importlib import resources

    return str(resources.files("scenes") / DEFAULT_SCENE)


def run_episode(
    seed: int,
    scene: str | None = None,
    inputs: str = "extent",
    obstacles: bool = True,
    noise_m: float = 0.0,
) -> dict:
    """One seeded pick; returns a JSON-able record (see the module doc for the measures)."""
    from manipulation.pick import pick
    from sim.backend import SimBackend, TableContactError
    from sim.world import World

    t_wall = time.perf_counter()
    world = World(_scene_path(scene), seed=seed)
    try:
        rng = np.random.default_rng(seed)
        obj = world.objects[int(rng.integers(len(world.objects)))]
        st = world.object_state(obj.name)
        others0 = {
            o.name: world.object_state(o.name).center_world
            for o in world.objects
            if o.name != obj.name
        }
        probe: dict = {}

        class _Probe(SimBackend):  # captures ground truth the moment the fingers start closing
            def set_gripper(self, opening_m, speed_m_s=0.1, force_n=60.0):
                if opening_m <= 1e-9 and "c_grasp" not in probe:  # the close to 0
                    probe["c_grasp"] = self.world.object_state(obj.name).center_world
                    probe["tcp_grasp"] = self.world.T_world_tcp()[:3, 3]
                return super().set_gripper(opening_m, speed_m_s, force_n)

        backend = _Probe(world)
        backend.connect()
        kw = {"class_hint": obj.cls}
        if obstacles:
            kw["obstacles_xy_m"] = obstacle_outlines(world.object_states(), obj.name)
        if inputs == "extent":
            kw.update(
                extent_m=tuple(float(v) for v in st.size_m),
                principal_axis_xy=st.T_world_obj[:2, 0].copy(),
            )
        t_sim0 = world.time_s
        target = st.center_world.copy()
        target[:2] += rng.normal(0.0, noise_m, 2) if noise_m > 0 else 0.0  # perception stand-in
        res = pick(target, backend, **kw)
        contact = any(s.table_contact for s in backend.trace) or (
            res.reason == "backend_fault" and TableContactError.__name__ in res.message
        )
        lifted = bool(world.is_lifted(obj.name)) if res.success else False
        held = bool(world.check_lift_held(obj.name)) if lifted else False
        rise = world.object_height(obj.name) - st.rest_center_z_m  # after the hold
        R_obj = world.object_state(obj.name).T_world_obj[:3, :3]
        tilt_deg = math.degrees(math.acos(min(1.0, max(-1.0, float(R_obj[2, 2])))))
        rec = {
            "seed": seed,
            "object": obj.name,
            "class": obj.cls,
            "size": obj.size,
            "n_objects": len(world.objects),
            "pick_success": res.success,
            "stage": res.stage,
            "reason": res.reason,
            "message": res.message,
            "gt_lifted": lifted,
            "gt_held": held,
            "success": bool(res.success and lifted and held),
            "table_contact": bool(contact),
            "grasp_mode": None if res.plan is None else res.plan.source,
            "gripper_opening_m": res.gripper_opening_m,
            "object_detected": res.object_detected,
            "sim_s": world.time_s - t_sim0,
            "rise_m": float(rise),
            "tilt_deg": tilt_deg,
        }
        if res.plan is not None and "c_grasp" in probe:
            offset = res.plan.T_base_grasp[:2, 3] - target[:2]  # 0 for body grasps
            goal = probe["c_grasp"][:2] + offset
            rec["err_h_grasp_m"] = float(np.linalg.norm(probe["tcp_grasp"][:2] - goal))
            rec["err_h_plan_m"] = float(
                np.linalg.norm(probe["tcp_grasp"][:2] - res.plan.T_base_grasp[:2, 3])
            )
            rec["object_shift_before_close_m"] = float(
                np.linalg.norm(probe["c_grasp"][:2] - st.center_world[:2])
            )
        rec["others_moved_m"] = max(
            [
                float(np.linalg.norm(world.object_state(n).center_world - c))
                for n, c in others0.items()
            ]
            or [0.0]
        )
        steps, phys_wall = backend.physics_stats
        rec["physics_rtf"] = steps * world.model.opt.timestep / max(phys_wall, 1e-9)
        rec["command_wall_s"] = sum(
            v
            for k, v in res.timings_s.items()
            if k in ("open", "pregrasp", "approach", "close", "lift")
        )
        rec["warnings"] = world.warnings()
        rec["timings_s"] = {k: round(v, 4) for k, v in res.timings_s.items()}
    finally:
        world.close()
    rec["wall_s"] = time.perf_counter() - t_wall
    return rec


def pick_worker(args: tuple[int, str | None, str, bool, float]) -> dict:
    try:
        return run_episode(*args)
    except Exception as e:  # one broken episode must not sink the run; it counts as a failure
        return {
            "seed": args[0],
            "success": False,
            "reason": "exception",
            "class": None,
            "message": f"{type(e).__name__}: {e}",
            "table_contact": False,
            "wall_s": 0.0,
        }


def summarize(records: list[dict], wall_s: float) -> dict:
    """Success rate, errors (body and rim grasps apart), contacts, per-class and failure tables."""
    n = len(records)
    ok = [r for r in records if r["success"]]

    def err_stats(rs: list[dict]) -> dict:
        e = np.array([r["err_h_grasp_m"] for r in rs if "err_h_grasp_m" in r])
        if len(e) == 0:
            return {"n": 0}
        return {
            "n": len(e),
            "median_mm": float(np.median(e) * 1e3),
            "p90_mm": float(np.percentile(e, 90) * 1e3),
            "max_mm": float(e.max() * 1e3),
        }

    per_class: dict[str, dict] = {}
    for r in records:
        c = per_class.setdefault(str(r.get("class")), {"n": 0, "success": 0})
        c["n"] += 1
        c["success"] += int(r["success"])
    failures: dict[str, int] = {}
    for r in records:
        if not r["success"]:
            key = r.get("reason") or ("not_held" if r.get("pick_success") else "unknown")
            failures[f"{r.get('class')}:{key}"] = failures.get(f"{r.get('class')}:{key}", 0) + 1
    walls = np.array([r["wall_s"] for r in records]) if n else np.zeros(1)
    sims = np.array([r.get("sim_s", 0.0) for r in records]) if n else np.zeros(1)
    cmd_walls = np.array([r.get("command_wall_s", 0.0) for r in records]) if n else np.zeros(1)
    rtf = np.array([r["physics_rtf"] for r in records if "physics_rtf" in r] or [np.nan])
    return {
        "n": n,
        "success": len(ok),
        "success_rate": len(ok) / n if n else float("nan"),
        "err_h_body": err_stats([r for r in records if r.get("grasp_mode") != "rim"]),
        "err_h_rim": err_stats([r for r in records if r.get("grasp_mode") == "rim"]),
        "err_h_all": err_stats(records),
        "table_contacts": sum(int(r["table_contact"]) for r in records),
        "neighbours_disturbed": sum(int(r.get("others_moved_m", 0.0) > 0.005) for r in records),
        "per_class": per_class,
        "failures": failures,
        "episode_wall_s_median": float(np.median(walls)),
        "sim_over_wall": float(sims.sum() / max(walls.sum(), 1e-9)),
        "sim_over_command_wall": float(sims.sum() / max(cmd_walls.sum(), 1e-9)),
        "physics_rtf_median": float(np.median(rtf)),
        "total_wall_s": wall_s,
    }
