"""benchmarks/shift_failures.py splits a bench's records by what the command asks for."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
from pathlib import Path

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "shift_failures.py"
_spec = importlib.util.spec_from_file_location("shift_failures", _PATH)
sf = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sf)


def _rec(expected, success, failure=None, geometry="calibrated"):
    return {"mode": "trianguLang", "geometry": geometry, "expected_object": expected,
            "success": success, "failure": failure}  # fmt: skip


def test_records_split_into_novel_trained_and_nothing_to_pick():
    records = [
        _rec("banana_0", False, "not_understood"),
        _rec("banana_1", True),
        _rec("mug_0", False, "not_found"),
        _rec("mug_2", False, "not_found"),
        _rec(None, True),
        _rec("glass_0", True, geometry="posefree"),
    ]
    res = sf.split_failures(records, {"banana", "glass"})
    cal = res[("trianguLang", "calibrated")]
    assert (cal["novel class"]["n"], cal["novel class"]["success"]) == (2, 1)
    assert cal["novel class"]["failures"] == {"not_understood": 1}
    assert cal["trained class"]["failures"] == {"not_found": 2}
    assert cal["nothing to pick"]["success"] == 1
    assert res[("trianguLang", "posefree")]["novel class"]["n"] == 1


def test_the_cli_prints_a_table_and_refuses_a_bad_file(tmp_path):
    good = tmp_path / "episodes.jsonl"
    good.write_text("\n".join(json.dumps(r) for r in (_rec("apple_0", False, "ambiguous"),)))
    out = subprocess.run([sys.executable, str(_PATH), str(good), "--markdown"],
                         capture_output=True, text=True, check=True).stdout  # fmt: skip
    assert "| trianguLang/calibrated | novel class | 1 | 0.0% | ambiguous 1 |" in out
    bad = tmp_path / "bad.jsonl"
    bad.write_text("not json\n")
    run = subprocess.run([sys.executable, str(_PATH), str(bad)], capture_output=True, text=True)
    assert run.returncode == 1 and run.stderr.strip().startswith("error:")
    assert "Traceback" not in run.stderr
