"""The CIEDE2000 and sRGB -> CIELAB used by benchmarks/colour_words_check.py, against published
values (Sharma, Wu, Dalal 2005, test pairs 1, 7 and 17; CIELAB of sRGB red)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

_PATH = Path(__file__).resolve().parents[2] / "benchmarks" / "colour_words_check.py"
_spec = importlib.util.spec_from_file_location("colour_words_check", _PATH)
check = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(check)


@pytest.mark.parametrize(
    ("lab1", "lab2", "expected"),
    [
        ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
        ((50.0, 0.0, 0.0), (50.0, -1.0, 2.0), 2.3669),
        ((50.0, 2.5, 0.0), (73.0, 25.0, -18.0), 27.1492),
    ],
)
def test_ciede2000_matches_the_published_pairs(lab1, lab2, expected):
    assert check.ciede2000(lab1, lab2) == pytest.approx(expected, abs=1e-4)
    assert check.ciede2000(lab2, lab1) == pytest.approx(expected, abs=1e-4)


def test_lab_of_srgb_red_and_the_transfer_curve():
    assert check.lab((1.0, 0.0, 0.0)) == pytest.approx((53.24, 80.09, 67.20), abs=0.02)
    # linear 0.2140 is sRGB 0.5 (the curve), which is L* 53.39
    assert check.linear_to_srgb([0.2140])[0] == pytest.approx(0.5, abs=1e-3)
    assert check.lab(check.linear_to_srgb([0.2140] * 3))[0] == pytest.approx(53.39, abs=0.05)
