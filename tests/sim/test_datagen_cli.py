"""Data generation shards (format, determinism, resume) and the render / bench-sim commands."""

from __future__ import annotations

import argparse
import json

import numpy as np
import pytest

from sim import datagen
from sim.cameras import unproject
from sim.cli import render as render_cli


def _gen(out, **kw):
    args = dict(n_scenes=3, n_views=6, seed=40, shard_size=2, show_progress=False)
    args.update(kw)
    return datagen.generate(out, **args)


def test_shards_format_and_geometry(tmp_path):
    paths = _gen(tmp_path / "d")
    assert [p.name for p in paths] == ["shard_00000.npz", "shard_00001.npz"]
    z = np.load(paths[0])
    S, V, H, W = 2, 6, 128, 128
    assert z["rgb"].shape == (S, V, H, W, 3) and z["rgb"].dtype == np.uint8
    assert z["depth_u16"].shape == (S, V, H, W) and z["mask"].shape == (S, V, H, W)
    assert z["K"].shape == (S, V, 3, 3) and z["T_world_cam"].shape == (S, V, 4, 4)
    assert list(z["view_names"][:4]) == ["front", "left", "right", "back"]
    assert list(z["seeds"]) == [40, 41]
    assert np.load(paths[1])["rgb"].shape[0] == 1  # the last shard holds the remainder
    for s in range(S):
        objs = json.loads(str(z["objects_json"][s]))
        assert len(objs) == z["n_objects"][s] >= 3
        classes = [str(c) for c in z["classes"]]
        assert [classes[i] for i in z["obj_class"][s][: len(objs)]] == [o["class"] for o in objs]
        assert np.all(z["obj_class"][s][len(objs) :] == -1)
        # random views differ from the fixed ones and masked pixels land in the object's box
        assert not np.allclose(z["T_world_cam"][s, 4], z["T_world_cam"][s, 5])
        for v in range(V):
            depth = z["depth_u16"][s, v] * float(z["depth_scale_m"])
            for j, o in enumerate(objs):
                vv, uu = np.nonzero(z["mask"][s, v] == j + 1)
                if len(uu) == 0:
                    continue
                p = unproject(
                    z["K"][s, v].astype(float),
                    z["T_world_cam"][s, v],
                    np.stack([uu, vv], 1),
                    depth[vv, uu],
                )
                assert np.all(p >= np.array(o["aabb_min_world"]) - 3e-3)
                assert np.all(p <= np.array(o["aabb_max_world"]) + 3e-3)


def test_deterministic_and_resumable(tmp_path):
    a = _gen(tmp_path / "a", n_scenes=2, n_views=5, shard_size=1)
    b = _gen(tmp_path / "b", n_scenes=2, n_views=5, shard_size=1)
    za, zb = np.load(a[0]), np.load(b[0])
    for k in ("rgb", "depth_u16", "mask", "T_world_cam"):
        assert np.array_equal(za[k], zb[k]), k
    mtime = a[0].stat().st_mtime_ns
    a[1].unlink()  # a killed run: one shard missing
    again = _gen(tmp_path / "a", n_scenes=2, n_views=5, shard_size=1)
    assert a[0].stat().st_mtime_ns == mtime and again[1].exists()
    assert np.array_equal(np.load(again[1])["rgb"], np.load(b[1])["rgb"])
    assert not list((tmp_path / "a").glob("*.tmp*"))
    with pytest.raises(ValueError, match="views"):
        _gen(tmp_path / "a", n_scenes=2, n_views=4, shard_size=1)


def test_render_command_writes_capture_and_sheet(tmp_path):
    from perception.capture import Capture

    args = argparse.Namespace(
        scene=None, seed=None, out=str(tmp_path / "r"), cameras=None, width=None, height=None
    )
    assert render_cli.run(args) == 0
    cap = Capture.load(tmp_path / "r")
    assert len(cap) == 5 and cap.has_depth and cap.has_poses
    assert (tmp_path / "r" / "contact_sheet.png").stat().st_size > 1000
    assert cap.meta["instance_ids"]["1"] == "mug_0"


@pytest.mark.slow
def test_bench_sim_reports_measurements(tmp_path):
    from sim.cli import bench_sim

    out = tmp_path / "bench.json"
    rc = bench_sim.run(argparse.Namespace(scene=None, json=str(out), seconds=0.2))
    res = json.loads(out.read_text())
    assert rc == 0, res
    assert res["views_per_s_128"] > 0 and res["physics_rtf"] > 0 and res["deterministic"]


def test_shifted_shards_record_the_shift_and_keep_truth_exact(tmp_path):
    plain = np.load(_gen(tmp_path / "a", n_scenes=1, n_views=4, shard_size=1)[0])
    paths = _gen(tmp_path / "b", n_scenes=1, n_views=4, shard_size=1, shift=("clutter", "noise"))
    z = np.load(paths[0])
    man = json.loads((tmp_path / "b" / "manifest.json").read_text())
    assert man["shift"] == ["clutter", "noise"]
    assert "shift" not in json.loads((tmp_path / "a" / "manifest.json").read_text())
    assert z["n_objects"][0] >= 7 > plain["n_objects"][0] - 2  # cluttered
    assert (z["depth_u16"] == 0).mean() > (plain["depth_u16"] == 0).mean()  # invalid pixels
    classes = [str(c) for c in z["classes"]]
    assert classes[:8] == sorted(["mug", "bowl", "cube", "ball", "bottle", "can", "plate", "box"])
    with pytest.raises(ValueError, match="other parameters"):
        _gen(tmp_path / "b", n_scenes=1, n_views=4, shard_size=1)  # the shift is a parameter


def test_wrist_viewpoints_are_close_views_without_the_rig(tmp_path):
    paths = _gen(tmp_path / "w", n_scenes=1, n_views=4, shard_size=1, viewpoints="wrist")
    z = np.load(paths[0])
    assert [str(n) for n in z["view_names"]] == ["rand0", "rand1", "rand2", "rand3"]
    assert json.loads((tmp_path / "w" / "manifest.json").read_text())["viewpoints"] == "wrist"
    lo, hi = datagen.VIEWPOINTS["wrist"].dist_m
    for T in z["T_world_cam"][0]:
        # the optical axis meets the table at the look-at point, lo-hi metres away
        p, axis = T[:3, 3], T[:3, 2]
        dist = -p[2] / axis[2] * np.linalg.norm(axis)
        assert lo - 1e-6 <= dist <= hi + 1e-6
    fovy = np.degrees(2 * np.arctan(z["K"][0, :, 1, 2] / z["K"][0, :, 1, 1]))
    assert np.all((fovy > 39.0) & (fovy < 76.0))
    with pytest.raises(ValueError, match="other parameters"):
        _gen(tmp_path / "w", n_scenes=1, n_views=4, shard_size=1)  # viewpoints are a parameter
    with pytest.raises(ValueError, match="viewpoints"):
        _gen(tmp_path / "x", n_scenes=1, n_views=4, viewpoints="drone")
