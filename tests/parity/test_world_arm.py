"""WorldArm and its Robotiq register state in process (no sockets): the controller's TCP is the
World's TCP, the gripper registers drive the World's fingers, bad requests are refused."""

import numpy as np
import pytest

from manipulation.gripper import GRIPPER_TCP_OFFSET_M
from sim.emulator.arm import ArmError
from sim.emulator.controller import DEFAULT_Q_RAD, Controller
from sim.emulator.server import EmulatorError, make_arm
from sim.emulator.world_arm import WorldArm

pytestmark = pytest.mark.timeout(60)


@pytest.fixture(scope="module")
def arm():
    return WorldArm.from_scene(None, None)


def _step(arm, q, seconds: float) -> None:
    for _ in range(int(round(seconds / 0.002))):
        arm.step(q, 0.002)


def test_controller_tcp_is_the_world_tcp(arm):
    ctrl = Controller(arm, DEFAULT_Q_RAD)
    ctrl.T_flange_tcp = np.eye(4)
    ctrl.T_flange_tcp[2, 3] = GRIPPER_TCP_OFFSET_M
    q = DEFAULT_Q_RAD + np.array([0.1, -0.05, 0.05, 0.0, 0.05, 0.1])
    _step(arm, q, 0.6)
    st = arm.step(q, 0.002)
    np.testing.assert_allclose(st.q_rad, arm.world.arm_q())
    assert np.max(np.abs(st.q_rad - q)) < ctrl.arm.settle_tol_rad
    pose = ctrl.tcp_pose(st.q_rad)
    np.testing.assert_allclose(pose[:3], arm.world.T_world_tcp()[:3, 3], atol=1e-6)
    arm.reset(DEFAULT_Q_RAD)
    np.testing.assert_allclose(arm.world.arm_q(), DEFAULT_Q_RAD, atol=1e-12)
    assert arm.world.warnings() == {}


def test_registers_drive_the_world_fingers(arm):
    st = arm.make_robotiq_state()
    assert st.answer("SET ACT 1") == "ack"
    st.answer("GET STA")
    assert st.answer("GET STA") == "STA 3"
    n_closures = len(arm.closures)
    assert st.answer("SET POS 255 SPE 255 FOR 100 GTO 1") == "ack"
    assert st.answer("GET OBJ") == "OBJ 0"  # the request reached the fingers: moving
    assert len(arm.closures) == n_closures + 1  # a closing request records the ground truth
    np.testing.assert_allclose(
        arm.closures[-1]["tcp_world"], arm.world.T_world_tcp()[:3, 3], atol=1e-9
    )
    _step(arm, DEFAULT_Q_RAD, 1.2)
    assert st.answer("GET OBJ") == "OBJ 3"  # closed on air: no object detected
    assert arm.world.gripper_opening_m() < 0.003
    assert int(st.answer("GET POS").split()[1]) >= 250
    assert st.answer("SET POS 0 SPE 128 FOR 50 GTO 1") == "ack"
    st.answer("GET PRE")
    _step(arm, DEFAULT_Q_RAD, 1.5)
    assert st.answer("GET OBJ") == "OBJ 3"
    assert arm.world.gripper_opening_m() > 0.08
    assert int(st.answer("GET POS").split()[1]) <= 5
    assert arm.world.warnings() == {}


def test_bad_requests_are_refused(arm):
    with pytest.raises(ArmError, match="unknown world query"):
        arm.query("no_such_query")
    with pytest.raises(ArmError, match="no object"):
        arm.query("lift_held", name="no_such_object", hold_s=0.1)
    with pytest.raises(ArmError, match="opening_m"):
        arm.command_fingers(0.2, 0.1, 50.0)
    with pytest.raises(ArmError, match="place_object"):
        arm.make_robotiq_state().place_object(100)
    with pytest.raises(EmulatorError, match="arm='world'"):
        make_arm("kinematic", DEFAULT_Q_RAD, scene="scenes/tabletop.yaml")
    with pytest.raises(ArmError, match="cannot build the world"):
        WorldArm.from_scene("/nonexistent/scene.yaml")


def test_ground_truth_queries(arm):
    objs = arm.query("objects")
    assert {o["name"] for o in objs} == {o.name for o in arm.world.objects}
    snap = arm.query("snapshot")
    assert snap["table_contact"] is False and snap["touching"] == []
    assert arm.query("lifted") == []
    assert arm.query("lift_held", name=objs[0]["name"], hold_s=0.05) is False


def test_table_contact_protective_stops_the_controller():
    from manipulation.ik import ik_nearest
    from manipulation.kinematics import fk
    from sim.emulator import motion
    from sim.emulator.controller import SAFETY_PROTECTIVE_STOP

    arm = WorldArm.from_scene(None, None)
    ctrl = Controller(arm, DEFAULT_Q_RAD)
    T_ft = np.eye(4)
    T_ft[2, 3] = GRIPPER_TCP_OFFSET_M
    T = fk(DEFAULT_Q_RAD, T_ft)
    T[:3, 3] = [0.35, -0.35, -0.02]  # 2 cm into the table top, clear of the objects
    q = ik_nearest(T, DEFAULT_Q_RAD, T_ft)
    assert q is not None
    ctrl.motion = motion.JointMove(DEFAULT_Q_RAD, q, 0.5, 1.0)
    for _ in range(2500):  # at most 5 s of 500 Hz ticks
        ctrl.tick()
        if ctrl.safety_mode == SAFETY_PROTECTIVE_STOP:
            break
    assert ctrl.safety_mode == SAFETY_PROTECTIVE_STOP
    assert any("touched the table" in e for e in ctrl.events)
    for _ in range(250):
        ctrl.tick()
    snap = arm.query("snapshot")
    assert snap["table_contact_steps"] > 0
    assert np.max(np.abs(ctrl.arm_state.qd_rad_s)) < 0.05  # halted, not pushing on
    assert snap["tcp_world"][2] > -0.01  # stopped at the surface, not 2 cm into it
    assert arm.take_fault() is None  # the fault was taken once


def test_own_loop_stall_is_not_a_watchdog_miss():
    """The emulator's loop not being scheduled (loaded machine) must not trip the client's
    watchdog; a client that stops kicking while the loop runs still does."""
    import time

    class Idle:
        def tick(self, ctrl):
            pass

    ctrl = Controller(None, DEFAULT_Q_RAD)
    ctrl.start_program(Idle())
    ctrl.watchdog_period_s, ctrl.last_kick_s = 0.1, time.monotonic()
    ctrl.tick()
    time.sleep(0.25)  # the loop stalls: no tick, no kick
    ctrl.tick()
    assert ctrl.program_running
    ctrl.write_inputs({ctrl.watchdog_register: 1})
    t_end = time.monotonic() + 0.3
    while time.monotonic() < t_end:  # ticks keep coming, kicks do not
        ctrl.tick()
        time.sleep(0.002)
    assert not ctrl.program_running
    assert any("watchdog" in e for e in ctrl.events)


def test_new_robot_object_contacts_are_logged_once():
    from manipulation.ik import ik_nearest
    from manipulation.kinematics import fk

    arm = WorldArm.from_scene(None, None)
    assert arm.query("contacts") == []
    obj = arm.query("objects")[0]
    T_ft = np.eye(4)
    T_ft[2, 3] = GRIPPER_TCP_OFFSET_M
    T = fk(DEFAULT_Q_RAD, T_ft)
    top = obj["aabb_max_world"][2]
    T[:3, 3] = [obj["center_world"][0], obj["center_world"][1], top + 0.05]
    q_above = ik_nearest(T, DEFAULT_Q_RAD, T_ft)
    T[2, 3] = obj["center_world"][2]  # the closed fingers down into the object
    q_into = ik_nearest(T, q_above, T_ft)
    assert q_above is not None and q_into is not None
    arm.command_fingers(0.0, 0.2, 20.0)
    arm.reset(q_above)
    _step(arm, q_above, 0.5)
    assert arm.query("contacts") == []  # closed fingers in the air touch nothing
    for s in np.linspace(0.0, 1.0, 200):
        _step(arm, (1 - s) * q_above + s * q_into, 0.01)
    log = arm.query("contacts")
    assert log and all(e.endswith(f" - {obj['name']}") for e in log), log
    n = len(log)
    _step(arm, q_into, 0.3)  # a contact that persists is not logged again
    assert len(arm.query("contacts")) == n
