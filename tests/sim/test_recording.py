"""Rerun recordings (manipulation/recording.py): read back with Rerun's own reader."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import defaultdict

import numpy as np
import pytest

rr_chunk = pytest.importorskip("rerun.chunk")


def read_back(path) -> dict[str, list[dict]]:
    """entity path -> the rows of every chunk logged there (Rerun's RrdReader)."""
    out: dict[str, list[dict]] = defaultdict(list)
    for c in rr_chunk.RrdReader(path).stream().to_chunks():
        b = c.to_record_batch()
        keep = [
            n
            for n, f in zip(b.schema.names, b.schema, strict=True)
            if not str(f.type).startswith(("timestamp", "duration"))
        ]  # the time indexes
        cols = b.select(keep).to_pydict()
        for i in range(c.num_rows):
            out[c.entity_path].append({k: v[i] for k, v in cols.items()})
    return out


def value(rows, column: str):
    got = [r[column] for r in rows if r.get(column) is not None]
    assert got, column
    return np.asarray(got[-1], float)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    from sim.episodes.perception_modes import OracleMode
    from sim.episodes.run import EpisodeConfig, run_episode
    from sim.episodes.spec import default_episode
    from sim.world import World

    path = tmp_path_factory.mktemp("rr") / "demo.rrd"
    rec = run_episode(default_episode(), OracleMode(),
                      EpisodeConfig(hold_s=0.2, report=False, rerun=str(path)))  # fmt: skip
    with World(default_episode().scene_config()) as w:
        cap = w.capture_with_masks(w.fixed_camera_names).capture
    return rec, read_back(path), cap, path


def test_the_recording_has_every_part_under_its_frame(recorded):
    rec, data, cap, path = recorded
    for v in cap.views:
        for sub in ("", "/image", "/depth", "/masks/truth", "/masks/target"):
            assert f"/world/cameras/{v.name}{sub}" in data
    for e in ("/world/base", "/world/perception/target/centroid", "/world/perception/parse",
              "/world/plan/grasp", "/world/plan/pregrasp", "/world/plan/lift",
              "/world/robot/tcp", "/world/robot/links", "/robot/gripper_opening_m",
              "/outcome"):  # fmt: skip
        assert e in data, e
    assert rec["rerun"] == str(path) and path.stat().st_size < 20e6


def test_cameras_centroid_trajectory_and_outcome_match_the_episode(recorded):
    rec, data, cap, _ = recorded
    for v in cap.views:
        rows = data[f"/world/cameras/{v.name}"]
        K = value(rows, "Pinhole:image_from_camera").reshape(3, 3).T  # stored column-major
        assert np.allclose(K, v.K, atol=1e-5)
        R = value(rows, "Transform3D:mat3x3").reshape(3, 3).T
        t = value(rows, "Transform3D:translation").reshape(3)
        assert np.allclose(R, v.T_world_cam[:3, :3], atol=1e-5)
        assert np.allclose(t, v.T_world_cam[:3, 3], atol=1e-6)
    c = value(data["/world/perception/target/centroid"], "Points3D:positions").reshape(3)
    assert np.allclose(c, rec["predicted"]["centroid_m"], atol=1e-6)
    assert len(data["/world/robot/tcp"]) == rec["motion"]["trace_samples"] > 100
    assert len(data["/robot/q_rad/shoulder_pan_joint"]) == rec["motion"]["trace_samples"]
    outcome = json.loads(data["/outcome"][0]["TextDocument:text"][0])
    assert outcome["success"] == rec["success"] and outcome["failure"] == rec["failure"]


def blueprint_rows(path) -> list[dict]:
    """The rows of the recording's own layout (its blueprint store), time columns left out."""
    reader = rr_chunk.RrdReader(path)
    (store,) = reader.blueprints()
    rows = []
    for c in reader.stream(store=store).to_chunks():
        b = c.to_record_batch()
        keep = [n for n, f in zip(b.schema.names, b.schema, strict=True)
                if not str(f.type).startswith(("timestamp", "duration"))]  # fmt: skip
        cols = b.select(keep).to_pydict()
        rows += [{k: v[i] for k, v in cols.items()} for i in range(c.num_rows)]
    return rows


def test_the_recording_carries_a_layout_with_a_view_per_camera(recorded):
    _, _, cap, path = recorded
    rows = blueprint_rows(path)
    views = {(r["ViewBlueprint:class_identifier"][0], r["ViewBlueprint:space_origin"][0])
             for r in rows if r.get("ViewBlueprint:space_origin")}  # fmt: skip
    for v in cap.views:
        assert ("2D", f"world/cameras/{v.name}") in views
    assert ("3D", "world") in views and ("TextDocument", "outcome") in views
    queries = [r["ViewContents:query"] for r in rows if r.get("ViewContents:query")]
    hidden = [q for q in queries if "+ $origin/**" in q]  # the 3D view's contents
    assert len(hidden) == 1
    for v in cap.views:  # images and depth clouds stay out of the 3D view
        assert f"- $origin/cameras/{v.name}/depth" in hidden[0]


def test_without_the_flag_rerun_is_never_imported():
    code = (
        "import sys\n"
        "from sim.episodes.perception_modes import OracleMode\n"
        "from sim.episodes.run import EpisodeConfig, run_episode\n"
        "from sim.episodes.spec import default_episode\n"
        "run_episode(default_episode(), OracleMode(), EpisodeConfig(hold_s=0.1, report=False))\n"
        "print('rerun' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == "False"


def test_a_missing_sdk_is_a_one_line_error(monkeypatch, tmp_path, capsys):
    from manipulation.recording import RecordingUnavailable, open_recording
    from sim.cli import main

    monkeypatch.setitem(sys.modules, "rerun", None)  # import rerun -> ImportError
    with pytest.raises(RecordingUnavailable, match="pip install 'triangulang\\[rerun\\]'"):
        open_recording(tmp_path / "x.rrd")
    assert main(["episode", "--perception", "oracle", "--rerun", str(tmp_path / "x.rrd"),
                 "--out", str(tmp_path / "ep")]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("error: --rerun needs the optional rerun-sdk")
    assert not (tmp_path / "ep").exists()  # nothing ran


def test_bench_records_only_the_failed_episodes(tmp_path):
    from sim.cli import main

    ep = tmp_path / "e.yaml"
    ep.write_text(
        "episodes:\n"
        "- {id: good, command: pick up the cube to the right of the mug, expect: cube_0}\n"
        "- {id: bad, command: pick up the cube to the right of the mug, expect: ball_0}\n"
    )
    out = tmp_path / "rr"
    assert main(["bench", "--episodes", str(ep), "--perception", "oracle", "--hold-s", "0.2",
                 "--rerun-failures", str(out), "--out", str(tmp_path / "b")]) == 0  # fmt: skip
    files = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.rrd"))
    assert files == ["oracle_calibrated/bad.rrd"]
    outcome = json.loads(read_back(out / files[0])["/outcome"][0]["TextDocument:text"][0])
    assert outcome["failure"] == "wrong_object"
