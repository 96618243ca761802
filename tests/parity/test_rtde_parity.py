"""sim.rtde_parity: the pick config respects the real-robot caps, and one language episode on
SimBackend and through ur_rtde + the world-backed emulator ends alike (issue 7's number)."""

import math

import numpy as np
import pytest

from manipulation.backends.rtde import conservative_safety
from sim import cli
from sim.rtde_parity import ParityConfig, rtde_pick_config, run_parity


def test_pick_config_within_real_robot_caps():
    cfg, s = rtde_pick_config(), conservative_safety()
    assert cfg.safety == s
    assert cfg.joint_speed_rad_s <= min(s.joint_max_speed_rad_s)
    assert cfg.joint_accel_rad_s2 <= min(s.joint_max_accel_rad_s2)
    assert cfg.approach_speed_m_s <= s.max_tcp_speed_m_s
    assert cfg.linear_accel_m_s2 <= s.max_tcp_accel_m_s2
    if hasattr(cfg, "transit_speed_m_s"):
        assert cfg.transit_speed_m_s <= s.max_tcp_speed_m_s


def test_config_validation_and_cli_entry():
    with pytest.raises(ValueError, match="grasp_tol_m"):
        ParityConfig(grasp_tol_m=0.0)
    with pytest.raises(ValueError, match="hold_s"):
        ParityConfig(hold_s=math.nan)
    assert cli.SUBCOMMANDS["rtde-parity"][0] == "sim.cli.rtde_parity"


@pytest.mark.slow
@pytest.mark.timeout(150)
def test_demo_episode_parity(ports_free):
    r = run_parity(
        "could you pick up the cube to the right of the mug, please",
        config=ParityConfig(host="127.0.7.13", hold_s=0.5),
    )
    assert r.status == "found" and r.chosen_object == r.expected_object == "cube_0"
    assert r.world_match_m < 1e-6  # both worlds start identical
    for run in (r.sim, r.rtde):
        assert run.success, run.message
        assert run.lifted == ("cube_0",) and run.held and run.detected
        assert not run.table_contact and run.warnings == {}
    assert r.same_object
    assert r.grasp_delta_m <= 0.002 and r.grasp_delta_reported_m <= 0.002
    # the backends agree on the opening the cube held the fingers at (POS resolution 0.33 mm)
    assert abs(r.sim.opening_m - r.rtde.opening_m) < 0.002
    assert np.linalg.norm(r.rtde.tcp_close_m - r.target_m) < 0.03
    assert r.ok
    assert r.to_json()["rtde"]["lifted"] == ["cube_0"]
    assert ports_free("127.0.7.13")  # the emulator is gone
