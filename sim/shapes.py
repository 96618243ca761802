"""The primitive shapes of every object class: a union of MuJoCo boxes, cylinders, spheres and
capsules in the object frame (origin at the centre of the footprint on the table, z up).

Each builder takes the class's shape parameters [m] (``scenes/objects.yaml``, already scaled by
the object's size and shape factors) and returns its GeomSpecs. Primitives keep rendering and
collision identical and the surface distance analytic (``sim.objects.surface_distance``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GeomSpec:
    """One primitive in the object frame. size follows MuJoCo (half sizes; cylinder: r, half-h)."""

    kind: str  # "box" | "cylinder" | "sphere" | "capsule"
    size: tuple[float, ...]
    pos: tuple[float, float, float]
    quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)  # w x y z

    @property
    def volume_m3(self) -> float:
        s = self.size
        if self.kind == "box":
            return 8.0 * s[0] * s[1] * s[2]
        if self.kind == "sphere":
            return 4.0 / 3.0 * math.pi * s[0] ** 3
        if self.kind == "cylinder":
            return math.pi * s[0] ** 2 * 2.0 * s[1]
        return math.pi * s[0] ** 2 * 2.0 * s[1] + 4.0 / 3.0 * math.pi * s[0] ** 3


def quat_axis_angle(axis: tuple[float, float, float], angle_rad: float) -> tuple[float, ...]:
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    s = math.sin(angle_rad / 2.0)
    return (math.cos(angle_rad / 2.0), a[0] * s, a[1] * s, a[2] * s)


def quat_mul(q1: tuple[float, ...], q2: tuple[float, ...]) -> tuple[float, ...]:
    w1, x1, y1, z1 = q1
    w2, x2, y2, z2 = q2
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def _ring(n: int, r_bottom: float, r_top: float, z0: float, z1: float, wall: float) -> list:
    """n boxes forming a (possibly flared) wall between radii r_bottom (z0) and r_top (z1)."""
    tilt = math.atan2(r_top - r_bottom, z1 - z0)
    slant = math.hypot(r_top - r_bottom, z1 - z0)
    r_mid = 0.5 * (r_bottom + r_top)
    # tangential half width covers the polygon at the wider end so no gaps open up
    half_t = max(r_bottom, r_top) * math.tan(math.pi / n) + 0.5 * wall
    lift = 0.5 * wall * abs(math.sin(tilt))  # a tilted box's lower corner must not dip below z0
    geoms = []
    for k in range(n):
        phi = 2.0 * math.pi * k / n
        q_yaw = quat_axis_angle((0, 0, 1), phi)
        q = quat_mul(q_yaw, quat_axis_angle((0, 1, 0), tilt))  # flare outwards
        pos = (r_mid * math.cos(phi), r_mid * math.sin(phi), 0.5 * (z0 + z1) + lift)
        geoms.append(GeomSpec("box", (0.5 * wall, half_t, 0.5 * slant), pos, q))
    return geoms


def _vessel(p: dict) -> list:
    """Bowl or plate: a base disc plus a flared wall."""
    base = GeomSpec("cylinder", (p["radius_base"], 0.5 * p["bottom"]), (0, 0, 0.5 * p["bottom"]))
    wall = p["wall"]
    z0 = 0.5 * p["bottom"]  # walls start above the table so only the base disc rests on it
    r_bot = p["radius_base"] - 0.5 * wall
    r_top = p["radius_top"] - 0.5 * wall
    r0 = r_bot + (r_top - r_bot) * z0 / p["height"]
    return [base] + _ring(16, r0, r_top, z0, p["height"], wall)


def _mug(p: dict) -> list:
    r, h, w, b = p["radius"], p["height"], p["wall"], p["bottom"]
    geoms = [GeomSpec("cylinder", (r, 0.5 * b), (0, 0, 0.5 * b))]
    geoms += _ring(16, r - 0.5 * w, r - 0.5 * w, b, h, w)
    # handle: three capsules on +x forming a squared loop
    reach, hh, hr = p["handle_reach"], p["handle_height"], p["handle_radius"]
    zc = 0.5 * h
    xo = r + reach - hr
    ycap = (0, 1, 0)
    q_x = quat_axis_angle(ycap, math.pi / 2)  # capsule axis along x
    for z in (zc - 0.5 * hh + hr, zc + 0.5 * hh - hr):
        geoms.append(
            GeomSpec("capsule", (hr, 0.5 * (xo - r + 0.5 * w)), (0.5 * (xo + r), 0, z), q_x)
        )
    geoms.append(GeomSpec("capsule", (hr, 0.5 * hh - hr), (xo, 0, zc)))
    return geoms


def _bottle(p: dict) -> list:
    z = 0.0
    geoms = []
    for r_key, h_key in (
        ("radius", "body_height"),
        ("shoulder_radius", "shoulder_height"),
        ("neck_radius", "neck_height"),
        ("cap_radius", "cap_height"),
    ):
        h = p[h_key]
        geoms.append(GeomSpec("cylinder", (p[r_key], 0.5 * h), (0, 0, z + 0.5 * h)))
        z += h
    return geoms


def _box(length: float, width: float, height: float, z0: float = 0.0) -> GeomSpec:
    return GeomSpec("box", (length / 2, width / 2, height / 2), (0, 0, z0 + height / 2))


_Q_ALONG_X = quat_axis_angle((0, 1, 0), math.pi / 2)  # a capsule/cylinder axis along x
_Q_ALONG_Y = quat_axis_angle((1, 0, 0), math.pi / 2)


def _banana(p: dict) -> list:
    """Four capsules along a flat arc of total angle ``bend`` [rad], centred on the origin."""
    r, length, bend = p["radius"], p["length"], max(p["bend"], 1e-3)
    arc_r = length / bend
    n = 4
    seg = length / n
    pts = []
    for k in range(n):
        phi = -bend / 2 + bend * (k + 0.5) / n
        pts.append((arc_r * math.sin(phi), arc_r * (1 - math.cos(phi)), phi))
    y_mid = 0.5 * (max(q[1] for q in pts) + min(q[1] for q in pts))
    out = []
    for x, y, phi in pts:
        q = quat_mul(quat_axis_angle((0, 0, 1), phi), _Q_ALONG_X)
        out.append(GeomSpec("capsule", (r, 0.5 * seg), (x, y - y_mid, r), q))
    return out


def _apple(p: dict) -> list:
    r = p["radius"]
    stem = GeomSpec("capsule", (p["stem_radius"], 0.5 * p["stem_height"]),
                    (0, 0, 2 * r + 0.5 * p["stem_height"] - 0.004))  # fmt: skip
    return [GeomSpec("sphere", (r,), (0, 0, r)), stem]


def _pear(p: dict) -> list:
    r, rt = p["radius"], p["top_radius"]
    return [GeomSpec("sphere", (r,), (0, 0, r)),
            GeomSpec("sphere", (rt,), (0, 0, r + p["top_height"]))]  # fmt: skip


def _jar(p: dict) -> list:
    h, lh = p["height"], p["lid_height"]
    return [GeomSpec("cylinder", (p["radius"], h / 2), (0, 0, h / 2)),
            GeomSpec("cylinder", (p["lid_radius"], lh / 2), (0, 0, h + lh / 2))]  # fmt: skip


def _car(p: dict) -> list:
    """A body box on four wheels with a cabin on top; the wheels stick out sideways."""
    L, W, bh, cl = p["length"], p["width"], p["body_height"], p["clearance"]
    wr, ww = p["wheel_radius"], p["wheel_width"]
    out = [_box(L, W, bh, cl), _box(p["cabin_length"], 0.88 * W, p["cabin_height"], cl + bh)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            pos = (sx * 0.32 * L, sy * (0.5 * W + 0.5 * ww), wr)
            out.append(GeomSpec("cylinder", (wr, 0.5 * ww), pos, _Q_ALONG_Y))
    return out


def _shaker(p: dict) -> list:
    r, h = p["radius"], p["height"]
    return [GeomSpec("cylinder", (r, (h - r) / 2), (0, 0, (h - r) / 2)),
            GeomSpec("sphere", (r,), (0, 0, h - r))]  # fmt: skip


def _flat_box(p: dict) -> list:
    return [_box(p["length"], p["width"], p["height"])]


BUILDERS = {
    "mug": _mug,
    "bowl": _vessel,
    "plate": _vessel,
    "glass": _vessel,
    "cube": lambda p: [GeomSpec("box", (p["edge"] / 2,) * 3, (0, 0, p["edge"] / 2))],
    "ball": lambda p: [GeomSpec("sphere", (p["radius"],), (0, 0, p["radius"]))],
    "can": lambda p: [
        GeomSpec("cylinder", (p["radius"], p["height"] / 2), (0, 0, p["height"] / 2))
    ],
    "bottle": _bottle,
    "box": _flat_box,
    "sponge": _flat_box,
    "banana": _banana,
    "apple": _apple,
    "pear": _pear,
    "canister": _jar,
    "car": _car,
    "shaker": _shaker,
    "phone": _flat_box,
    "remote": _flat_box,
    "stapler": lambda p: [
        _box(p["length"], p["width"], 0.6 * p["height"]),
        _box(0.9 * p["length"], 0.8 * p["width"], 0.4 * p["height"], 0.6 * p["height"]),
    ],  # fmt: skip
}
