"""Appearance variety: shades within each colour name, table surfaces, finishes, light colour.

Shades: an object's rgb may differ from its colour name's palette rgb (``scenes/objects.yaml``)
within that name's range in HSV (hue offset [deg], saturation and value factors). The ranges
are chosen so that every shade still reads as its name: tests/sim/test_appearance.py checks
the corners and random draws of every range: the nearest of the eight basic names in the xkcd
colour-naming survey (CIEDE2000, ``sim.colour``) is the object's own. MuJoCo shades without a
gamma curve, so an rgba value is what the camera image shows: shades are compared as sRGB.
Black and white vary in value (and a trace of hue), the chromatic names in all three.

Light colour: correlated colour temperatures 2700-6500 K as sRGB white points (the blackbody
locus, D65-normalised: CIE 1931 2 deg; values as tabulated by Mitchell Charity's blackbody
colour datafile), interpolated linearly in temperature.
"""

from __future__ import annotations

import colorsys
from typing import NamedTuple

import numpy as np

FINISHES = ("matte", "glossy")
# (specular, shininess, reflectance) of each finish, MuJoCo material attributes
FINISH_MATERIAL = {"matte": (0.05, 0.1, 0.0), "glossy": (0.9, 0.85, 0.05)}


class ShadeRange(NamedTuple):
    """hue_deg: +- offset; sat, val: (min, max) factors on the palette colour's S and V."""

    hue_deg: float
    sat: tuple[float, float]
    val: tuple[float, float]


SHADES: dict[str, ShadeRange] = {
    "red": ShadeRange(6.0, (0.80, 1.05), (0.65, 1.15)),
    "green": ShadeRange(14.0, (0.75, 1.10), (0.60, 1.20)),
    "blue": ShadeRange(8.0, (0.75, 1.05), (0.75, 1.15)),
    "yellow": ShadeRange(4.0, (0.80, 1.05), (0.85, 1.05)),
    "orange": ShadeRange(4.0, (0.85, 1.05), (0.85, 1.05)),
    "purple": ShadeRange(10.0, (0.75, 1.05), (0.70, 1.25)),
    "white": ShadeRange(20.0, (0.0, 1.5), (0.90, 1.08)),
    "black": ShadeRange(20.0, (0.0, 1.5), (0.60, 2.0)),
}

# table surfaces: (name, rgb, texture)
TABLE_SURFACES: tuple[tuple[str, tuple[float, float, float], str], ...] = (
    ("oak", (0.55, 0.42, 0.30), "speckle"),
    ("walnut", (0.30, 0.20, 0.13), "speckle"),
    ("white laminate", (0.80, 0.80, 0.78), "speckle"),
    ("grey laminate", (0.45, 0.46, 0.47), "speckle"),
    ("birch plain", (0.70, 0.60, 0.45), "none"),
    ("dark plain", (0.18, 0.18, 0.20), "none"),
)

# sRGB white point of a blackbody at T [K] (D65 white = (1, 1, 1)), 2 deg observer
_CCT_K = np.array([2700.0, 3000.0, 3500.0, 4000.0, 4500.0, 5000.0, 5500.0, 6000.0, 6500.0])
_CCT_RGB = np.array(
    [
        [1.000, 0.654, 0.341],
        [1.000, 0.706, 0.420],
        [1.000, 0.769, 0.537],
        [1.000, 0.820, 0.639],
        [1.000, 0.860, 0.725],
        [1.000, 0.894, 0.808],
        [1.000, 0.925, 0.878],
        [1.000, 0.953, 0.937],
        [0.996, 0.980, 0.996],
    ]
)


def light_rgb(cct_k: float) -> tuple[float, float, float]:
    """The colour (r, g, b) in [0, 1] of light at correlated colour temperature cct_k [K]."""
    t = float(np.clip(cct_k, _CCT_K[0], _CCT_K[-1]))
    return tuple(float(np.interp(t, _CCT_K, _CCT_RGB[:, c])) for c in range(3))


def shade(rgb: tuple[float, float, float], r: ShadeRange, u: np.ndarray) -> tuple:
    """The shade of palette colour rgb at u (3,) in [0, 1]^3 of range r (pure)."""
    h, s, v = colorsys.rgb_to_hsv(*rgb)
    h = (h + (2 * u[0] - 1) * r.hue_deg / 360.0) % 1.0
    s = min(1.0, max(0.0, s * (r.sat[0] + u[1] * (r.sat[1] - r.sat[0]))))
    v = min(1.0, max(0.0, v * (r.val[0] + u[2] * (r.val[1] - r.val[0]))))
    return tuple(round(float(c), 4) for c in colorsys.hsv_to_rgb(h, s, v))


def draw_shade(name: str, rgb: tuple[float, float, float], rng: np.random.Generator) -> tuple:
    """A random shade of colour ``name`` (palette rgb) within its range."""
    return shade(rgb, SHADES[name], rng.random(3))


def in_shade_range(name: str, palette_rgb, rgb, tol: float = 1e-3) -> bool:
    """True when rgb is a shade of colour ``name`` (its HSV within SHADES[name])."""
    r = SHADES[name]
    h0, s0, v0 = colorsys.rgb_to_hsv(*palette_rgb)
    h, s, v = colorsys.rgb_to_hsv(*rgb)
    dh = ((h - h0 + 0.5) % 1.0 - 0.5) * 360.0
    # shades are stored to 4 decimals, which moves the hue of a low-chroma colour (a dark
    # grey-blue "black") by up to 60 deg x 1e-4 / chroma: that much more tolerance
    tol_h = 0.5 + 6e-3 / max(v * s, 1e-9)
    ok_h = abs(dh) <= r.hue_deg + tol_h or s < 0.05 or v < 0.05  # hue undefined when grey/dark
    ok_s = s <= min(1.0, s0 * r.sat[1]) + tol and s >= s0 * r.sat[0] - tol
    ok_v = v0 * r.val[0] - tol <= v <= min(1.0, v0 * r.val[1]) + tol
    return ok_h and ok_s and ok_v
