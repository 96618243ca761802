"""benchmarks/robot_candidates.py counts the episodes whose candidates stand on the arm."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

from manipulation.kinematics import fk, home_q_rad

_BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(_BENCH))
import robot_candidates as rc  # noqa: E402


def _rec(success, *centres, refs=()):
    cands = [{"center_m": list(c)} for c in centres]
    detail = {"candidates": cands, "references": [{"center_m": list(c)} for c in refs]}
    return json.dumps({"success": success, "perception": {"detail": detail}})


def test_candidates_on_the_arm_are_counted_and_table_objects_are_not(tmp_path):
    flange = fk(home_q_rad())[:3, 3]  # the wrist, over the table at the home pose
    lines = [
        _rec(False, (0.6, 0.1, 0.05), flange),  # a target candidate on the arm
        _rec(True, (0.6, 0.1, 0.05), refs=[(0.0, 0.0, 0.05)]),  # a reference on the base
        _rec(True, (0.6, 0.1, 0.05), (0.7, -0.2, 0.03)),  # table objects only
        json.dumps({"success": False, "perception": None}),  # refused: nothing located
    ]
    assert rc.count(lines) == rc.ArmCount(4, 2, 1)
    path = tmp_path / "episodes.jsonl"
    path.write_text("\n".join(lines) + "\n")
    out = subprocess.run([sys.executable, str(_BENCH / "robot_candidates.py"), str(path)],
                         capture_output=True, text=True, check=True)  # fmt: skip
    assert "4 episodes, 2 with a candidate on the arm, 1 of them failed" in out.stdout
    bad = subprocess.run([sys.executable, str(_BENCH / "robot_candidates.py"), "nope.jsonl"],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode == 2 and bad.stdout.startswith("error: nope.jsonl")
