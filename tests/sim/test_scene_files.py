"""Scene files: loading, typed errors for bad files, sampling bounds and overlaps."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from sim.objects import load_vocabulary
from sim.scene import (
    PICK_X_M,
    PICK_Y_M,
    SampleSpec,
    SceneError,
    default_scene_path,
    object_radius_m,
    resolve_objects,
    sample_objects,
)
from sim.scene_yaml import load_scene, parse_objects

SCENES = sorted(default_scene_path().parent.glob("*.yaml"))
SCENES = [p for p in SCENES if p.name != "objects.yaml"]


def _doc() -> dict:
    return yaml.safe_load(default_scene_path().read_text())


def _write(tmp_path: Path, doc: dict) -> Path:
    p = tmp_path / "bad_scene.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def test_default_scene_has_rig_and_objects():
    cfg = load_scene()
    names = [c.name for c in cfg.cameras]
    assert "front" in names and "wrist" in names
    fixed = [c for c in cfg.cameras if c.mount is None]
    assert len(fixed) >= 4
    front = cfg.camera("front")
    assert front.pos[0] < 0.0  # behind the base
    assert front.R_parent_cam()[0, 2] > 0.7  # optical axis mostly along +x
    centre = np.array([0.65, 0.0, 0.0])
    for c in fixed:
        assert 0.6 <= np.linalg.norm(np.subtract(c.pos, centre)) <= 1.0, c.name
    assert cfg.camera("wrist").mount == "wrist_cam_mount"
    assert len(cfg.objects) == 8 and {o.cls for o in cfg.objects} == set(
        load_vocabulary().of_kind("base")
    )


def _mutations():
    """(description, mutate(doc), field the error must name)."""

    def obj(i, **kw):
        def f(d):
            d["objects"][i].update(kw)

        return f

    def set_key(path, value):
        def f(d):
            node = d
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = value

        return f

    return [
        ("unknown class", obj(0, **{"class": "trombone"}), "objects[0].class"),
        ("unknown colour", obj(1, color="teal"), "objects[1].color"),
        ("xy outside", obj(2, xy=[1.2, 0.0]), "objects[2].xy"),
        ("xy wrong length", obj(2, xy=[0.5]), "objects[2].xy"),
        ("overlap", obj(1, xy=[0.58, 0.21]), "objects[1].xy"),
        ("size out of range", obj(3, size=3.0), "objects[3].size"),
        ("duplicate name", obj(3, name="mug_0"), "objects[3].name"),
        ("bad yaw type", obj(0, yaw_deg="thirty"), "objects[0].yaw_deg"),
        ("unknown object key", obj(0, colour="red"), "objects[0].colour"),
        ("unknown top key", set_key(["lightz"], []), "lightz"),
        ("bad fovy", lambda d: d["cameras"][0].update(fovy_deg=500), "cameras[0].fovy_deg"),
        ("camera needs a pose", lambda d: d["cameras"][1].pop("look_at"), "cameras[1]"),
        ("bad width type", set_key(["render", "width"], 12.5), "render.width"),
        ("table too small", set_key(["table", "size_xy_m"], [0.5, 0.5]), "table"),
        ("robot not bool", set_key(["robot"], "yes"), "robot"),
        ("bad table texture", set_key(["table", "texture"], "wood"), "table.texture"),
        (
            "sample bad class",
            set_key(["sample"], {"count": [1, 2], "classes": ["mugg"]}),
            "sample.classes[0]",
        ),
        ("sample bad count", set_key(["sample"], {"count": [3, 1]}), "sample.count"),
        (
            "sample bad exclude",
            set_key(["sample"], {"count": [1, 2], "exclude": [["mug", "pink"]]}),
            "sample.exclude[0]",
        ),
    ]


@pytest.mark.parametrize("desc,mutate,field", _mutations(), ids=[m[0] for m in _mutations()])
def test_bad_scene_file_names_file_and_field(tmp_path, desc, mutate, field):
    doc = _doc()
    mutate(doc)
    path = _write(tmp_path, doc)
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert e.value.field == field, str(e.value)
    assert str(path) in str(e.value) and field in str(e.value)


def test_error_lists_allowed_values(tmp_path):
    doc = _doc()
    doc["objects"][0]["class"] = "trombone"
    with pytest.raises(SceneError, match="allowed: .*'bowl'.*'mug'"):
        load_scene(_write(tmp_path, doc))


def test_missing_and_invalid_yaml(tmp_path):
    with pytest.raises(SceneError, match="does not exist"):
        load_scene(tmp_path / "nope.yaml")
    p = tmp_path / "broken.yaml"
    p.write_text("objects: [unclosed\n")
    with pytest.raises(SceneError) as e:
        load_scene(p)
    assert e.value.field == "yaml"


def test_parse_objects_for_episode_files():
    objs = parse_objects(
        [{"name": "mug_a", "class": "mug", "color": "red", "xy": [0.6, 0.2]}],
        "episodes.yaml",
        "episodes[3].scene.objects",
    )
    assert objs[0].cls == "mug"
    with pytest.raises(SceneError) as e:
        parse_objects(
            [{"name": "a", "class": "mug", "color": "red", "xy": [0.1, 0.2]}],
            "episodes.yaml",
            "episodes[3].scene.objects",
        )
    assert "episodes[3].scene.objects" in str(e.value)


@pytest.mark.parametrize("path", SCENES, ids=[p.name for p in SCENES])
def test_every_scene_file_loads(path):
    cfg = resolve_objects(load_scene(path), seed=3)
    assert cfg.cameras and cfg.objects


@settings(max_examples=25, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    lo=st.integers(0, 6),
    extra=st.integers(0, 6),
    gap=st.floats(0.0, 0.05),
)
def test_sampling_in_bounds_without_overlap(seed, lo, extra, gap):
    vocab = load_vocabulary()
    spec = SampleSpec(
        (lo, lo + extra), tuple(sorted(vocab.classes)), tuple(sorted(vocab.colors)), min_gap_m=gap
    )
    objs = sample_objects(spec, np.random.default_rng(seed), vocab)
    again = sample_objects(spec, np.random.default_rng(seed), vocab)
    assert objs == again  # deterministic by seed
    assert len(objs) <= lo + extra
    assert len(objs) >= lo  # the area has room for 6 objects at any gap up to 5 cm
    radii = [object_radius_m(o, vocab) for o in objs]
    for o, r in zip(objs, radii, strict=True):
        assert PICK_X_M[0] + r - 1e-4 <= o.xy[0] <= PICK_X_M[1] - r + 1e-4
        assert PICK_Y_M[0] + r - 1e-4 <= o.xy[1] <= PICK_Y_M[1] - r + 1e-4
        lo_s, hi_s = vocab.classes[o.cls].size_range
        assert lo_s <= o.size <= hi_s
    for i in range(len(objs)):
        for j in range(i):
            d = math.dist(objs[i].xy, objs[j].xy)
            assert d >= radii[i] + radii[j] + gap - 2e-4
    assert len({o.name for o in objs}) == len(objs)


def test_sampling_honours_excluded_pairs():
    vocab = load_vocabulary()
    held_out = tuple((c, "red") for c in vocab.classes) + (("mug", "blue"),)
    spec = SampleSpec(
        (8, 8), tuple(sorted(vocab.classes)), tuple(sorted(vocab.colors)), exclude=held_out
    )
    seen = set()
    for seed in range(30):
        seen |= {(o.cls, o.color) for o in sample_objects(spec, np.random.default_rng(seed), vocab)}
    assert seen and not seen & set(held_out)


def test_base_scene_is_merged(tmp_path):
    p = tmp_path / "derived.yaml"
    p.write_text(
        f"base: {default_scene_path()}\nname: derived\ntable: {{texture: speckle}}\n"
        "objects:\n  - {name: a, class: cube, color: red, xy: [0.6, 0.0]}\n"
    )
    cfg = load_scene(p)
    base = load_scene()
    assert cfg.name == "derived" and cfg.cameras == base.cameras
    assert cfg.table.texture == "speckle" and cfg.table.size_xy_m == base.table.size_xy_m
    assert [o.name for o in cfg.objects] == ["a"]
    p.write_text("base: missing.yaml\n")
    with pytest.raises(SceneError, match="missing.yaml: file: does not exist"):
        load_scene(p)
