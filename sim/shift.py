"""Out-of-distribution worlds: each shift axis redraws one part of a scene, seeded.

Axes (``AXES``; ``all`` = every one of them, ``none`` = the in-distribution world):
- ``clutter``: up to 14 objects (7-11 drawn, then the stacked ones and the distractors),
  touching allowed (footprints may meet, never overlap), duplicates of one class and colour,
  small objects resting on plates and boxes (``on``), settled by physics before the first
  capture, and 1-3 distractors (objects no word names);
- ``shapes``: every object's shape varied within its class's ``variation`` (objects.yaml:
  profiles, handles, proportions), and the novel classes (banana, apple, glass, ...) drawn
  beside the trained ones;
- ``appearance``: a shade of its colour name per object (sim/appearance.py), glossy finishes,
  patterns (stripes on mugs and vessels, two tones on objects of several parts), another table
  surface;
- ``lighting``: 1-3 lights of random direction, intensity and colour temperature (2700-6500 K),
  ambient light, shadows from the key light;
- ``camera``: another rig of 2-6 fixed views (other poses and heights, a fixed look-at jitter),
  at 128x128, or as a RealSense D435 colour camera at 424x240 or 640x480 (its 69 deg
  horizontal field of view);
- ``noise``: the D435 sensor model of sim/sensor.py on every view (depth and colour);
- ``calibration``: the reported intrinsics and extrinsics off by 3 mm / 0.3 deg (sd).

Scene-level axes (lighting, camera, noise, calibration, the table of appearance) are a pure
function ``shift_scene(cfg, axes, seed)`` of the base scene, the axes and a seed, so an episode
file stores only ``shift: {axes, seed}``. Object-level axes (clutter, the object shades and
finishes of appearance) change what is drawn: ``shift_objects`` returns explicit objects that
the episode file then lists.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sim.appearance import TABLE_SURFACES, draw_shade, light_rgb
from sim.cameras import CameraSpec
from sim.objects import PATTERNS, Vocabulary, class_geoms, footprint_radius_m, support_surface
from sim.scene import (
    LightSpec,
    ObjectSpec,
    SampleSpec,
    SceneConfig,
    SceneError,
    sample_objects,
    validate_objects,
)
from sim.sensor import D435_COLOR_HFOV_DEG, CalibrationError, ColorNoise, DepthNoise, SensorSpec

AXES = ("clutter", "shapes", "appearance", "lighting", "camera", "noise", "calibration")
CHOICES = ("none", *AXES, "all")
PICK_CENTRE_M = (0.65, 0.0, 0.0)
CLUTTER_COUNT = (7, 11)  # plus the stacked ones: at most MAX_OBJECTS
MAX_OBJECTS = 14
STACK_P = 0.6  # chance that a plate or box in a cluttered scene carries a small object
STACKABLE = ("ball", "cube", "can", "mug")
RESOLUTIONS = ((128, 128), (424, 240), (640, 480))
PATTERN_P = (0.5, 0.25, 0.25)  # plain, stripes, two_tone


class ShiftError(ValueError):
    """An unknown or inconsistent list of shift axes."""


def parse_axes(names) -> tuple[str, ...]:
    """The canonical axes of a user's list (``all`` expands; ``none`` stands alone)."""
    names = [str(n) for n in names]
    bad = [n for n in names if n not in CHOICES]
    if bad:
        raise ShiftError(f"unknown shift axis {bad[0]!r}; allowed: {', '.join(CHOICES)}")
    if "none" in names and len(names) > 1:
        raise ShiftError("'none' cannot be combined with other axes")
    if "all" in names:
        return AXES
    return tuple(a for a in AXES if a in names)


def label(axes: tuple[str, ...]) -> str:
    """'none', 'all' or the axes joined with '+'."""
    if not axes:
        return "none"
    return "all" if tuple(axes) == AXES else "+".join(axes)


# ---- scene-level axes ----------------------------------------------------------------------
def draw_lights(rng: np.random.Generator) -> tuple[tuple[LightSpec, ...], float]:
    """1-3 directional lights and the ambient level; the first (key) light casts shadows."""
    lights = []
    for k in range(int(rng.integers(1, 4))):
        elev = math.radians(rng.uniform(30.0, 85.0))
        az = rng.uniform(-math.pi, math.pi)
        d = -np.array(
            [math.cos(elev) * math.cos(az), math.cos(elev) * math.sin(az), math.sin(elev)]
        )
        pos = np.array(PICK_CENTRE_M) - 2.0 * d
        diffuse = rng.uniform(0.35, 0.8) if k == 0 else rng.uniform(0.1, 0.35)
        lights.append(
            LightSpec(
                name=f"light{k}", pos=tuple(round(float(v), 4) for v in pos),
                dir=tuple(round(float(v), 4) for v in d), diffuse=round(float(diffuse), 3),
                castshadow=k == 0, rgb=light_rgb(rng.uniform(2700.0, 6500.0)),
            )
        )  # fmt: skip
    return tuple(lights), round(float(rng.uniform(0.12, 0.45)), 3)


def d435_fovy_deg(width: int, height: int) -> float:
    """Vertical field of view [deg] of the D435 colour camera at width x height."""
    half = math.tan(math.radians(D435_COLOR_HFOV_DEG / 2))
    return math.degrees(2 * math.atan(half * height / width))


def draw_rig(rng: np.random.Generator, keep: tuple[CameraSpec, ...] = ()) -> tuple:
    """2-6 fixed cameras around the pickable area (azimuths spread, each with jitter), at one
    resolution; the mounted cameras of ``keep`` (the wrist) stay."""
    n = int(rng.integers(2, 7))
    w, h = RESOLUTIONS[int(rng.integers(len(RESOLUTIONS)))]
    fovy = rng.uniform(50.0, 58.0) if w == h else d435_fovy_deg(w, h)
    az0 = rng.uniform(-math.pi, math.pi)
    cams = []
    for k in range(n):
        az = az0 + 2 * math.pi * k / n + rng.uniform(-0.3, 0.3)
        elev = math.radians(rng.uniform(28.0, 62.0))
        dist = rng.uniform(0.75, 1.15)
        look = np.array(PICK_CENTRE_M) + [rng.uniform(-0.05, 0.05), rng.uniform(-0.06, 0.06), 0]
        pos = look + dist * np.array(
            [math.cos(elev) * math.cos(az), math.cos(elev) * math.sin(az), math.sin(elev)]
        )
        cams.append(
            CameraSpec(
                name=f"cam{k}", pos=tuple(round(float(v), 4) for v in pos),
                fovy_deg=round(float(fovy), 3), width=w, height=h,
                look_at=tuple(round(float(v), 4) for v in look),
            )
        )  # fmt: skip
    return tuple(cams) + tuple(c for c in keep if c.mount is not None)


def shift_scene(cfg: SceneConfig, axes: tuple[str, ...], seed: int) -> SceneConfig:
    """The scene with its scene-level axes redrawn (pure: the same inputs, the same scene)."""
    rng = {a: np.random.default_rng([seed, k]) for k, a in enumerate(AXES)}
    out = cfg
    if "lighting" in axes:
        lights, ambient = draw_lights(rng["lighting"])
        render = dataclasses.replace(out.render, ambient=ambient, shadow_size=1024)
        out = dataclasses.replace(out, lights=lights, render=render)
    if "camera" in axes:
        out = dataclasses.replace(out, cameras=draw_rig(rng["camera"], out.cameras))
    if "appearance" in axes:
        _, rgb, texture = TABLE_SURFACES[int(rng["appearance"].integers(len(TABLE_SURFACES)))]
        out = dataclasses.replace(
            out, table=dataclasses.replace(out.table, rgb=rgb, texture=texture)
        )
    depth = DepthNoise() if "noise" in axes else None
    color = ColorNoise() if "noise" in axes else None
    calib = CalibrationError() if "calibration" in axes else None
    if depth or color or calib:
        out = dataclasses.replace(out, sensor=SensorSpec(depth, color, calib))
    return out


# ---- object-level axes ---------------------------------------------------------------------
def _stack(objs: list[ObjectSpec], vocab: Vocabulary, rng: np.random.Generator) -> None:
    """Put a small object on some plates and boxes (in place)."""
    names = {o.name for o in objs}
    for s in [o for o in objs if o.cls in ("plate", "box")]:
        if rng.random() >= STACK_P or len(objs) >= MAX_OBJECTS - 1:
            continue
        _, room = support_surface(vocab.classes[s.cls], s.size)
        fits = []
        for cls in STACKABLE:
            lo = vocab.classes[cls].size_range[0]
            r = footprint_radius_m(class_geoms(vocab.classes[cls], lo))
            if r <= room - 0.002:
                fits.append((cls, lo, r))
        if not fits:
            continue
        cls, size, r = fits[int(rng.integers(len(fits)))]
        colors = sorted(vocab.colors)
        j = 0
        while f"{cls}_{j}" in names:
            j += 1
        names.add(f"{cls}_{j}")
        off = max(0.0, room - r - 0.003) * rng.random() ** 0.5
        phi = rng.uniform(-math.pi, math.pi)
        xy = (round(s.xy[0] + off * math.cos(phi), 4), round(s.xy[1] + off * math.sin(phi), 4))
        objs.append(
            ObjectSpec(
                f"{cls}_{j}",
                cls,
                colors[int(rng.integers(len(colors)))],
                xy,
                round(float(rng.uniform(-180, 180)), 2),
                size,
                on=s.name,
            )  # fmt: skip
        )


def draw_shape(cls, rng: np.random.Generator) -> tuple[tuple[str, float], ...]:
    """Shape factors of one instance, uniform within its class's variation ranges."""
    return tuple(
        (k, round(float(rng.uniform(lo, hi)), 4)) for k, (lo, hi) in sorted(cls.variation.items())
    )


def _refit(objs: list[ObjectSpec], cfg: SceneConfig, vocab: Vocabulary) -> list[ObjectSpec]:
    """Drop the objects whose varied footprint now overlaps an earlier one (a longer box)."""
    kept: list[ObjectSpec] = []
    for o in objs:
        try:
            validate_objects((*cfg.objects, *kept, o), cfg.source, vocab)
        except SceneError:
            continue
        kept.append(o)
    return kept


def _duplicate(spec: SampleSpec, rng: np.random.Generator) -> SampleSpec:
    """Fewer classes and colours, so that one class and colour appears more than once."""
    k = int(rng.integers(4, min(len(spec.classes), 9)))
    classes = tuple(sorted(str(c) for c in rng.choice(spec.classes, size=k, replace=False)))
    picked = rng.choice(spec.colors, size=int(rng.integers(3, 6)), replace=False)
    colors = tuple(sorted(str(c) for c in picked))
    return dataclasses.replace(spec, classes=classes, colors=colors)


def shift_objects(cfg: SceneConfig, axes: tuple[str, ...], seed: int,
                  vocab: Vocabulary) -> tuple[ObjectSpec, ...]:  # fmt: skip
    """Explicit objects of a scene that samples them (``cfg.sample``), drawn with the
    object-level axes of ``axes``."""
    if cfg.sample is None:
        raise ShiftError(f"scene {cfg.name!r} samples no objects (no 'sample' section)")
    rng = np.random.default_rng([seed, 100])
    spec = cfg.sample
    if "shapes" in axes:
        spec = dataclasses.replace(spec, classes=vocab.of_kind("base", "novel"))
    if "clutter" in axes:
        spec = dataclasses.replace(_duplicate(spec, rng), count=CLUTTER_COUNT, min_gap_m=0.0)
    objs = list(sample_objects(spec, rng, vocab, cfg.objects))
    if "shapes" in axes:
        objs = [dataclasses.replace(o, shape=draw_shape(vocab.classes[o.cls], rng)) for o in objs]
        objs = _refit(objs, cfg, vocab)
    if "clutter" in axes:
        _stack(objs, vocab, rng)
        room = MAX_OBJECTS - len(cfg.objects) - len(objs)
        if room > 0:
            extra = SampleSpec((1, min(3, room)), vocab.of_kind("distractor"), spec.colors,
                               min_gap_m=0.0, size_jitter=False)  # fmt: skip
            objs += sample_objects(extra, rng, vocab, tuple(cfg.objects) + tuple(objs))
    if "appearance" in axes:
        objs = [
            dataclasses.replace(
                o, rgb=draw_shade(o.color, vocab.colors[o.color], rng),
                finish="glossy" if rng.random() < 0.35 else "matte",
                pattern=str(rng.choice(PATTERNS, p=PATTERN_P)),
            )
            for o in objs
        ]  # fmt: skip
    return tuple(cfg.objects) + tuple(objs)
