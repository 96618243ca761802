"""`triangulang bench` and `triangulang episode` end to end (oracle, 1 worker, small)."""

import json
from pathlib import Path

import pytest

import sim.episodes.perception_modes as pm
from sim.cli import main

EPISODES = """
episodes:
  - id: pick-cube
    scene:
      objects:
        - {name: cube_0, class: cube, color: green, xy: [0.60, 0.05], yaw_deg: 20}
        - {name: ball_0, class: ball, color: yellow, xy: [0.62, -0.20]}
    command: "grab the green cube"
    expect: cube_0
  - id: absent
    scene:
      objects:
        - {name: ball_0, class: ball, color: yellow, xy: [0.62, -0.20]}
    command: "pick up the red mug"
    expect: null
  - id: crashes
    scene:
      objects:
        - {name: ball_0, class: ball, color: yellow, xy: [0.62, -0.20]}
    command: "pick up the ball, please"
    expect: ball_0
"""


class _CrashingOracle(pm.OracleMode):
    def locate(self, obs, parse):
        if "please" in parse.text:  # the crash trigger
            raise RuntimeError("perception exploded")
        return super().locate(obs, parse)


def _bench(tmp_path, *extra):
    return main(
        [
            "bench",
            "--episodes",
            str(tmp_path / "e.yaml"),
            "--perception",
            "oracle",
            "--workers",
            "1",
            "--hold-s",
            "0.2",
            "--out",
            str(tmp_path / "out"),
            *extra,
        ]
    )


def test_bench_writes_outputs_records_crash_and_resumes(tmp_path, monkeypatch):
    (tmp_path / "e.yaml").write_text(EPISODES)
    monkeypatch.setattr(pm, "build_mode", lambda spec: _CrashingOracle(spec.geometry))
    assert _bench(tmp_path) == 0
    out = tmp_path / "out"
    recs = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    by_id = {r["id"]: r for r in recs}
    assert set(by_id) == {"pick-cube", "absent", "crashes"}
    assert all(r["mode"] == "oracle" and r["variant"] == "oracle/calibrated" for r in recs)
    assert by_id["pick-cube"]["success"] and by_id["absent"]["failure"] == "not_found"
    assert (
        by_id["crashes"]["failure"] == "error" and "exploded" in by_id["crashes"]["failure_message"]
    )
    doc = json.loads((out / "summary.json").read_text())
    for key in (
        "episodes",
        "success_rate",
        "grounding_accuracy",
        "median_localization_error_m",
        "p90_localization_error_m",
        "median_grasp_error_m",
        "median_perception_s",
    ):
        assert key in doc and key in doc["by_mode"]["oracle/calibrated"]
        assert all(key in v for v in doc["by_command_type"].values())
    assert doc["episodes"] == 3 and abs(doc["success_rate"] - 2 / 3) < 1e-9
    assert "| oracle/calibrated |" in (out / "summary.md").read_text()
    assert (out / "error_cdf.png").stat().st_size > 1000 and (out / "success_by_type.png").exists()
    # a killed run: the last record torn in half; resume reruns only that one
    text = (out / "episodes.jsonl").read_text().splitlines()
    (out / "episodes.jsonl").write_text("\n".join(text[:2]) + "\n" + text[2][: len(text[2]) // 2])
    import sim.bench

    calls = []
    monkeypatch.setattr(sim.bench, "_WORKER", {})  # a fresh worker
    monkeypatch.setattr(pm, "build_mode", lambda spec: calls.append(spec) or _CrashingOracle())
    assert _bench(tmp_path, "--resume") == 0
    recs2 = [json.loads(line) for line in (out / "episodes.jsonl").read_text().splitlines()]
    assert sorted(r["id"] for r in recs2) == sorted(by_id) and len(calls) == 1
    assert recs2[:2] == recs[:2] and recs2[2]["id"] == recs[2]["id"]


def test_bench_unavailable_mode_lists_available(tmp_path, capsys):
    (tmp_path / "e.yaml").write_text(EPISODES)
    rc = main(
        [
            "bench",
            "--episodes",
            str(tmp_path / "e.yaml"),
            "--perception",
            "rbf",
            "--checkpoints",
            str(tmp_path),
            "--out",
            str(tmp_path / "o"),
        ]
    )
    assert rc == 2
    err = capsys.readouterr().out
    assert "decoder_rbf.pt" in err and "available modes" in err and "oracle" in err


def test_episode_cli_demo_and_bad_command(tmp_path, capsys):
    assert (
        main(["episode", "--perception", "oracle", "--hold-s", "0.2", "--out", str(tmp_path)]) == 0
    )
    out = capsys.readouterr().out
    assert "report.png" in out and "SUCCESS" in out
    rec = json.loads((tmp_path / "episode.json").read_text())
    assert rec["parse"]["relation"] is not None and rec["success"]
    assert main(["episode", "--command", "   ", "--out", str(tmp_path / "x")]) == 2
    assert "empty" in capsys.readouterr().err
    for bad in ("pick up the red violin", "don't grab the cube", "rm -f *.txt"):
        assert main(["episode", "--command", bad, "--out", str(tmp_path / "y")]) == 2
        assert "not understood" in capsys.readouterr().err
        rec = json.loads((tmp_path / "y" / "episode.json").read_text())
        assert rec["failure"] == "not_understood" and rec["motion"]["trace_samples"] == 0


def test_adhoc_command_expected_from_ground_truth(tmp_path, capsys):
    assert (
        main(
            [
                "episode",
                "--command",
                "please grab the purple plate",
                "--perception",
                "oracle",
                "--scene",
                str(Path(__file__).parents[2] / "scenes" / "tabletop.yaml"),
                "--hold-s",
                "0.2",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    rec = json.loads((tmp_path / "episode.json").read_text())
    assert rec["expected_object"] == "plate_0" and rec["success"]


@pytest.mark.parametrize("n", [3])
def test_random_episodes_are_held_out_and_consistent(n):
    from sim.episodes.generate import HELD_OUT_SEED, TRAIN_VAL_SEED_RANGES, generate_episodes
    from sim.episodes.grounding import ground, understand_command, visible_objects
    from sim.world import World

    specs = generate_episodes(n, HELD_OUT_SEED, ("qualifier", "relation", "absent"))
    assert [s.command_type for s in specs] == ["qualifier", "relation", "absent"]
    for s in specs:
        seed = int(s.source.split(":")[1])
        assert all(not lo <= seed < hi for lo, hi in TRAIN_VAL_SEED_RANGES)
        with World(s.scene_config()) as w:
            sc = w.capture_with_masks(w.fixed_camera_names)
            g = ground(
                understand_command(s.command),
                w.object_states(),
                visible_objects(sc.masks, sc.id_to_name),
            )
        assert g.name == s.expect
    assert specs == generate_episodes(n, HELD_OUT_SEED, ("qualifier", "relation", "absent"))
