"""Object vocabulary (``scenes/objects.yaml``) and the primitive shapes of every class.

Each class is a union of MuJoCo primitives (box, cylinder, sphere, capsule) in the object frame:
origin at the centre of the object's footprint on the table, z up, so a resting object has its
body frame at z = 0. Primitives keep rendering and collision identical and make the exact surface
distance (``surface_distance``) analytic, which the geometry checks rely on.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np
import yaml

from sim.shapes import BUILDERS, GeomSpec, quat_axis_angle


class VocabularyError(ValueError):
    """The vocabulary file is malformed (names the file and the field)."""


KINDS = ("base", "novel", "distractor")


@dataclass(frozen=True)
class ClassSpec:
    """kind: ``base`` (the trained world), ``novel`` (outside it, still named by words) or
    ``distractor`` (no word names it); variation: shape parameter -> (min, max) factor."""

    name: str
    synonyms: tuple[str, ...]
    mass_kg: float
    size_range: tuple[float, float]
    shape: dict
    grasp: dict
    kind: str = "base"
    variation: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Vocabulary:
    colors: dict  # name -> (r, g, b) in [0, 1]
    color_synonyms: dict  # name -> tuple of synonyms
    classes: dict  # name -> ClassSpec (every kind)
    source: str

    def color_rgb(self, name: str) -> tuple[float, float, float]:
        return self.colors[name]

    def of_kind(self, *kinds: str) -> tuple[str, ...]:
        """Class names of these kinds, sorted (``of_kind("base")``: the trained world's)."""
        return tuple(sorted(c for c, s in self.classes.items() if s.kind in kinds))


def class_geoms(spec: ClassSpec, size: float = 1.0, factors=()) -> tuple[GeomSpec, ...]:
    """The primitives of one object of class ``spec`` scaled uniformly by ``size``, its shape
    parameters also scaled by ``factors`` ((name, factor) pairs; see ``variation``)."""
    f = dict(factors)
    shape = {k: float(v) * size * f.get(k, 1.0) for k, v in spec.shape.items()}
    try:
        geoms = BUILDERS[spec.name](shape)
    except KeyError as e:
        raise VocabularyError(f"class {spec.name!r}: shape parameter {e} missing") from e
    return tuple(geoms)


def object_geoms(obj, vocab: Vocabulary) -> tuple[GeomSpec, ...]:
    """The primitives of one ObjectSpec (its class, size and shape factors)."""
    return class_geoms(vocab.classes[obj.cls], obj.size, obj.shape)


SUPPORT_CLASSES = ("plate", "bowl", "box")


def support_surface(spec: ClassSpec, size: float = 1.0) -> tuple[float, float] | None:
    """(height [m] of the surface another object rests on, radius [m] of the disc on it that a
    resting footprint must stay inside), or None for a class nothing is stacked on."""
    p = spec.shape
    if spec.name in ("plate", "bowl"):
        return p["bottom"] * size, (p["radius_base"] - p["wall"]) * size
    if spec.name == "box":
        return p["height"] * size, 0.5 * min(p["length"], p["width"]) * size
    return None


def quat_to_mat(q: tuple[float, ...] | np.ndarray) -> np.ndarray:
    w, x, y, z = (float(v) for v in q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def geom_aabb_half_extents(kind: str, size: tuple[float, ...], R: np.ndarray) -> np.ndarray:
    """Exact half extents (3,) [m] of a primitive rotated by R (3x3) along the parent's axes."""
    if kind == "sphere":
        return np.full(3, size[0])
    if kind == "box":
        return np.abs(R) @ np.asarray(size[:3])
    a = R[:, 2]  # cylinder / capsule axis
    if kind == "capsule":  # a segment swept by a sphere
        return size[0] + size[1] * np.abs(a)
    return size[0] * np.sqrt(np.clip(1.0 - a * a, 0.0, 1.0)) + size[1] * np.abs(a)


def geoms_aabb(geoms: tuple[GeomSpec, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(lo, hi) corners (3,) of the union's bounding box in the object frame [m]."""
    los, his = [], []
    for g in geoms:
        h = geom_aabb_half_extents(g.kind, g.size, quat_to_mat(g.quat))
        los.append(np.asarray(g.pos) - h)
        his.append(np.asarray(g.pos) + h)
    return np.min(los, axis=0), np.max(his, axis=0)


def footprint_radius_m(geoms: tuple[GeomSpec, ...]) -> float:
    """Radius [m] of the smallest origin-centred circle holding the footprint at any yaw."""
    r = 0.0
    for g in geoms:
        R = quat_to_mat(g.quat)
        c = math.hypot(g.pos[0], g.pos[1])
        if g.kind == "sphere" or (g.kind in ("cylinder", "capsule") and abs(R[2, 2]) > 0.9999):
            r = max(r, c + g.size[0])  # round in plan view
        elif g.kind == "box":
            corners = np.array(
                [[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
            ) * np.asarray(g.size[:3])
            xy = corners @ R.T + np.asarray(g.pos)
            r = max(r, float(np.hypot(xy[:, 0], xy[:, 1]).max()))
        else:
            h = geom_aabb_half_extents(g.kind, g.size, R)
            r = max(r, math.hypot(abs(g.pos[0]) + h[0], abs(g.pos[1]) + h[1]))
    return r


def surface_distance(kind: str, size: np.ndarray, p_local: np.ndarray) -> np.ndarray:
    """Signed distance [m] of points p_local (N, 3), in the geom frame, to a primitive surface."""
    p = np.asarray(p_local, float)
    if kind == "sphere":
        return np.linalg.norm(p, axis=1) - size[0]
    if kind == "box":
        q = np.abs(p) - np.asarray(size[:3])
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)
    if kind == "capsule":
        z = np.clip(p[:, 2], -size[1], size[1])
        d = p.copy()
        d[:, 2] -= z
        return np.linalg.norm(d, axis=1) - size[0]
    if kind == "cylinder":
        q = np.stack([np.linalg.norm(p[:, :2], axis=1) - size[0], np.abs(p[:, 2]) - size[1]], 1)
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)
    raise ValueError(f"no surface distance for geom kind {kind!r}")


def _vocab_path() -> Path:
    return Path(str(resources.files("scenes") / "objects.yaml"))


@functools.lru_cache(maxsize=8)
def load_vocabulary(path: str | None = None) -> Vocabulary:
    """Parse and check the vocabulary file (default: the packaged ``scenes/objects.yaml``)."""
    src = Path(path) if path else _vocab_path()
    try:
        doc = yaml.safe_load(src.read_text())
        colors = {str(k): tuple(float(c) for c in v["rgb"]) for k, v in doc["colors"].items()}
        color_syn = {str(k): tuple(v.get("synonyms", [])) for k, v in doc["colors"].items()}
        classes = {}
        variation = doc.get("variation") or {}
        sections = (("base", "classes"), ("novel", "novel_classes"), ("distractor", "distractors"))
        for kind, key in sections:
            for name, c in (doc.get(key) or {}).items():
                if str(name) in classes:
                    raise ValueError(f"class {name!r} defined twice")
                classes[str(name)] = ClassSpec(
                    name=str(name),
                    synonyms=tuple(c.get("synonyms", [])),
                    mass_kg=float(c["mass_kg"]),
                    size_range=(float(c["size_range"][0]), float(c["size_range"][1])),
                    shape=dict(c["shape"]),
                    grasp=dict(c.get("grasp", {})),
                    kind=kind,
                    variation={
                        str(k): (float(v[0]), float(v[1]))
                        for k, v in (variation.get(name) or {}).items()
                    },  # fmt: skip
                )
    except (OSError, yaml.YAMLError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise VocabularyError(f"{src}: malformed vocabulary ({type(e).__name__}: {e})") from e
    for name, rgb in colors.items():
        if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
            raise VocabularyError(f"{src}: colors.{name}.rgb must be 3 values in [0, 1]")
    for name, c in classes.items():
        if name not in BUILDERS:
            raise VocabularyError(
                f"{src}: classes.{name} has no shape builder; known: {sorted(BUILDERS)}"
            )
        stray = set(c.variation) - set(c.shape)
        if stray:
            raise VocabularyError(f"{src}: variation.{name}: {sorted(stray)} are no shape keys")
    return Vocabulary(colors, color_syn, classes, str(src))


ROLLING_CLASSES = ("ball", "apple", "pear")  # spheres: they get rolling friction
PATTERNS = ("plain", "stripes", "two_tone")
SECOND_TONE_VALUE = 0.6  # the second tone of a pattern: the same hue, this much of the value


def pattern_colours(n: int, pattern: str, rgb) -> list[tuple[float, float, float]]:
    """The colour of each of n primitives: ``stripes`` alternates rgb and a darker tone of it
    over the wall segments (vessels and mugs: vertical stripes), ``two_tone`` gives the last
    third of the primitives (a bottle's neck and cap, a mug's handle, a car's cabin and wheels)
    the darker tone; white's second tone is a light grey. The darker tone keeps the hue, so
    the object still reads as its colour name."""
    second = tuple(SECOND_TONE_VALUE * c for c in rgb) if max(rgb) < 0.85 or min(rgb) < 0.7 else (
        0.62, 0.62, 0.62)  # fmt: skip
    if pattern == "stripes" and n >= 8:
        return [rgb if k < 1 or (k // 2) % 2 == 0 else second for k in range(n)]
    if pattern == "two_tone" and n >= 2:
        cut = n - max(1, n // 3)
        return [rgb if k < cut else second for k in range(n)]
    return [rgb] * n


def object_geom_params(spec: ClassSpec, rgb: tuple[float, float, float], size: float,
                       factors=(), pattern: str = "plain") -> list:  # fmt: skip
    """MJCF attributes of each primitive of one object (shared by the MJCF and MjSpec builders).

    Geom masses are shared by volume so the total is ``mass_kg * size**3``.
    """
    geoms = class_geoms(spec, size, factors)
    colours = pattern_colours(len(geoms), pattern, rgb)
    total = spec.mass_kg * size**3
    vol = sum(g.volume_m3 for g in geoms)
    # round bodies: rolling friction stops them creeping away; others: torsional friction
    rolls = spec.name in ROLLING_CLASSES
    condim, friction = (6, [0.9, 0.005, 0.0005]) if rolls else (4, [0.9, 0.005, 0.0])
    return [
        dict(
            kind=g.kind,
            size=list(g.size),
            pos=list(g.pos),
            quat=list(g.quat),
            rgba=[*colours[k], 1.0],
            mass=total * g.volume_m3 / vol,
            condim=condim,
            friction=friction,
            solref=[0.004, 1.0],
        )
        for k, g in enumerate(geoms)
    ]


def add_object_body(
    worldbody,
    name: str,
    spec: ClassSpec,
    rgb: tuple[float, float, float],
    size: float = 1.0,
    xy: tuple[float, float] = (0.0, 0.0),
    yaw_deg: float = 0.0,
):
    """Add a free body ``name`` with the class's primitives to a dm_control MJCF worldbody.

    Geoms are named ``{name}_g{k}`` in the order of ``class_geoms``. The body rests at xy [m] on
    the table top (z = 0) with yaw_deg, which is also its free joint's qpos0.
    """
    q = quat_axis_angle((0, 0, 1), math.radians(yaw_deg))
    body = worldbody.add("body", name=name, pos=[xy[0], xy[1], 0.0], quat=list(q))
    body.add("freejoint", name=f"{name}_free")
    for k, g in enumerate(object_geom_params(spec, rgb, size)):
        body.add("geom", name=f"{name}_g{k}", type=g.pop("kind"), **g)
    return body


def add_object_to_spec(
    worldbody,
    name: str,
    spec: ClassSpec,
    rgb: tuple[float, float, float],
    size: float = 1.0,
    xy: tuple[float, float] = (0.0, 0.0),
    yaw_deg: float = 0.0,
    z_m: float = 0.0,
    material: str | None = None,
    factors=(),
    pattern: str = "plain",
):
    """The same object as ``add_object_body`` added to a ``mujoco.MjSpec`` worldbody, its
    body frame at height z_m [m] (another object's surface), its geoms with ``material``, its
    shape ``factors`` and colour ``pattern`` (``object_geom_params``)."""
    import mujoco

    types = {
        "box": mujoco.mjtGeom.mjGEOM_BOX,
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
        "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    }
    q = quat_axis_angle((0, 0, 1), math.radians(yaw_deg))
    body = worldbody.add_body(name=name, pos=[xy[0], xy[1], z_m], quat=list(q))
    body.add_freejoint(name=f"{name}_free")
    for k, g in enumerate(object_geom_params(spec, rgb, size, factors, pattern)):
        kind = g.pop("kind")
        g["size"] = (g["size"] + [0.0, 0.0])[:3]
        if material is not None:
            g["material"] = material  # its specular and shininess; rgba still wins
        body.add_geom(name=f"{name}_g{k}", type=types[kind], **g)
    return body
