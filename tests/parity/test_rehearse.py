"""`rehearse`: the robot --execute route on an emulated cell, on hand-written episodes: RealSense
software devices through the SDK, the real ur_rtde client against the world emulator, the
Robotiq client; and a refusal that must not move the arm. Resumable."""

from __future__ import annotations

import json

import numpy as np
import pytest

from perception.localizer import Localizer
from sim.episodes.spec import EpisodeSpec
from sim.rehearse import RehearseConfig, run_rehearsal

pytestmark = [pytest.mark.timeout(300), pytest.mark.slow]

pytest.importorskip("rtde_control")


def test_a_rehearsed_pick_lifts_the_mug_and_a_refusal_moves_nothing(tmp_path):
    specs = (
        EpisodeSpec(id="mug", command="pick up the red mug", expect="mug_0"),
        EpisodeSpec(id="absent", command="pick up the purple banana", expect=None),
    )
    cfg = RehearseConfig(host="127.0.7.31", rerun=True)
    loc = Localizer.from_config()
    lines: list[str] = []
    s = run_rehearsal(specs, tmp_path, loc, cfg, say=lines.append)
    recs = [json.loads(x) for x in (tmp_path / "episodes.jsonl").read_text().splitlines()]
    mug, absent = recs
    assert mug["success"] and mug["lifted"] == ["mug_0"] and mug["exit_code"] == 0, mug
    assert mug["localization_error_m"] < 0.02 and mug["grasp_error_m"] < 0.02
    assert len(mug["confirmed"]) == 1 and mug["confirmed"][0].startswith("pick at")
    log = (tmp_path / "mug" / "robot.log").read_text()
    assert "capture: 4 views" in log and "views 640x480 -> 128x96 px" in log
    assert "REHEARSAL: confirmed automatically" in log and "pick: success" in log
    assert (tmp_path / "mug" / "plan.png").exists()
    # --rerun: the robot route's recording, with the arm's RTDE state stream while it moved
    rr_chunk = pytest.importorskip("rerun.chunk")
    rows: dict[str, int] = {}
    for c in rr_chunk.RrdReader(mug["rerun"]).stream().to_chunks():
        rows[c.entity_path] = rows.get(c.entity_path, 0) + c.num_rows
    for e in ("/world/cameras/front/image", "/world/perception/target/centroid",
              "/world/plan/grasp", "/outcome"):  # fmt: skip
        assert e in rows, e
    assert rows["/world/robot/tcp"] > 50  # polled at 20 Hz over the pick's moves
    assert absent["success"] and absent["lifted"] == [] and absent["confirmed"] == []
    assert not absent["target_found"] and absent["exit_code"] == 1
    assert s["episodes"] == 2 and s["success_rate"] == 1.0 and s["grounding_accuracy"] == 1.0
    assert json.loads((tmp_path / "summary.json").read_text())["success_rate"] == 1.0
    assert len(lines) == 2 and lines[0].endswith("ok")
    # resumed: nothing runs again, the same summary comes back
    again = run_rehearsal(specs, tmp_path, loc, cfg, say=lines.append)
    assert len(lines) == 2 and again["median_localization_error_m"] == pytest.approx(
        s["median_localization_error_m"]
    )
    assert np.isfinite(again["median_grasp_error_m"])
