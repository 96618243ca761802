"""bench-pick wiring and its summary arithmetic (the benchmark itself is run from the CLI)."""

import argparse

import pytest

from sim import bench_pick
from sim.cli import SUBCOMMANDS
from sim.cli import bench_pick as bench_pick_cli


def _rec(cls, ok, mode, err_m, moved=0.0, reason=None):
    return {"class": cls, "success": ok, "grasp_mode": mode, "err_h_grasp_m": err_m,
            "table_contact": False, "others_moved_m": moved, "reason": reason,
            "pick_success": ok, "wall_s": 1.0, "sim_s": 10.0, "physics_rtf": 20.0,
            "command_wall_s": 0.5}  # fmt: skip


def test_cli_entry_and_arguments():
    assert SUBCOMMANDS["bench-pick"][0] == "sim.cli.bench_pick"
    p = argparse.ArgumentParser()
    bench_pick_cli.add_arguments(p)
    a = p.parse_args(["--n", "3", "--seed", "7", "--workers", "2", "--noise-mm", "2"])
    assert (a.n, a.seed, a.workers, a.noise_mm, a.input, a.no_obstacles) == (
        3,
        7,
        2,
        2.0,
        "extent",
        False,
    )


def test_summary_separates_rim_and_body_errors():
    recs = [
        _rec("cube", True, "extent", 0.001),
        _rec("cube", True, "extent", 0.003),
        _rec("plate", True, "rim", 0.010),
        _rec("ball", False, "extent", 0.002, moved=0.02, reason="dropped"),
    ]
    s = bench_pick.summarize(recs, wall_s=2.0)
    assert s["success"] == 3 and s["success_rate"] == pytest.approx(0.75)
    assert s["err_h_body"]["n"] == 3 and s["err_h_body"]["median_mm"] == pytest.approx(2.0)
    assert s["err_h_rim"]["n"] == 1 and s["err_h_rim"]["median_mm"] == pytest.approx(10.0)
    assert s["per_class"]["cube"] == {"n": 2, "success": 2}
    assert s["failures"] == {"ball:dropped": 1} and s["neighbours_disturbed"] == 1
    assert s["sim_over_wall"] == pytest.approx(10.0)
