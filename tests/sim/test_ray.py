"""Benchmarks and data generation on Ray (a local Ray with 2 CPUs, started inside the test, no
network): the same results as the local pool, resume, a lost task recorded, a clear error
without Ray."""

from __future__ import annotations

import json
import os
import sys

import numpy as np
import pytest

from sim import datagen, executors
from sim.bench import run_bench
from sim.episodes.spec import parse_episodes

EPISODES = {
    "episodes": [
        {
            "id": "pick-cube",
            "scene": {"objects": [
                {"name": "cube_0", "class": "cube", "color": "green", "xy": [0.60, 0.05]},
                {"name": "ball_0", "class": "ball", "color": "yellow", "xy": [0.62, -0.20]},
            ]},
            "command": "grab the green cube",
            "expect": "cube_0",
        },
        {
            "id": "absent",
            "scene": {"objects": [
                {"name": "ball_0", "class": "ball", "color": "yellow", "xy": [0.62, -0.20]},
            ]},
            "command": "pick up the red mug",
            "expect": None,
        },
        {"id": "refused", "command": "don't pick up the cube", "expect": None,
         "expect_failure": "not_understood"},
    ]
}  # fmt: skip


def _strip(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if k != "timings_s"}


@pytest.fixture(scope="module")
def ray_local():
    ray, startup_s = executors.connect_ray(None, 2)
    assert ray.cluster_resources().get("CPU") == 2
    yield ray
    ray.shutdown()


def _bench(out, **kw):
    specs = parse_episodes(EPISODES)
    return run_bench(specs, ["oracle"], ["calibrated"], "fixed", 0.2, False, None, 1, 1,
                     kw.pop("resume", False), out, "test", progress=False, **kw)  # fmt: skip


@pytest.mark.timeout(300)
def test_a_bench_on_ray_gives_the_local_pools_records_and_resumes(ray_local, tmp_path):
    local = _bench(tmp_path / "local")
    on_ray = _bench(tmp_path / "ray", use_ray=True)
    assert on_ray.doc["executor"] == "ray" and on_ray.counts == (3, 1, 3)
    by_id = {r["id"]: _strip(r) for r in local.records}
    assert {r["id"]: _strip(r) for r in on_ray.records} == by_id
    assert by_id["pick-cube"]["success"] and by_id["refused"]["failure"] == "not_understood"
    # a killed run: the last record torn in half; resuming on Ray reruns only that episode
    jsonl = tmp_path / "ray" / "episodes.jsonl"
    lines = jsonl.read_text().splitlines()
    jsonl.write_text("\n".join(lines[:2]) + "\n" + lines[2][: len(lines[2]) // 2])
    again = _bench(tmp_path / "ray", use_ray=True, resume=True)
    assert again.counts == (3, 1, 1)
    assert {r["id"]: _strip(r) for r in again.records} == by_id
    assert len(jsonl.read_text().splitlines()) == 3


@pytest.mark.timeout(300)
def test_datagen_shards_on_ray_are_bit_identical(ray_local, tmp_path):
    kw = dict(n_scenes=3, n_views=2, seed=40, shard_size=2, show_progress=False)
    a = datagen.generate(tmp_path / "local", **kw)
    b = datagen.generate(tmp_path / "ray", **kw, use_ray=True)
    assert [p.name for p in a] == [p.name for p in b]
    for pa, pb in zip(a, b, strict=True):
        za, zb = np.load(pa), np.load(pb)
        assert sorted(za.files) == sorted(zb.files)
        for k in za.files:  # bit for bit (NaN padding included)
            assert za[k].dtype == zb[k].dtype and za[k].shape == zb[k].shape, (pa.name, k)
            assert za[k].tobytes() == zb[k].tobytes(), (pa.name, k)


def _die(job):
    os._exit(3)  # the worker process dies: Ray retries once, then reports it lost


@pytest.mark.timeout(300)
def test_a_task_whose_worker_dies_is_retried_once_then_recorded(ray_local):
    got = list(
        executors.map_unordered(
            _die, ["a", "b"], use_ray=True, on_error=lambda job, e: ("lost", job)
        )
    )
    assert sorted(r for _, r in got) == [("lost", "a"), ("lost", "b")]


def test_without_ray_the_flag_says_how_to_install_it(monkeypatch, tmp_path, capsys):
    from sim.cli import main

    monkeypatch.setitem(sys.modules, "ray", None)  # as if not installed
    with pytest.raises(executors.ExecutorError, match=r"triangulang\[ray\]"):
        executors.ray_module()
    (tmp_path / "e.json").write_text(json.dumps(EPISODES))
    rc = main(["bench", "--episodes", str(tmp_path / "e.json"), "--perception", "oracle",
               "--ray", "--out", str(tmp_path / "o")])  # fmt: skip
    assert rc == 2 and "triangulang[ray]" in capsys.readouterr().out
    rc = main(["datagen", "--scenes", "1", "--views", "1", "--ray", "--out", str(tmp_path / "d")])
    assert rc == 2 and "triangulang[ray]" in capsys.readouterr().out
