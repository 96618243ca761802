"""Shades stay their colour name (an outside reference: the xkcd colour survey), light colour."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from matplotlib.colors import XKCD_COLORS, to_rgb

from sim.appearance import SHADES, draw_shade, in_shade_range, light_rgb, shade
from sim.colour import ciede2000, lab
from sim.objects import load_vocabulary
from sim.scene import ObjectSpec, SceneError
from sim.scene_yaml import load_scene

VOCAB = load_vocabulary()
SURVEY = {c: lab(to_rgb(XKCD_COLORS[f"xkcd:{c}"])) for c in VOCAB.colors}


def nearest_name(rgb) -> str:
    # MuJoCo shades without gamma: an rgba value is the displayed (sRGB) colour
    return min(SURVEY, key=lambda n: ciede2000(lab(np.asarray(rgb)), SURVEY[n]))


@pytest.mark.parametrize("name", sorted(VOCAB.colors))
def test_every_shade_of_a_colour_is_still_named_that_colour(name):
    base = VOCAB.colors[name]
    corners = [shade(base, SHADES[name], np.array(u)) for u in itertools.product([0, 1], repeat=3)]
    rng = np.random.default_rng(0)
    drawn = [draw_shade(name, base, rng) for _ in range(150)]
    for rgb in corners + drawn:
        assert nearest_name(rgb) == name, rgb
        assert in_shade_range(name, base, rgb)


def test_a_shade_check_refuses_another_colour():
    assert not in_shade_range("red", VOCAB.colors["red"], VOCAB.colors["orange"])
    assert not in_shade_range("white", VOCAB.colors["white"], VOCAB.colors["black"])
    cfg = load_scene(None)
    with pytest.raises(SceneError, match=r"objects\[0\]\.rgb.*not a shade of red"):
        cfg.with_objects((ObjectSpec("m", "mug", "red", (0.6, 0.0), rgb=(0.1, 0.2, 0.9)),))
    with pytest.raises(SceneError, match=r"objects\[0\]\.finish"):
        cfg.with_objects((ObjectSpec("m", "mug", "red", (0.6, 0.0), finish="chrome"),))


def test_warm_light_is_redder_than_daylight():
    warm, day = light_rgb(2700), light_rgb(6500)
    assert warm[2] < 0.4 < 0.95 < day[2] and warm[0] == pytest.approx(1.0)
    assert light_rgb(1000) == warm  # clipped to the tabulated range


def test_a_dark_shade_rounded_to_four_decimals_is_still_its_colour():
    # drawn for black at the edge of its hue range (seed 23.8M's `all` world); rounding to 4
    # decimals moved its hue 0.53 deg further, and the scene was rejected
    black = (0.06, 0.06, 0.07)
    assert in_shade_range("black", black, (0.0518, 0.0544, 0.0594))
    assert not in_shade_range("black", black, (0.0594, 0.0518, 0.0518))  # reddish: not black
    red = (0.8, 0.08, 0.08)
    assert not in_shade_range("red", red, (0.8, 0.3, 0.08))  # 18 deg off, red allows 6: still
