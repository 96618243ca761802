"""benchmarks/paired_episodes.py pairs two runs of the same episodes and tests the changes."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

_BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
sys.path.insert(0, str(_BENCH))
import paired_episodes as pe  # noqa: E402


def test_the_sign_test_is_the_exact_binomial():
    assert pe.sign_test_p(0, 0) == 1.0
    assert pe.sign_test_p(5, 1) == (1 + 6 + 1 + 6) / 64  # 2 x P(X <= 1), n = 6
    assert pe.sign_test_p(10, 0) == 2 / 1024
    assert pe.sign_test_p(3, 3) == 1.0


def _write(path, rows):
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return str(path)


def _rec(i, expected, success, failure=None):
    return {"id": f"e{i}", "mode": "trianguLang", "geometry": "calibrated", "command": "c",
            "expected_object": expected, "success": success, "failure": failure}  # fmt: skip


def test_the_cli_counts_won_and_lost_episodes_per_group(tmp_path):
    before = [_rec(0, "banana_0", False, "not_found"), _rec(1, "mug_0", True),
              _rec(2, None, True), _rec(3, "mug_1", True)]  # fmt: skip
    after = [_rec(0, "banana_0", True), _rec(1, "mug_0", False, "wrong_object"),
             _rec(2, None, True), _rec(9, "cube_0", True)]  # fmt: skip
    out = subprocess.run(
        [sys.executable, str(_BENCH / "paired_episodes.py"), _write(tmp_path / "a.jsonl", before),
         _write(tmp_path / "b.jsonl", after), "--list"],
        capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    assert "3 episodes in both (1 / 1 in one)" in out
    assert "e0: not_found -> ok" in out and "e1: ok -> wrong_object" in out
    novel = next(line for line in out.splitlines() if line.startswith("novel class"))
    assert novel.split()[2:] == ["1", "0.0%", "100.0%", "1", "0"]
    assert "sign test over 2 changed episodes: p = 1.000" in out
    bad = subprocess.run([sys.executable, str(_BENCH / "paired_episodes.py"), "nope", "x"],
                         capture_output=True, text=True)  # fmt: skip
    assert bad.returncode != 0 and bad.stderr.strip() == "error: no file nope"
