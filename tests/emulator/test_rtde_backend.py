"""RTDEBackend (through the real ur_rtde client) against the emulator, faults included.

Numbers checked: moves end within 1 mm / 2 mrad; every injected fault gives a stop and a clear
BackendError within 1 s; no call blocks longer than 5 s.
"""

import threading
import time

import numpy as np
import pytest

pytestmark = pytest.mark.timeout(60)

pytest.importorskip("rtde_control")

from manipulation.backends import rtde as rtde_mod  # noqa: E402
from manipulation.backends.base import BackendError  # noqa: E402
from manipulation.backends.gripper_robotiq import RobotiqConfig, RobotiqGripper  # noqa: E402
from manipulation.backends.rtde import RTDEBackend, RTDEConfig  # noqa: E402
from manipulation.safety import SafetyViolation  # noqa: E402
from sim.emulator.process import EmulatorProcess, wait_until  # noqa: E402


@pytest.fixture(scope="module")
def cell():
    host = "127.0.0.4"
    with EmulatorProcess(host) as emu:
        be = RTDEBackend(RTDEConfig(host), gripper=RobotiqGripper(RobotiqConfig(host)))
        be.connect()
        try:
            yield emu, be
        finally:
            be.disconnect()


# The fault tests' watchdog: 0.4 s, not the default 0.2 s. On a loaded 2-core machine a kick
# came 0.26 s late once and the controller halted the move before the fault was injected (the
# watchdog itself is tested at its default: test_connect_sets_tcp_payload_and_watchdog,
# test_idle_relaxes_the_watchdog_between_moves_and_not_during_them).
FAULT_WATCHDOG_HZ = 2.5


def _fresh(host: str, watchdog_hz: float = 5.0):
    emu = EmulatorProcess(host).start()
    be = RTDEBackend(RTDEConfig(host, watchdog_hz=watchdog_hz))
    be.connect()
    return emu, be


def _raise_within(fn, fault, emu, delay_s: float = 0.3) -> tuple[float, str]:
    """Run fn (a move); once the arm moves, wait delay_s and inject fault().

    Returns (seconds from the fault to the BackendError, its message).
    """
    t_fault: list[float] = []

    def inject() -> None:
        if wait_until(lambda: emu.state()["moving"], 5.0):
            time.sleep(delay_s)
            t_fault.append(time.monotonic())
            fault()

    injector = threading.Thread(target=inject, daemon=True)
    injector.start()
    t0 = time.monotonic()
    with pytest.raises(BackendError) as info:
        fn()
    t_err = time.monotonic()
    injector.join(timeout=6.0)
    st = emu.state()
    assert t_fault, (
        f"the move ended before the fault: {info.value} {st['events']} "
        f"longest watchdog gap {max(st['kick_gaps_s'], default=0):.3f} s"
    )
    assert t_err - t0 < 5.0
    return t_err - t_fault[0], str(info.value)


def test_connect_sets_tcp_payload_and_watchdog(cell):
    emu, be = cell
    s = emu.state()
    assert s["program_running"] and s["payload_kg"] == pytest.approx(0.925)
    assert s["watchdog_period_s"] == pytest.approx(0.2)
    assert np.asarray(s["tcp_offset"])[2, 3] == pytest.approx(0.160)
    np.testing.assert_allclose(be.get_state().T_base_tcp, be.tcp_pose_for(s["q_rad"]), atol=1e-9)


def test_moves_reach_targets_within_1mm(cell):
    _, be = cell
    q = be.get_state().q_rad + np.array([0.15, 0.05, -0.05, 0.0, 0.1, 0.0])
    be.move_joints(q, 0.5, 1.0)
    assert np.max(np.abs(be.get_state().q_rad - q)) < 2e-3
    T = be.get_state().T_base_tcp.copy()
    T[:3, 3] += [0.03, -0.04, -0.05]
    be.move_linear(T, 0.1, 0.5)
    assert np.linalg.norm(be.get_state().T_base_tcp[:3, 3] - T[:3, 3]) < 1e-3


def test_context_manager_stops_and_disconnects():
    with EmulatorProcess("127.0.0.21") as emu:
        with RTDEBackend(RTDEConfig("127.0.0.21")) as be:
            assert be.is_connected and not be.get_state().protective_stop
        assert not be.is_connected
        assert wait_until(lambda: not emu.state()["program_running"], 1.0)
        with pytest.raises(BackendError, match="not connected"):
            be.get_state()


def test_gripper_through_the_backend(cell):
    emu, be = cell
    assert be.set_gripper(0.085) is False
    assert be.get_state().gripper_opening_m == pytest.approx(0.085, abs=1e-3)
    emu.place_object(140)  # an object about 38 mm wide
    try:
        assert be.set_gripper(0.0, speed_m_s=0.15, force_n=60.0) is True
        s = be.get_state()
        assert s.gripper_object_detected and 0.03 < s.gripper_opening_m < 0.045
    finally:
        emu.place_object(None)
        be.set_gripper(0.085)


def test_envelope_and_speed_caps_refuse_before_moving(cell):
    _, be = cell
    T = be.get_state().T_base_tcp.copy()
    T[2, 3] = -0.05  # below the table
    with pytest.raises(SafetyViolation, match="fingertip_height|workspace"):
        be.move_linear(T, 0.05, 0.5)
    T = be.get_state().T_base_tcp.copy()
    with pytest.raises(SafetyViolation, match="tcp_speed"):
        be.move_linear(T, 0.25, 0.5)  # over the conservative 0.1 m/s cap


def test_ctrl_c_stops_the_arm(cell, monkeypatch):
    emu, be = cell
    q_goal = be.get_state().q_rad + np.array([0.4, 0, 0, 0, 0, 0])
    calls = {"n": 0}
    real_sleep = time.sleep

    def sleep(s):
        calls["n"] += 1
        if calls["n"] == 30:
            raise KeyboardInterrupt
        real_sleep(s)

    monkeypatch.setattr(rtde_mod.time, "sleep", sleep)
    with pytest.raises(KeyboardInterrupt):
        be.move_joints(q_goal, 0.5, 1.0)
    monkeypatch.undo()
    assert wait_until(lambda: not emu.state()["moving"], 1.0)
    assert np.max(np.abs(be.get_state().q_rad - q_goal)) > 0.1  # halted short of the goal


@pytest.mark.parametrize(
    "fault,host", [("protective_stop", "127.0.0.6"), ("emergency_stop", "127.0.0.7")]
)
def test_safety_stop_mid_move_raises_within_1s(fault, host):
    emu, be = _fresh(host, FAULT_WATCHDOG_HZ)
    try:
        T = be.get_state().T_base_tcp.copy()
        T[2, 3] -= 0.15
        dt, msg = _raise_within(lambda: be.move_linear(T, 0.1, 0.5), lambda: emu.fault(fault), emu)
        assert dt < 1.0 and fault.split("_")[0] in msg
        assert wait_until(lambda: not emu.state()["moving"], 1.0)
        assert be.get_state().protective_stop == (fault == "protective_stop")
    finally:
        t0 = time.monotonic()
        be.disconnect()
        emu.stop()
        assert time.monotonic() - t0 < 5.0


@pytest.mark.parametrize("fault,host", [("drop_connection", "127.0.0.8"), ("stall", "127.0.0.9")])
def test_connection_faults_mid_move_raise_within_1s(fault, host):
    emu, be = _fresh(host, FAULT_WATCHDOG_HZ)
    kw = {"refuse_s": 10.0} if fault == "drop_connection" else {}
    try:
        T = be.get_state().T_base_tcp.copy()
        T[1, 3] += 0.15
        dt, msg = _raise_within(
            lambda: be.move_linear(T, 0.1, 0.5), lambda: emu.fault(fault, **kw), emu
        )
        assert dt < 1.0 and ("lost" in msg or "no robot data" in msg)
        # The kicks no longer arrive, so the controller's watchdog halts the arm.
        assert wait_until(lambda: not emu.state()["moving"], 1.0)
    finally:
        t0 = time.monotonic()
        try:
            be.disconnect()  # a dead connection may not close cleanly, but it must not hang
        except BackendError as err:
            assert "disconnect incomplete" in str(err)
        assert time.monotonic() - t0 < 5.0
        emu.stop()


def test_stalled_controller_connect_fails_clearly():
    with EmulatorProcess("127.0.0.10") as emu:
        emu.fault("stall")
        be = RTDEBackend(RTDEConfig("127.0.0.10", connect_timeout_s=1.0))
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="stalled"):
            be.connect()
        assert time.monotonic() - t0 < 5.0
        assert not be.is_connected


def test_nothing_listening_fails_at_once():
    be = RTDEBackend(RTDEConfig("127.0.0.11", reconnect_attempts=0))
    t0 = time.monotonic()
    with pytest.raises(BackendError, match="cannot reach"):
        be.connect()
    assert time.monotonic() - t0 < 2.0


def test_reconnect_after_a_dropped_connection():
    emu, be = _fresh("127.0.0.16")
    try:
        emu.fault("drop_connection", refuse_s=0.3)
        assert wait_until(lambda: not be.is_connected, 2.0)
        time.sleep(0.4)
        be.reconnect()
        q = be.get_state().q_rad + np.array([0.1, 0, 0, 0, 0, 0])
        be.move_joints(q, 0.5, 1.0)
        assert np.max(np.abs(be.get_state().q_rad - q)) < 2e-3
    finally:
        be.disconnect()
        emu.stop()


def _starve_kicks(be, s: float) -> None:
    """Hold the command lock for ``s`` seconds: the heartbeat thread cannot kick meanwhile
    (a process too busy to schedule it, as a forward pass on two cores can be)."""
    with be._lock:
        time.sleep(s)


def test_idle_relaxes_the_watchdog_between_moves_and_not_during_them():
    emu, be = _fresh("127.0.0.17")
    try:
        with be.idle():
            assert emu.state()["watchdog_period_s"] == pytest.approx(2.0)
            _starve_kicks(be, 0.6)  # three strict periods: tolerated while the arm holds still
            assert emu.state()["program_running"]
            seen, done = [], threading.Event()

            def watch() -> None:
                while not done.is_set():
                    st = emu.state()
                    if st["moving"]:
                        seen.append(st["watchdog_period_s"])
                    time.sleep(0.02)

            t = threading.Thread(target=watch, daemon=True)
            t.start()
            q = be.get_state().q_rad.copy()
            q[0] += 0.2
            be.move_joints(q, 0.5, 1.0)
            done.set()
            t.join(2.0)
            assert seen and seen == pytest.approx([0.2] * len(seen))  # strict while it moved
            assert emu.state()["watchdog_period_s"] == pytest.approx(2.0)
        assert emu.state()["watchdog_period_s"] == pytest.approx(0.2)
        _starve_kicks(be, 0.6)  # the same gap outside: the controller stops the program
        assert wait_until(lambda: not emu.state()["program_running"], 1.0)
        assert any("watchdog" in e for e in emu.state()["events"])
    finally:
        be.disconnect()
        emu.stop()


def test_idle_watchdog_must_not_be_stricter_than_the_moving_one():
    with pytest.raises(ValueError, match="idle_watchdog_hz"):
        RTDEConfig("127.0.0.17", watchdog_hz=5.0, idle_watchdog_hz=10.0)
