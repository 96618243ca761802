"""The robustness table (sim/robustness.py) and the shifted-world measurements (bench_world)."""

from __future__ import annotations

import json

from sim.robustness import ROWS, markdown, run_robustness, write_plot
from sim.shift import AXES


def test_rows_are_none_every_axis_and_all():
    assert ROWS == ("none", *AXES, "all")


def test_a_tiny_table_runs_end_to_end_and_resumes(tmp_path):
    doc = run_robustness(1, 2_000_000, tmp_path, modes=("oracle",), rows=("none", "lighting"),
                         hold_s=0.2, progress=False)  # fmt: skip
    assert set(doc["table"]) == {"none", "lighting"}
    cell = doc["table"]["lighting"]["oracle"]
    assert cell["episodes"] == 1 and cell["success_rate"] in (0.0, 1.0)
    assert json.loads((tmp_path / "robustness.json").read_text()) == doc
    md = (tmp_path / "robustness.md").read_text()
    assert md.count("\n| ") == 3 and "| lighting |" in md  # header + 2 rows
    summary = json.loads((tmp_path / "lighting" / "summary.json").read_text())
    assert summary["shift"] == "lighting"
    again = run_robustness(1, 2_000_000, tmp_path, modes=("oracle",), rows=("none", "lighting"),
                           hold_s=0.2, resume=True, progress=False)  # fmt: skip
    assert again["table"] == doc["table"]  # nothing re-run, the same figures


def test_markdown_and_plot_from_a_document(tmp_path):
    cell = {"episodes": 10, "success_rate": 0.9, "grounding_accuracy": 1.0,
            "median_localization_error_m": 0.0012, "p90_localization_error_m": 0.004,
            "median_grasp_error_m": 0.0008, "failures": {}}  # fmt: skip
    table = {r: {"trianguLang": cell, "oracle": cell} for r in ("none", "all")}
    doc = {"n": 10, "seed": 1, "geometry": "calibrated", "modes": ["trianguLang", "oracle"],
           "table": table}  # fmt: skip
    md = markdown(doc)
    assert "| none | 90.0% | 100.0% | 90.0% | 100.0% | 1.2 | 4.0 | 0.8 | 0.8 |" in md
    assert write_plot(tmp_path / "r.png", doc).stat().st_size > 5_000


def test_shifted_scenes_settle_still():
    from sim.bench_world import stability

    st = stability(2, 2_000_000)
    assert st.scenes == 2 and st.objects >= 14
    assert st.max_drift_m < 0.001 and not st.warnings
