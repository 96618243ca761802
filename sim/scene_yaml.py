"""Scene YAML parsing: every field type-checked, unknown keys refused, errors name the field.

The schema is documented by ``scenes/tabletop.yaml`` and the dataclasses in ``sim/scene.py``.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import yaml

from sim.cameras import CameraSpec, CameraSpecError
from sim.objects import Vocabulary, load_vocabulary
from sim.scene import (
    PICK_X_M,
    PICK_Y_M,
    TABLE_TEXTURES,
    LightSpec,
    ObjectSpec,
    RenderSpec,
    SampleSpec,
    SceneConfig,
    SceneError,
    TableSpec,
    default_scene_path,
    validate_objects,
)
from sim.sensor import CalibrationError, ColorNoise, DepthNoise, SensorSpec


class _Parser:
    def __init__(self, source: str) -> None:
        self.source = source

    def err(self, f: str, msg: str) -> SceneError:
        return SceneError(self.source, f, msg)

    def mapping(self, v, f: str, allowed: set[str]) -> dict:
        if not isinstance(v, dict):
            raise self.err(f, f"must be a mapping, got {type(v).__name__}")
        unknown = sorted(set(v) - allowed)
        if unknown:
            raise self.err(
                f"{f}.{unknown[0]}" if f else unknown[0], f"unknown key; allowed: {sorted(allowed)}"
            )
        return v

    def num(self, v, f: str, lo: float = -math.inf, hi: float = math.inf) -> float:
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise self.err(f, f"must be a number, got {v!r}")
        if not lo <= v <= hi:
            raise self.err(f, f"{v} outside [{lo}, {hi}]")
        return float(v)

    def integer(self, v, f: str, lo: int, hi: int) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.err(f, f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise self.err(f, f"{v} outside [{lo}, {hi}]")
        return v

    def vec(self, v, f: str, n: int, lo: float = -math.inf, hi: float = math.inf) -> tuple:
        if not isinstance(v, list | tuple) or len(v) != n:
            raise self.err(f, f"must be a list of {n} numbers, got {v!r}")
        return tuple(self.num(x, f"{f}[{i}]", lo, hi) for i, x in enumerate(v))

    def string(self, v, f: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.err(f, f"must be a non-empty string, got {v!r}")
        return v

    def names(self, v, f: str, allowed, every=None) -> tuple[str, ...]:
        """'all' (``every``, default all of ``allowed``) or a list of allowed names."""
        if v == "all":
            return tuple(sorted(allowed if every is None else every))
        if not isinstance(v, list) or not v:
            raise self.err(f, f"must be 'all' or a non-empty list from {sorted(allowed)}")
        for i, x in enumerate(v):
            if x not in allowed:
                raise self.err(f"{f}[{i}]", f"{x!r} unknown; allowed: {sorted(allowed)}")
        return tuple(v)


def parse_object(p: _Parser, d, f: str) -> ObjectSpec:
    keys = {"name", "class", "color", "xy", "yaw_deg", "size", "rgb", "finish", "on", "shape",
            "pattern"}  # fmt: skip
    if isinstance(d, dict) and True in d and "on" not in d:
        d = {("on" if k is True else k): v for k, v in d.items()}  # YAML 1.1 reads `on:` as true
    d = p.mapping(d, f, keys)
    raw = d.get("shape") or {}  # its keys are checked against the class (validate_objects)
    shape = p.mapping(raw, f"{f}.shape", set(raw) if isinstance(raw, dict) else set())
    for k in ("name", "class", "color", "xy"):
        if k not in d:
            raise p.err(f"{f}.{k}", "required")
    return ObjectSpec(
        name=p.string(d["name"], f"{f}.name"),
        cls=p.string(d["class"], f"{f}.class"),
        color=p.string(d["color"], f"{f}.color"),
        xy=p.vec(d["xy"], f"{f}.xy", 2),
        yaw_deg=p.num(d.get("yaw_deg", 0.0), f"{f}.yaw_deg", -360.0, 360.0),
        size=p.num(d.get("size", 1.0), f"{f}.size", 0.1, 10.0),
        rgb=p.vec(d["rgb"], f"{f}.rgb", 3, 0.0, 1.0) if "rgb" in d else None,
        finish=p.string(d.get("finish", "matte"), f"{f}.finish"),
        pattern=p.string(d.get("pattern", "plain"), f"{f}.pattern"),
        on=p.string(d["on"], f"{f}.on") if d.get("on") is not None else None,
        shape=tuple(
            (str(k), p.num(v, f"{f}.shape.{k}", 0.1, 10.0)) for k, v in sorted(shape.items())
        ),
    )


_SENSOR_PARTS = {"depth": DepthNoise, "color": ColorNoise, "calibration": CalibrationError}


def parse_sensor(p: _Parser, d) -> SensorSpec | None:
    """``sensor: {depth, color, calibration, mounted_blur_px}``: each part true (the defaults of
    sim.sensor), false, or a mapping overriding some of its fields (numbers); no section = exact
    images."""
    if d is None:
        return None
    d = p.mapping(d, "sensor", set(_SENSOR_PARTS) | {"mounted_blur_px"})
    parts = {}
    for key, cls in _SENSOR_PARTS.items():
        v = d.get(key, False)
        f = f"sensor.{key}"
        if v is False or v is None:
            parts[key] = None
        elif v is True:
            parts[key] = cls()
        else:
            fields = {x.name for x in dataclasses.fields(cls)}
            v = p.mapping(v, f, fields)
            parts[key] = cls(**{k: p.num(x, f"{f}.{k}", 0.0) for k, x in v.items()})
    blur = p.num(d.get("mounted_blur_px", 2.5), "sensor.mounted_blur_px", 0.0, 50.0)
    spec = SensorSpec(**parts, mounted_blur_px=blur)
    return None if spec.exact else spec


def parse_objects(items, source: str, field_prefix: str = "objects") -> tuple[ObjectSpec, ...]:
    """Parse and validate an object list (for episode files that override a scene's objects)."""
    p = _Parser(source)
    if not isinstance(items, list):
        raise p.err(field_prefix, f"must be a list, got {type(items).__name__}")
    objs = tuple(parse_object(p, d, f"{field_prefix}[{i}]") for i, d in enumerate(items))
    validate_objects(
        objs,
        f"{source} ({field_prefix})" if field_prefix != "objects" else source,
        load_vocabulary(),
    )
    return objs


def _parse_camera(p: _Parser, d, f: str, render: RenderSpec) -> CameraSpec:
    d = p.mapping(
        d, f, {"name", "pos", "look_at", "euler_deg", "fovy_deg", "width", "height", "mount"}
    )
    if "name" not in d:
        raise p.err(f"{f}.name", "required")
    name = p.string(d["name"], f"{f}.name")
    try:
        return CameraSpec(
            name=name,
            pos=p.vec(d.get("pos", [0.0, 0.0, 0.0]), f"{f}.pos", 3),
            fovy_deg=p.num(d.get("fovy_deg", 60.0), f"{f}.fovy_deg", 1.0, 170.0),
            width=p.integer(d.get("width", render.width), f"{f}.width", 8, 4096),
            height=p.integer(d.get("height", render.height), f"{f}.height", 8, 4096),
            look_at=p.vec(d["look_at"], f"{f}.look_at", 3) if "look_at" in d else None,
            euler_deg=p.vec(d["euler_deg"], f"{f}.euler_deg", 3) if "euler_deg" in d else None,
            mount=p.string(d["mount"], f"{f}.mount") if "mount" in d else None,
        )
    except CameraSpecError as e:
        raise p.err(f, str(e)) from e


def _parse_exclude(p: _Parser, v, vocab: Vocabulary) -> tuple[tuple[str, str], ...]:
    if not isinstance(v, list):
        raise p.err("sample.exclude", "must be a list of [class, colour] pairs")
    out = []
    for i, pair in enumerate(v):
        f = f"sample.exclude[{i}]"
        if not isinstance(pair, list) or len(pair) != 2:
            raise p.err(f, f"must be a [class, colour] pair, got {pair!r}")
        if pair[0] not in vocab.classes:
            raise p.err(f, f"class {pair[0]!r} unknown; allowed: {sorted(vocab.classes)}")
        if pair[1] not in vocab.colors:
            raise p.err(f, f"colour {pair[1]!r} unknown; allowed: {sorted(vocab.colors)}")
        out.append((str(pair[0]), str(pair[1])))
    return tuple(out)


def scene_from_dict(doc, source: str = "<dict>") -> SceneConfig:
    """Build a validated SceneConfig from a parsed scene document."""
    p = _Parser(source)
    vocab = load_vocabulary()
    doc = p.mapping(
        doc,
        "",
        {
            "name",
            "table",
            "lights",
            "render",
            "cameras",
            "objects",
            "sample",
            "robot",
            "physics",
            "sensor",
        },  # fmt: skip
    )
    t = p.mapping(
        doc.get("table", {}),
        "table",
        {"size_xy_m", "center_xy_m", "height_m", "thickness_m", "rgb", "texture"},
    )
    dt = TableSpec()
    table = TableSpec(
        size_xy_m=p.vec(t.get("size_xy_m", list(dt.size_xy_m)), "table.size_xy_m", 2, 0.2, 5.0),
        center_xy_m=p.vec(t.get("center_xy_m", list(dt.center_xy_m)), "table.center_xy_m", 2),
        height_m=p.num(t.get("height_m", dt.height_m), "table.height_m", 0.1, 2.0),
        thickness_m=p.num(t.get("thickness_m", dt.thickness_m), "table.thickness_m", 0.005, 0.3),
        rgb=p.vec(t.get("rgb", list(dt.rgb)), "table.rgb", 3, 0.0, 1.0),
        texture=t.get("texture", "none"),
    )
    if table.texture not in TABLE_TEXTURES:
        raise p.err("table.texture", f"{table.texture!r} unknown; allowed: {TABLE_TEXTURES}")
    half = np.asarray(table.size_xy_m) / 2
    c = np.asarray(table.center_xy_m)
    if np.any(c - half > [PICK_X_M[0], PICK_Y_M[0]]) or np.any(
        c + half < [PICK_X_M[1], PICK_Y_M[1]]
    ):
        raise p.err(
            "table",
            "the table top must cover the pickable area "
            f"x in {list(PICK_X_M)}, y in {list(PICK_Y_M)} [m]",
        )
    r = p.mapping(doc.get("render", {}), "render", {"width", "height", "shadow_size", "ambient"})
    render = RenderSpec(
        width=p.integer(r.get("width", 128), "render.width", 8, 4096),
        height=p.integer(r.get("height", 128), "render.height", 8, 4096),
        shadow_size=p.integer(r.get("shadow_size", 0), "render.shadow_size", 0, 8192),
        ambient=p.num(r.get("ambient", 0.35), "render.ambient", 0.0, 1.0),
    )
    lights = []
    for i, ld in enumerate(doc.get("lights", []) or []):
        f = f"lights[{i}]"
        ld = p.mapping(ld, f, {"name", "pos", "dir", "diffuse", "directional", "castshadow", "rgb"})
        lights.append(
            LightSpec(
                name=p.string(ld.get("name", f"light{i}"), f"{f}.name"),
                pos=p.vec(ld.get("pos", [0, 0, 2]), f"{f}.pos", 3),
                dir=p.vec(ld.get("dir", [0, 0, -1]), f"{f}.dir", 3),
                diffuse=p.num(ld.get("diffuse", 0.6), f"{f}.diffuse", 0.0, 1.0),
                directional=bool(ld.get("directional", True)),
                castshadow=bool(ld.get("castshadow", False)),
                rgb=p.vec(ld.get("rgb", [1.0, 1.0, 1.0]), f"{f}.rgb", 3, 0.0, 1.0),
            )
        )
    cams = doc.get("cameras", [])
    if not isinstance(cams, list):
        raise p.err("cameras", "must be a list of camera mappings")
    cameras = tuple(_parse_camera(p, cd, f"cameras[{i}]", render) for i, cd in enumerate(cams))
    objs = doc.get("objects", []) or []
    if not isinstance(objs, list):
        raise p.err("objects", "must be a list of object mappings")
    objects = tuple(parse_object(p, od, f"objects[{i}]") for i, od in enumerate(objs))
    sample = None
    if doc.get("sample") is not None:
        s = p.mapping(
            doc["sample"],
            "sample",
            {"count", "classes", "colors", "seed", "min_gap_m", "size_jitter", "exclude"},
        )
        if "count" not in s:
            raise p.err("sample.count", "required: [min, max]")
        cnt = p.vec(s["count"], "sample.count", 2, 0, 20)
        if cnt[0] > cnt[1] or any(int(v) != v for v in cnt):
            raise p.err("sample.count", f"{s['count']} must be integers [min, max], min <= max")
        sample = SampleSpec(
            count=(int(cnt[0]), int(cnt[1])),
            classes=p.names(
                s.get("classes", "all"), "sample.classes", vocab.classes, vocab.of_kind("base")
            ),  # fmt: skip
            colors=p.names(s.get("colors", "all"), "sample.colors", vocab.colors),
            seed=p.integer(s.get("seed", 0), "sample.seed", 0, 2**63 - 1),
            min_gap_m=p.num(s.get("min_gap_m", 0.02), "sample.min_gap_m", 0.0, 0.3),
            size_jitter=bool(s.get("size_jitter", True)),
            exclude=_parse_exclude(p, s.get("exclude", []), vocab),
        )
        for c in sample.classes:
            if not sample.colors_for(c):
                raise p.err("sample.exclude", f"excludes every colour of class {c!r}")
    phys = p.mapping(doc.get("physics", {}), "physics", {"timestep_s"})
    robot = doc.get("robot", True)
    if not isinstance(robot, bool):
        raise p.err("robot", f"must be true or false, got {robot!r}")
    return SceneConfig(
        name=p.string(doc.get("name", Path(source).stem), "name"),
        source=source,
        table=table,
        lights=tuple(lights),
        render=render,
        cameras=cameras,
        objects=objects,
        sample=sample,
        robot=robot,
        timestep_s=p.num(phys.get("timestep_s", 0.002), "physics.timestep_s", 1e-4, 0.01),
        sensor=parse_sensor(p, doc.get("sensor")),
    )


_MERGED_SECTIONS = ("table", "render", "physics")  # merged key by key; others replace


def read_scene_doc(src: Path, depth: int = 0) -> dict:
    """The scene document of ``src`` with its ``base`` file (relative path) merged under it."""
    if not src.is_file():
        raise SceneError(str(src), "file", "does not exist")
    try:
        doc = yaml.safe_load(src.read_text())
    except yaml.YAMLError as e:
        raise SceneError(str(src), "yaml", f"not valid YAML ({e})") from e
    if not isinstance(doc, dict) or "base" not in doc:
        return doc
    base_name = doc.pop("base")
    if not isinstance(base_name, str) or depth > 4:
        raise SceneError(
            str(src), "base", f"must name one scene file (no cycles), got {base_name!r}"
        )
    merged = dict(read_scene_doc(src.parent / base_name, depth + 1))
    for key, value in doc.items():
        if (
            key in _MERGED_SECTIONS
            and isinstance(value, dict)
            and isinstance(merged.get(key), dict)
        ):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


def load_scene(path: str | Path | None = None) -> SceneConfig:
    """Load and validate a scene file (default: the packaged ``scenes/tabletop.yaml``).

    A file may start from another one: ``base: tabletop.yaml`` (relative to the file) takes
    every section of that file; the file's own ``table``, ``render`` and ``physics`` keys
    override the base's key by key, other sections (``cameras``, ``objects``...) replace it.
    """
    src = Path(path) if path is not None else default_scene_path()
    return scene_from_dict(read_scene_doc(src), str(src))
