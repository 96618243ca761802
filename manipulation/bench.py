"""``triangulang bench-ik``: measure closed-form IK, mink IK and the pinocchio/MuJoCo check.

Every number printed is measured here; nothing is hard-coded. Also holds the helpers the
tests share: ``load_arm_model`` (arm + gripper + optional table straight from the MJCF files
in ``scenes/robots``; manipulation does not import sim) and ``pin_vs_mujoco``.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from manipulation.gripper import DEFAULT_GRIPPER
from manipulation.ik import ik, select_nearest
from manipulation.kinematics import JOINT_LIMITS_RAD, fk, home_q_rad, jacobian
from manipulation.transforms import rotation_angle_rad

TABLE_GEOM = "table"


def robot_xml_paths() -> tuple[Path, Path]:
    """(ur10e.xml, gripper.xml) inside the scenes package data."""
    import scenes

    root = Path(scenes.__file__).resolve().parent / "robots"
    return root / "ur10e" / "ur10e.xml", root / "gripper" / "gripper.xml"


def load_arm_model(with_gripper: bool = True, with_table: bool = True):
    """mujoco.MjModel of the arm (root, unprefixed names), the gripper attached at the flange
    ("gripper/..." names, TCP site "gripper/tcp") and a table box "table" with top at z = 0."""
    from dm_control import mjcf

    arm_xml, gripper_xml = robot_xml_paths()
    arm = mjcf.from_path(str(arm_xml))
    for key in list(arm.keyframe.key):  # qpos layout changes once the gripper is attached
        key.remove()
    if with_gripper:
        arm.find("site", "flange").attach(mjcf.from_path(str(gripper_xml)))
    if with_table:
        arm.worldbody.add(
            "geom", name=TABLE_GEOM, type="box", size=[0.7, 1.0, 0.02], pos=[0.6, 0.0, -0.02]
        )
    return mjcf.Physics.from_mjcf_model(arm).model.ptr


def random_valid_q(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 6) joints uniform within the joint limits [rad]."""
    return rng.uniform(JOINT_LIMITS_RAD[:, 0], JOINT_LIMITS_RAD[:, 1], size=(n, 6))


def bench_closed_form(n: int, rng: np.random.Generator) -> dict[str, float]:
    """Success rate, round-trip errors and per-call time of ``ik`` on FK of random joints."""
    T_ft = DEFAULT_GRIPPER.T_flange_tcp
    q = random_valid_q(rng, n)
    T = fk(q, T_ft)
    times = np.empty(n)
    ok, max_pos, max_rot, orig_found = 0, 0.0, 0.0, 0
    for i in range(n):
        t0 = time.perf_counter()
        sols = ik(T[i], T_ft)
        times[i] = time.perf_counter() - t0
        if not sols:
            continue
        Q = np.stack([s.q_rad for s in sols])
        Tq = fk(Q, T_ft)
        pos = np.linalg.norm(Tq[:, :3, 3] - T[i, :3, 3], axis=1)
        rot = np.array([rotation_angle_rad(R, T[i, :3, :3]) for R in Tq[:, :3, :3]])
        max_pos, max_rot = max(max_pos, pos.max()), max(max_rot, rot.max())
        if select_nearest(sols, q[i]) is not None and pos.min() <= 1e-6:
            ok += 1
        dq = np.abs(np.angle(np.exp(1j * (Q - q[i])))).max(axis=1)
        orig_found += int(dq.min() < 1e-6)
    out = {
        "n": n,
        "success_pct": 100.0 * ok / n,
        "orig_found_pct": 100.0 * orig_found / n,
        "max_pos_err_m": max_pos,
        "max_rot_err_rad": max_rot,
        "median_us": 1e6 * float(np.median(times)),
        "p99_us": 1e6 * float(np.quantile(times, 0.99)),
    }
    try:
        from ur_analytic_ik import ur10e

        t_ref = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            ur10e.inverse_kinematics_with_tcp(T[i], T_ft)
            t_ref[i] = time.perf_counter() - t0
        out["ur_analytic_ik_median_us"] = 1e6 * float(np.median(t_ref))
    except ImportError:
        pass
    return out


def tabletop_grasp_targets(rng: np.random.Generator, n: int, q_ref: np.ndarray) -> list:
    """n reachable top-down TCP poses over the table (x 0.35-1.0, |y| <= 0.6 m, fingertips
    0.006-0.25 m up, any yaw), reachable per the closed-form IK within limits."""
    from manipulation.grasp import top_down_tcp

    out = []
    while len(out) < n:
        p = np.array([rng.uniform(0.35, 1.0), rng.uniform(-0.6, 0.6), rng.uniform(0.006, 0.25)])
        T = top_down_tcp(p, rng.uniform(-math.pi, math.pi))
        if select_nearest(ik(T, DEFAULT_GRIPPER.T_flange_tcp), q_ref) is not None:
            out.append(T)
    return out


def bench_mink(n: int, n_unreachable: int, rng: np.random.Generator) -> dict[str, float]:
    """mink DiffIK on tabletop grasps (seeded and not) and on unreachable targets."""
    from manipulation.diffik import DiffIK, DiffIKConfig, default_collision_pairs
    from manipulation.grasp import top_down_tcp

    model = load_arm_model()
    q_home = home_q_rad()
    dik = DiffIK(model, DiffIKConfig(collision_pairs=default_collision_pairs("", (TABLE_GEOM,))))
    targets = tabletop_grasp_targets(rng, n, q_home)
    out: dict[str, float] = {"n": n}
    pairs = default_collision_pairs("", (TABLE_GEOM,))
    variants = (
        ("seeded", True, dik, targets),
        # The analytic model believes the TCP 1 cm longer: the seed is off and mink refines.
        (
            "seeded_tcp_off_1cm",
            True,
            DiffIK(
                model,
                DiffIKConfig(
                    collision_pairs=pairs, tcp_offset_m=DEFAULT_GRIPPER.tcp_offset_m + 0.01
                ),
            ),
            targets,
        ),
        (
            "unseeded",
            False,
            DiffIK(
                model,
                DiffIKConfig(
                    collision_pairs=pairs, max_iters=200, max_time_s=0.2, seed_closed_form=False
                ),
            ),
            targets[: max(1, n // 5)],
        ),
    )
    for label, seed, solver, subset in variants:
        res = [solver.solve(T, q_home, seed=seed) for T in subset]
        ok = [
            r.converged and r.pos_err_m <= 5e-4 and r.rot_err_rad <= math.radians(0.5) for r in res
        ]
        out[f"{label}_n"] = len(subset)
        out[f"{label}_success_pct"] = 100.0 * float(np.mean(ok))
        out[f"{label}_median_ms"] = 1e3 * float(np.median([r.time_s for r in res]))
        out[f"{label}_p99_ms"] = 1e3 * float(np.quantile([r.time_s for r in res], 0.99))
        out[f"{label}_median_iters"] = float(np.median([r.iterations for r in res]))
    far, low = [], []
    for _ in range(n_unreachable):
        ang = rng.uniform(-math.pi, math.pi)
        r = rng.uniform(1.6, 2.5)
        far.append(top_down_tcp(np.array([r * math.cos(ang), r * math.sin(ang), 0.1]), ang))
        low.append(
            top_down_tcp(
                np.array(
                    [rng.uniform(0.4, 0.9), rng.uniform(-0.4, 0.4), rng.uniform(-0.15, -0.02)]
                ),
                ang,
            )
        )
    for label, group in (("far", far), ("below_table", low)):
        res = [dik.solve(T, q_home) for T in group]
        out[f"unreachable_{label}_refused_pct"] = 100.0 * float(
            np.mean([not r.converged for r in res])
        )
        out[f"unreachable_{label}_median_ms"] = 1e3 * float(np.median([r.time_s for r in res]))
        out[f"unreachable_{label}_max_ms"] = 1e3 * float(np.max([r.time_s for r in res]))
    return out


def pin_vs_mujoco(
    n: int, rng: np.random.Generator, xml_path: Path | None = None, site: str = "flange"
) -> dict[str, float]:
    """Max FK (position, rotation) and Jacobian differences of pinocchio vs MuJoCo on the arm
    MJCF, and of MuJoCo vs the DH model, over n random joint vectors.

    pinocchio 4.1's MJCF parser drops the pose of the top body under <worldbody>, so its
    results are premultiplied by that body's pose taken from MuJoCo.
    """
    import mujoco
    import pinocchio as pin

    xml = str(xml_path or robot_xml_paths()[0])
    mj = mujoco.MjModel.from_xml_path(xml)
    md = mujoco.MjData(mj)
    pm = pin.buildModelFromMJCF(xml)
    pdata = pm.createData()
    fid = pm.getFrameId(site)
    sid = mj.site(site).id
    top = int(np.flatnonzero(mj.body_parentid == 0)[1]) if mj.nbody > 1 else 0
    mujoco.mj_kinematics(mj, md)
    T_world_top = np.eye(4)
    T_world_top[:3, :3] = md.xmat[top].reshape(3, 3)
    T_world_top[:3, 3] = md.xpos[top]
    R6 = np.kron(np.eye(2), T_world_top[:3, :3])
    qadr = [mj.joint(pm.names[j]).qposadr[0] for j in range(1, pm.njoints)]
    worst = dict.fromkeys(
        ("pin_fk_pos_m", "pin_fk_rot_rad", "pin_jac", "dh_fk_pos_m", "dh_fk_rot_rad", "dh_jac"), 0.0
    )
    jp, jr = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
    for q in random_valid_q(rng, n):
        md.qpos[:] = 0.0
        md.qpos[qadr] = q
        mujoco.mj_kinematics(mj, md)
        mujoco.mj_comPos(mj, md)
        T_mj = np.eye(4)
        T_mj[:3, :3] = md.site_xmat[sid].reshape(3, 3)
        T_mj[:3, 3] = md.site_xpos[sid]
        mujoco.mj_jacSite(mj, md, jp, jr, sid)
        J_mj = np.vstack([jp, jr])[
            :, [mj.joint(pm.names[j]).dofadr[0] for j in range(1, pm.njoints)]
        ]
        pin.forwardKinematics(pm, pdata, q)
        pin.updateFramePlacements(pm, pdata)
        T_pin = T_world_top @ pdata.oMf[fid].homogeneous
        J_pin = R6 @ pin.computeFrameJacobian(pm, pdata, q, fid, pin.LOCAL_WORLD_ALIGNED)
        T_dh, J_dh = fk(q), jacobian(q)
        for tag, T_o, J_o in (("pin", T_pin, J_pin), ("dh", T_dh, J_dh)):
            worst[f"{tag}_fk_pos_m"] = max(
                worst[f"{tag}_fk_pos_m"], float(np.linalg.norm(T_o[:3, 3] - T_mj[:3, 3]))
            )
            worst[f"{tag}_fk_rot_rad"] = max(
                worst[f"{tag}_fk_rot_rad"], rotation_angle_rad(T_o[:3, :3], T_mj[:3, :3])
            )
            worst[f"{tag}_jac"] = max(worst[f"{tag}_jac"], float(np.abs(J_o - J_mj).max()))
    worst["n"] = n
    return worst
