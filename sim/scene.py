"""Scene configs: dataclasses, validation, object sampling (loading: sim/scene_yaml.py).

Frames: world = robot base frame (x forward across the table, y left, z up, table top z = 0).
A scene file holds ``name``, ``table``, ``lights``, ``render``, ``cameras``, ``objects`` (explicit)
and/or ``sample`` (sampled objects), ``robot`` and ``physics``; see ``scenes/tabletop.yaml``.
Every bad field raises ``SceneError`` naming the file, the field and what is allowed.
"""

from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from sim.appearance import FINISHES, in_shade_range
from sim.cameras import CameraSpec
from sim.objects import (
    PATTERNS,
    SUPPORT_CLASSES,
    Vocabulary,
    class_geoms,
    footprint_radius_m,
    load_vocabulary,
    object_geoms,
    support_surface,
)
from sim.sensor import SensorSpec

PICK_X_M = (0.40, 0.90)  # pickable area in the base frame [m]
PICK_Y_M = (-0.40, 0.40)
TABLE_TEXTURES = ("none", "speckle")
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


class SceneError(ValueError):
    """A scene file or config is invalid: ``source``, ``field`` and the message say what and why."""

    def __init__(self, source: str, field_name: str, message: str) -> None:
        self.source, self.field = source, field_name
        super().__init__(f"{source}: {field_name}: {message}")


@dataclass(frozen=True)
class TableSpec:
    """size_xy_m: (2,) top extent; center_xy_m: (2,) top centre; height_m: top above the floor.

    texture: "none" (plain colour) or "speckle" (default: non-repeating grey speckle from
    sim.textures, features for pose-free geometry / structure from motion).
    """

    size_xy_m: tuple[float, float] = (1.40, 1.40)
    center_xy_m: tuple[float, float] = (0.40, 0.0)
    height_m: float = 0.75
    thickness_m: float = 0.04
    rgb: tuple[float, float, float] = (0.55, 0.42, 0.30)
    texture: str = "speckle"


@dataclass(frozen=True)
class LightSpec:
    name: str
    pos: tuple[float, float, float]
    dir: tuple[float, float, float] = (0.0, 0.0, -1.0)
    diffuse: float = 0.6
    directional: bool = True
    castshadow: bool = False
    rgb: tuple[float, float, float] = (1.0, 1.0, 1.0)  # light colour (multiplies diffuse)


@dataclass(frozen=True)
class RenderSpec:
    """width, height: default resolution [px]; shadow_size 0 turns shadow maps off."""

    width: int = 128
    height: int = 128
    shadow_size: int = 0
    ambient: float = 0.35


@dataclass(frozen=True)
class ObjectSpec:
    """One object: xy [m] of the footprint centre in the base frame, yaw [deg], size = scale.

    rgb: a shade of its colour name (linear RGB in [0, 1]; None = the name's own rgb, see
    sim/appearance.py for the shades each name allows); finish: "matte" or "glossy";
    on: the name of an object (plate, bowl, box) it rests on or in, instead of the table;
    shape: factors on some of its class's shape parameters, within the class's ``variation``.
    """

    name: str
    cls: str
    color: str
    xy: tuple[float, float]
    yaw_deg: float = 0.0
    size: float = 1.0
    rgb: tuple[float, float, float] | None = None
    finish: str = "matte"
    on: str | None = None
    shape: tuple[tuple[str, float], ...] = ()  # (parameter, factor): see objects.yaml variation
    pattern: str = "plain"  # plain, stripes or two_tone (sim.objects.pattern_colours)


@dataclass(frozen=True)
class SampleSpec:
    """count: (min, max) inclusive; classes/colors: allowed names; min_gap_m between footprints."""

    count: tuple[int, int]
    classes: tuple[str, ...]
    colors: tuple[str, ...]
    seed: int = 0
    min_gap_m: float = 0.02
    size_jitter: bool = True
    exclude: tuple[tuple[str, str], ...] = ()  # (class, colour) pairs never drawn (held out)

    def colors_for(self, cls: str) -> tuple[str, ...]:
        return tuple(c for c in self.colors if (cls, c) not in self.exclude)


@dataclass(frozen=True)
class SceneConfig:
    name: str
    source: str
    table: TableSpec = field(default_factory=TableSpec)
    lights: tuple[LightSpec, ...] = ()
    render: RenderSpec = field(default_factory=RenderSpec)
    cameras: tuple[CameraSpec, ...] = ()
    objects: tuple[ObjectSpec, ...] = ()
    sample: SampleSpec | None = None
    robot: bool = True
    timestep_s: float = 0.002
    sensor: SensorSpec | None = None  # None: exact images, depth and calibration

    def __post_init__(self) -> None:
        names = [c.name for c in self.cameras]
        if len(set(names)) != len(names):
            raise SceneError(self.source, "cameras", f"camera names must be unique: {names}")
        validate_objects(self.objects, self.source, load_vocabulary())

    def with_objects(self, objects: tuple[ObjectSpec, ...], sample: SampleSpec | None = None):
        """A copy with other objects (validated); sampling dropped unless given."""
        return dataclasses.replace(self, objects=tuple(objects), sample=sample)

    def camera(self, name: str) -> CameraSpec:
        for c in self.cameras:
            if c.name == name:
                return c
        raise KeyError(
            f"scene {self.name!r} has no camera {name!r}; cameras: {[c.name for c in self.cameras]}"
        )


def object_radius_m(obj: ObjectSpec, vocab: Vocabulary) -> float:
    return footprint_radius_m(object_geoms(obj, vocab))


def validate_objects(objects: tuple[ObjectSpec, ...], source: str, vocab: Vocabulary) -> None:
    """Check names, vocabulary, sizes, the pickable area and overlaps (footprint circles)."""
    seen: dict[str, int] = {}
    for i, o in enumerate(objects):
        f = f"objects[{i}]"
        if not isinstance(o.name, str) or not _NAME_RE.match(o.name):
            raise SceneError(source, f"{f}.name", f"{o.name!r} must match {_NAME_RE.pattern}")
        if o.name in seen:
            raise SceneError(
                source, f"{f}.name", f"{o.name!r} also used by objects[{seen[o.name]}]"
            )
        seen[o.name] = i
        if o.cls not in vocab.classes:
            raise SceneError(
                source, f"{f}.class", f"{o.cls!r} unknown; allowed: {sorted(vocab.classes)}"
            )
        if o.color not in vocab.colors:
            raise SceneError(
                source, f"{f}.color", f"{o.color!r} unknown; allowed: {sorted(vocab.colors)}"
            )
        x, y = o.xy
        if not (PICK_X_M[0] <= x <= PICK_X_M[1] and PICK_Y_M[0] <= y <= PICK_Y_M[1]):
            raise SceneError(
                source,
                f"{f}.xy",
                f"{[x, y]} outside the pickable area "
                f"x in {list(PICK_X_M)}, y in {list(PICK_Y_M)} [m]",
            )
        lo, hi = vocab.classes[o.cls].size_range
        if not lo <= o.size <= hi:
            raise SceneError(source, f"{f}.size", f"{o.size} outside [{lo}, {hi}] for {o.cls}")
        var = vocab.classes[o.cls].variation
        for k, v in o.shape:
            if k not in var or not var[k][0] - 1e-9 <= v <= var[k][1] + 1e-9:
                allowed = {n: list(r) for n, r in var.items()} or "none for this class"
                raise SceneError(source, f"{f}.shape.{k}", f"{v} not allowed; allowed: {allowed}")
        if o.pattern not in PATTERNS:
            raise SceneError(source, f"{f}.pattern", f"{o.pattern!r} unknown; allowed: {PATTERNS}")
        if o.finish not in FINISHES:
            raise SceneError(source, f"{f}.finish", f"{o.finish!r} unknown; allowed: {FINISHES}")
        if o.rgb is not None and not in_shade_range(o.color, vocab.colors[o.color], o.rgb):
            raise SceneError(
                source, f"{f}.rgb", f"{list(o.rgb)} is not a shade of {o.color} "
                "(ranges: sim/appearance.py SHADES)",
            )  # fmt: skip
    radii = [object_radius_m(o, vocab) for o in objects]
    _validate_supports(objects, radii, source, vocab)
    for i, a in enumerate(objects):
        for j in range(i):
            b = objects[j]
            if a.on == b.name or b.on == a.name or (a.on != b.on and (a.on or b.on)):
                continue  # one rests on the other, or they stand on different surfaces
            d = math.dist(a.xy, b.xy)
            if d < radii[i] + radii[j] - 1e-6:  # touching footprints are allowed
                raise SceneError(
                    source,
                    f"objects[{i}].xy",
                    f"{a.name!r} overlaps {b.name!r}: "
                    f"centres {d:.3f} m apart, footprints need "
                    f"{radii[i] + radii[j]:.3f} m",
                )


def _validate_supports(objects, radii, source: str, vocab: Vocabulary) -> None:
    """An object ``on`` another rests wholly inside that support's surface, one level deep."""
    by_name = {o.name: k for k, o in enumerate(objects)}
    for i, o in enumerate(objects):
        if o.on is None:
            continue
        f = f"objects[{i}].on"
        k = by_name.get(o.on)
        if k is None or k == i:
            raise SceneError(source, f, f"{o.on!r} is not another object of the scene")
        s = objects[k]
        surf = support_surface(vocab.classes[s.cls], s.size)
        if surf is None:
            raise SceneError(
                source, f, f"{o.on!r} is a {s.cls}; objects rest only on {list(SUPPORT_CLASSES)}"
            )
        if s.on is not None:
            raise SceneError(source, f, f"{o.on!r} itself rests on {s.on!r} (one level only)")
        room = surf[1] - radii[i] - math.dist(o.xy, s.xy)
        if room < -1e-3:
            raise SceneError(
                source, f"objects[{i}].xy", f"{o.name!r} does not fit on {o.on!r}: its footprint "
                f"leaves the {surf[1]:.3f} m support disc by {-room:.3f} m",
            )  # fmt: skip


def sample_objects(
    spec: SampleSpec,
    rng: np.random.Generator,
    vocab: Vocabulary,
    existing: tuple[ObjectSpec, ...] = (),
    max_tries: int = 100,
    max_layouts: int = 20,
) -> tuple:
    """Objects drawn from ``spec`` inside the pickable area, no overlaps (also with ``existing``).

    Classes, colours, sizes and yaws are drawn first; then positions, largest footprint first,
    wholly inside the pickable area and ``min_gap_m`` apart. A layout where some object finds no
    place in ``max_tries`` draws is redrawn (up to ``max_layouts``); after that the objects that
    do not fit are left out, which happens only on a table too crowded for the request.
    """
    n = int(rng.integers(spec.count[0], spec.count[1] + 1))
    items = []
    for _ in range(n):
        cls = spec.classes[int(rng.integers(len(spec.classes)))]
        colors = spec.colors_for(cls)
        color = colors[int(rng.integers(len(colors)))]
        lo, hi = vocab.classes[cls].size_range
        size = round(float(rng.uniform(lo, hi)), 4) if spec.size_jitter else 1.0
        yaw = round(float(rng.uniform(-180.0, 180.0)), 2)
        items.append(
            (cls, color, size, yaw, footprint_radius_m(class_geoms(vocab.classes[cls], size)))
        )
    order = sorted(range(n), key=lambda k: -items[k][4])
    fixed = [(o.xy, object_radius_m(o, vocab)) for o in existing]
    best: dict[int, tuple] = {}
    for _layout in range(max_layouts):
        placed, xys = list(fixed), {}
        for k in order:
            r = items[k][4]
            for _try in range(max_tries):
                xy = (
                    round(float(rng.uniform(PICK_X_M[0] + r, PICK_X_M[1] - r)), 4),
                    round(float(rng.uniform(PICK_Y_M[0] + r, PICK_Y_M[1] - r)), 4),
                )
                if all(math.dist(xy, p) >= r + q + spec.min_gap_m + 1e-4 for p, q in placed):
                    placed.append((xy, r))
                    xys[k] = xy
                    break
        if len(xys) > len(best):
            best = xys
        if len(best) == n:
            break
    out: list[ObjectSpec] = []
    taken = {o.name for o in existing}
    for k in sorted(best):
        cls, color, size, yaw, _r = items[k]
        j = 0
        while f"{cls}_{j}" in taken:
            j += 1
        taken.add(f"{cls}_{j}")
        out.append(ObjectSpec(f"{cls}_{j}", cls, color, best[k], yaw, size))
    return tuple(out)


def resolve_objects(cfg: SceneConfig, seed: int | None = None) -> SceneConfig:
    """The config with sampled objects drawn (seed overrides ``sample.seed``), sampling dropped."""
    if cfg.sample is None:
        return cfg
    s = cfg.sample.seed if seed is None else seed
    vocab = load_vocabulary()
    drawn = sample_objects(cfg.sample, np.random.default_rng(s), vocab, cfg.objects)
    return cfg.with_objects(cfg.objects + drawn)


STACK_CLEARANCE_M = 0.001  # a stacked object starts this far above its support's surface


def start_heights(objects, vocab) -> dict[str, float]:
    """Height [m] of each object's body frame before settling: 0 on the table, the support's
    surface (plus STACK_CLEARANCE_M) for an object ``on`` another."""
    by_name = {o.name: o for o in objects}
    out = {}
    for o in objects:
        if o.on is None:
            out[o.name] = 0.0
        else:
            s = by_name[o.on]
            out[o.name] = support_surface(vocab.classes[s.cls], s.size)[0] + STACK_CLEARANCE_M
    return out


def default_scene_path() -> Path:
    return Path(str(resources.files("scenes") / "tabletop.yaml"))
