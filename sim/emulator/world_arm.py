"""The emulator's arm inside a full ``sim.world.World``: table, objects, robot and gripper.

``WorldArm`` steps the whole scene in real time from the controller loop, so the joints and the
TCP that RTDE streams are those of the World's arm, and ``WorldRobotiqState`` (the URCap
gripper server's state) drives the World's ``fingers`` actuator: a position request 0..255 sets
the opening, the fingers ramp there at the requested speed with the requested force, and the
object status comes from the real fingers stalling on an object. An RTDE client can really pick
objects. A new robot-table contact protective-stops the controller (``take_fault``), as
SimBackend halts on one. ``query`` answers ground-truth questions (objects, contacts, lift held).

Threads: the controller loop calls ``step`` (with the controller lock held), the gripper server
and the process pipe call the finger and query methods. ``lock`` guards the World; it is always
taken last, so it cannot deadlock with the controller's or the gripper's lock.
"""

from __future__ import annotations

import math
import threading
import time
from typing import NamedTuple

import numpy as np

from sim import robot_model as rm
from sim.emulator.arm import Arm, ArmError, ArmState, check_q, servo_lead_s
from sim.emulator.gripper import RobotiqState
from sim.world import World

# The Robotiq 2F-85 register scales (as manipulation.backends.gripper_robotiq maps them).
SPEED_RANGE_M_S = (0.02, 0.15)
FORCE_RANGE_N = (20.0, 235.0)
STALL_M = 0.002  # a closing finger stopped this far above its target on an object: stalled
STILL_M_S = 0.002  # fingers slower than this count as stopped [m/s]
STILL_S = 0.05  # ... for this long [s] after the ramp ends
FINGER_TIMEOUT_S = 2.0  # a motion is over at the latest this long after its ramp [s]
CLOSE_OPENING_M = 1e-3  # a request at most this wide [m] is a closure (recorded for scoring)


class FingerStatus(NamedTuple):
    """opening_m: measured pad gap [m]; moving: the last request is still running;
    stalled: stopped short of it on an object (closing: wider than the target, opening:
    narrower); closing: the last request closed the fingers."""

    opening_m: float
    moving: bool
    stalled: bool
    closing: bool


class WorldArm(Arm):
    """The arm (and gripper) of ``world``, a ``sim.world.World`` with the robot.

    Its position servos sag under a held object (a 0.1 kg cube: 4e-5 rad), so moves count as
    settled within ``settle_tol_rad`` (2e-4 rad, at most 0.25 mm at the TCP per joint).
    """

    settle_tol_rad = 2e-4
    feels_contact = True

    def __init__(self, world):
        # Set by the controller in force mode and freedrive: touching is then intended, and
        # only the force limit stops the arm (as on a UR, whose collision detection is a
        # force threshold).
        self.allow_contact = False
        if not getattr(world, "has_robot", False):
            raise ArmError("WorldArm needs a World whose scene has the robot (robot: true)")
        self.world = world
        self.lock = threading.Lock()

        m = world.model
        self._dt = float(m.opt.timestep)
        jids = [m.joint(n).id for n in rm.JOINT_NAMES]
        self._arm_qpos = np.array([m.jnt_qposadr[j] for j in jids], int)
        self._arm_dof = np.array([m.jnt_dofadr[j] for j in jids], int)
        acts = np.array([m.actuator(n).id for n in rm.ACTUATOR_NAMES], int)
        self._lead_s = servo_lead_s(m, acts, self._arm_dof)
        self._q_prev: np.ndarray | None = None
        self._grip_act = int(m.actuator(rm.GRIPPER_ACTUATOR).id)
        self._force_max_n = float(m.actuator_forcerange[self._grip_act, 1])
        self._stroke_m = float(rm.GRIPPER_STROKE_M)
        self._names = tuple(o.name for o in world.objects)
        # finger drive: ramp from start to target over ramp_steps physics steps
        self._f_start = self._f_target = world.gripper_opening_m()
        self._f_ramp = self._f_k = 1
        self._f_still = self._f_since_ramp = 0
        self._f_moving = False
        self._f_closing = False
        self._f_prev = self._f_start
        self._table_contact_steps = 0
        self._in_contact = False
        self._fault: str | None = None  # a new table contact, for the controller to stop on
        # ground truth for diagnosis: each new robot-object contact, "t=... s: <geom> - <object>"
        self._geom_object = np.full(m.ngeom, -1, int)
        for k, o in enumerate(world.objects):
            self._geom_object[world.object_geom_ids(o.name)] = k
        self._touching: frozenset = frozenset()
        self.contacts: list[str] = []
        self.closures: list[dict] = []  # ground truth at each closing request

    @classmethod
    def from_scene(cls, scene=None, seed: int | None = None) -> WorldArm:
        """A World of the scene file (None: the default scene) drawn with ``seed``."""

        try:
            world = World(scene, seed=seed)
        except (OSError, ValueError, KeyError) as err:
            raise ArmError(f"cannot build the world of scene {scene!r}: {err}") from err
        return cls(world)

    # ----- Arm -----
    def reset(self, q_rad: np.ndarray) -> ArmState:
        """Teleport the arm to q_rad (6,) at rest; objects and fingers stay as they are."""
        import mujoco

        q = check_q(q_rad)
        w = self.world
        with self.lock:
            w.data.qpos[self._arm_qpos] = q
            w.data.qvel[self._arm_dof] = 0.0
            w.set_arm_targets(q)
            mujoco.mj_forward(w.model, w.data)
        self._q_prev = q.copy()
        return ArmState(q.copy(), np.zeros(6))

    def step(self, q_cmd_rad: np.ndarray, dt_s: float) -> ArmState:
        q_cmd = check_q(q_cmd_rad)
        w = self.world
        n = max(1, int(round(dt_s / self._dt)))
        qd_ref = (q_cmd - self._q_prev) / dt_s if self._q_prev is not None else np.zeros(6)
        self._q_prev = q_cmd.copy()
        with self.lock:
            # Velocity feed-forward, as a real joint servo has (see arm.servo_lead_s).
            w.set_arm_targets(q_cmd + self._lead_s * qd_ref)
            for _ in range(n):
                self._drive_fingers()
                w.step(1)
                self._watch_fingers()
                contact = self.world.table_contact()
                if contact and not self._in_contact and not self.allow_contact:
                    p = w.T_world_tcp()[:3, 3]
                    self._fault = (f"robot touched the table at t={w.time_s:.3f} s (TCP at "
                                   f"{np.round(p, 4).tolist()} m)")  # fmt: skip
                self._in_contact = contact
                self._table_contact_steps += int(contact)
                self._note_contacts()
            return ArmState(w.arm_q(), w.data.qvel[self._arm_dof].copy())

    def _note_contacts(self) -> None:
        """Log robot-object contacts that were not there a step ago (lock held; per step)."""
        d = self.world.data
        g = np.asarray(d.contact.geom[: d.ncon]).reshape(-1, 2)
        if len(g) == 0:
            self._touching = frozenset()
            return
        rob, obj = self.world.robot_geom_mask[g], self._geom_object[g]
        hit = (rob[:, 0] & (obj[:, 1] >= 0)) | (rob[:, 1] & (obj[:, 0] >= 0))
        if not hit.any() and not self._touching:
            return
        now = frozenset((int(a), int(ob)) if ra else (int(b), int(oa))
                        for (a, b), (ra, _), (oa, ob) in zip(g[hit], rob[hit], obj[hit],
                                                            strict=True))  # fmt: skip
        if now - self._touching:
            import mujoco

            m = self.world.model
            for gid, k in sorted(now - self._touching):
                geom = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, gid) or f"geom {gid}"
                self.contacts.append(f"t={self.world.time_s:.3f} s: {geom} - "
                                     f"{self._names[k]}")  # fmt: skip
            del self.contacts[:-50]
        self._touching = now

    def contact_wrench(self, p_base_tcp: np.ndarray) -> np.ndarray:
        """(6,) wrench [N, N m] the world's contacts apply to the robot and gripper, about the
        TCP point p_base_tcp (3,) [m]; the base frame is the world frame here."""
        import mujoco

        w = self.world
        out = np.zeros(6)
        f6 = np.zeros(6)
        with self.lock:
            m, d = w.model, w.data
            mask = w.robot_geom_mask
            for i in range(d.ncon):
                c = d.contact[i]
                r1, r2 = bool(mask[c.geom1]), bool(mask[c.geom2])
                if r1 == r2:
                    continue  # robot-robot (or neither): no external force on the robot
                mujoco.mj_contactForce(m, d, i, f6)
                # f6[:3] is the force on geom2 from geom1 in the contact frame (rows = axes).
                f = c.frame.reshape(3, 3).T @ f6[:3]
                f = f if r2 else -f
                out[:3] += f
                out[3:] += np.cross(c.pos - p_base_tcp, f)
        return out

    def take_fault(self) -> str | None:
        """A new robot-table contact since the last call: a real arm's collision detection
        protective-stops it (as SimBackend halts). Contact that persists raises no new fault,
        so after unlocking the arm can move out of it."""
        with self.lock:
            fault, self._fault = self._fault, None
        return fault

    # ----- fingers (lock held by the caller) -----
    def _drive_fingers(self) -> None:
        if self._f_k < self._f_ramp:
            self._f_k += 1
        s = self._f_k / self._f_ramp
        opening = self._f_start + (self._f_target - self._f_start) * s
        self.world.set_gripper(min(max(opening, 0.0), self._stroke_m))

    def _watch_fingers(self) -> None:
        now = self.world.gripper_opening_m()
        slow = abs(now - self._f_prev) < STILL_M_S * self._dt
        self._f_still = self._f_still + 1 if slow else 0
        self._f_prev = now
        if self._f_moving and self._f_k >= self._f_ramp:
            after_ramp_s = (self._f_since_ramp + 1) * self._dt
            self._f_since_ramp += 1
            if self._f_still * self._dt >= STILL_S or after_ramp_s >= FINGER_TIMEOUT_S:
                self._f_moving = False

    def command_fingers(self, opening_m: float, speed_m_s: float, force_n: float) -> None:
        """Start a finger motion to opening_m [m] at speed_m_s [m/s] (pad gap rate), squeezing
        with at most force_n [N] (capped at the model's actuator limit)."""
        for name, v, lo, hi in (
            ("opening_m", opening_m, 0.0, self._stroke_m),
            ("speed_m_s", speed_m_s, 1e-6, math.inf),
            ("force_n", force_n, 1e-6, math.inf),
        ):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ArmError(f"finger command {name}={v} outside [{lo}, {hi}]")
        w = self.world
        with self.lock:
            f = min(force_n, self._force_max_n)
            w.model.actuator_forcerange[self._grip_act] = (-f, f)
            start = w.gripper_opening_m()
            self._f_start, self._f_target = start, float(opening_m)
            self._f_ramp = max(1, math.ceil(abs(opening_m - start) / (speed_m_s * self._dt)))
            self._f_k, self._f_still, self._f_since_ramp = 0, 0, 0
            self._f_moving, self._f_closing = True, opening_m < start
            if opening_m <= CLOSE_OPENING_M:
                self.closures.append(self._snapshot_locked())

    def finger_status(self) -> FingerStatus:
        w = self.world
        with self.lock:
            opening = w.gripper_opening_m()
            touching = any(w.gripper_touches(n) for n in self._names)
            if self._f_closing:
                stalled = touching and opening > self._f_target + STALL_M
            else:
                stalled = touching and opening < self._f_target - STALL_M
            return FingerStatus(opening, self._f_moving, bool(stalled), self._f_closing)

    # ----- ground truth -----
    def _snapshot_locked(self) -> dict:
        w = self.world
        touching = [n for n in self._names if w.gripper_touches(n)]
        return {
            "time_s": w.time_s,
            "q_rad": w.arm_q().tolist(),
            "tcp_world": w.T_world_tcp()[:3, 3].tolist(),
            "T_world_tcp": w.T_world_tcp().tolist(),
            "gripper_opening_m": w.gripper_opening_m(),
            "touching": touching,
            "table_contact": w.table_contact(),
            "table_contact_steps": self._table_contact_steps,
            "centers": {s.name: s.center_world.tolist() for s in w.object_states()},
            "warnings": w.warnings(),
        }

    def query(self, what: str, **kw):
        """Ground truth by name: 'snapshot', 'objects', 'closures', 'lifted' (names of lifted
        objects; min_rise_m), 'lift_held' (name, min_rise_m, hold_s: real-time hold check),
        'T_flange_cam' (name: a mounted camera's mount, (4, 4) nested lists), 'contacts' (each
        new robot-object contact: time, robot geom, object),
        'render' (cameras (None: the fixed ones), width, height, fovy_deg [deg]: the rig
        cameras' poses rendered as a
        RealSense sees them through the D435 sensor model: dicts of name, rgb, depth_m, K,
        T_world_cam)."""
        w = self.world
        if what == "render":
            return self._render(kw.get("cameras"), int(kw["width"]), int(kw["height"]),
                                float(kw["fovy_deg"]))  # fmt: skip
        if what == "snapshot":
            with self.lock:
                return self._snapshot_locked()
        if what == "objects":
            with self.lock:
                return [
                    {**s.to_json(), "rest_center_z_m": s.rest_center_z_m} for s in w.object_states()
                ]
        if what == "closures":
            with self.lock:
                return list(self.closures)
        if what == "lifted":
            rise = float(kw.get("min_rise_m", 0.05))
            with self.lock:
                return [n for n in self._names if w.is_lifted(n, rise)]
        if what == "contacts":  # new robot-object contacts, oldest first (at most 50)
            with self.lock:
                return list(self.contacts)
        if what == "T_flange_cam":  # a mounted camera's mount (the eye-in-hand truth)
            return w.T_flange_cam(kw.get("name", "wrist")).tolist()
        if what == "lift_held":
            return self._lift_held(kw["name"], float(kw.get("min_rise_m", 0.05)),
                                   float(kw.get("hold_s", 1.0)))  # fmt: skip
        raise ArmError(
            f"unknown world query {what!r}; choose from snapshot, objects, closures, lifted, "
            "lift_held, render, T_flange_cam, contacts"
        )

    def _render(self, cameras, width: int, height: int, fovy_deg: float) -> list[dict]:
        from sim.sensor import ColorNoise, DepthNoise, SensorSpec

        sensor = self.world.config.sensor or SensorSpec(depth=DepthNoise(), color=ColorNoise())
        out = []
        with self.lock:  # one consistent instant of the stepping world
            for name in self.world.fixed_camera_names if cameras is None else cameras:
                T = self.world.camera_pose(name)
                v = self.world.sensed(self.world.render_pose(name, T, fovy_deg, width, height),
                                      sensor)  # fmt: skip
                out.append({"name": name, "rgb": v.rgb, "depth_m": v.depth_m, "K": v.K,
                            "T_world_cam": v.T_world_cam})  # fmt: skip
        return out

    def _lift_held(self, name: str, min_rise_m: float, hold_s: float) -> bool:
        """True if ``name`` stays lifted (World.is_lifted) at every 10 ms for hold_s [s] of
        real time while the controller keeps stepping the world (bounded by hold_s)."""
        if name not in self._names:
            raise ArmError(f"no object {name!r}; objects: {list(self._names)}")
        t_end = time.monotonic() + hold_s
        while True:
            with self.lock:
                if not self.world.is_lifted(name, min_rise_m):
                    return False
            if time.monotonic() >= t_end:
                return True
            time.sleep(0.01)

    def make_robotiq_state(self) -> WorldRobotiqState:
        return WorldRobotiqState(self)


class WorldRobotiqState(RobotiqState):
    """URCap gripper registers backed by the World's fingers (see the module doc).

    POS reports the measured opening (0 open .. 255 closed); OBJ is 0 while the fingers move,
    2 (1 when opening) when they stopped on an object, 3 at the requested position. It is live:
    an object that slips out turns a 2 into a 3.
    """

    def __init__(self, arm: WorldArm):
        super().__init__()
        self.arm = arm
        self._request_seen = False  # a SET POS/GTO arrived that has not been sent to the fingers

    def place_object(self, pos: int | None) -> None:
        raise ArmError("the world gripper stalls on the world's objects; place_object is for the "
                       "kinematic/mujoco emulator")  # fmt: skip

    def answer(self, line: str) -> str:
        words = line.split()
        if words and words[0] == "SET" and ("POS" in words[1::2] or "GTO" in words[1::2]):
            reply = super().answer(line)
            if reply == "ack":
                with self.lock:
                    self._request_seen = True
            return reply
        return super().answer(line)

    def _advance(self) -> None:
        v = self.vars
        if v["ACT"] == 1 and v["STA"] == 1:
            v["STA"] = 3  # activation completes within one request cycle
            return
        if v["STA"] != 3 or v["GTO"] != 1:
            return
        stroke = self.arm._stroke_m
        if self._request_seen:
            self._request_seen = False
            lo, hi = SPEED_RANGE_M_S
            f_lo, f_hi = FORCE_RANGE_N
            self.arm.command_fingers(
                (1.0 - v["PRE"] / 255.0) * stroke,
                lo + (hi - lo) * v["SPE"] / 255.0,
                f_lo + (f_hi - f_lo) * v["FOR"] / 255.0,
            )
        st = self.arm.finger_status()
        v["POS"] = int(round(min(max(1.0 - st.opening_m / stroke, 0.0), 1.0) * 255))
        if st.moving:
            v["OBJ"] = 0
        elif st.stalled:
            v["OBJ"] = 2 if st.closing else 1
        else:
            v["OBJ"] = 3
