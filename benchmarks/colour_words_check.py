"""Which of the eight scene colours each colour word names, by two references and the lexicon.

For every colour synonym in ``scenes/objects.yaml`` and every extra word (default: *amber* and
*lime*, removed from it as ambiguous) this prints:
- the WordNet 3.0 colour senses of the word (adjective / noun.attribute glosses);
- what the Localizer's lexicon (fitted to the trained words) reads it as;
- the two nearest of the eight basic colour names in the xkcd colour-naming survey (the survey's
  RGB for each name, as shipped in ``matplotlib.colors.XKCD_COLORS``), by CIEDE2000;
- the two nearest scene colours (the palette's linear RGB, converted to sRGB), by CIEDE2000.
A word whose references disagree, or whose two nearest colours are close, names no one colour.

    .venv/bin/python benchmarks/colour_words_check.py [--words amber lime]
"""

from __future__ import annotations

import argparse
from importlib import resources

import numpy as np
import yaml
from matplotlib.colors import XKCD_COLORS, to_rgb

from perception.language import Lexicon, WordNet
from perception.language.vocabulary import load_vocabulary

# linear sRGB -> CIE XYZ (the sRGB primaries, D65) and the D65 white point
_M_XYZ = np.array(
    [
        [0.4124564, 0.3575761, 0.1804375],
        [0.2126729, 0.7151522, 0.0721750],
        [0.0193339, 0.1191920, 0.9503041],
    ]
)
_WHITE = _M_XYZ.sum(axis=1)


def lab(srgb) -> np.ndarray:
    """sRGB in [0, 1] -> CIELAB (D65)."""
    c = np.asarray(srgb, float)
    linear = np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)
    t = (_M_XYZ @ linear) / _WHITE
    f = np.where(t > (6 / 29) ** 3, np.cbrt(t), t / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def ciede2000(lab1, lab2) -> float:
    """CIEDE2000 colour difference (Sharma, Wu, Dalal 2005; kL = kC = kH = 1)."""
    (L1, a1, b1), (L2, a2, b2) = lab1, lab2
    c7 = ((np.hypot(a1, b1) + np.hypot(a2, b2)) / 2) ** 7
    g = 0.5 * (1 - np.sqrt(c7 / (c7 + 25.0**7)))
    a1, a2 = (1 + g) * a1, (1 + g) * a2
    c1, c2 = np.hypot(a1, b1), np.hypot(a2, b2)
    h1, h2 = np.degrees(np.arctan2(b1, a1)) % 360, np.degrees(np.arctan2(b2, a2)) % 360
    dh = 0.0 if c1 * c2 == 0 else (h2 - h1 + 180) % 360 - 180
    d_hue = 2 * np.sqrt(c1 * c2) * np.sin(np.radians(dh / 2))
    l_bar, c_bar = (L1 + L2) / 2, (c1 + c2) / 2
    if c1 * c2 == 0:
        h_bar = h1 + h2
    elif abs(h1 - h2) <= 180:
        h_bar = (h1 + h2) / 2
    else:
        h_bar = (h1 + h2 + 360) / 2 if h1 + h2 < 360 else (h1 + h2 - 360) / 2
    t = (
        1
        - 0.17 * np.cos(np.radians(h_bar - 30))
        + 0.24 * np.cos(np.radians(2 * h_bar))
        + 0.32 * np.cos(np.radians(3 * h_bar + 6))
        - 0.20 * np.cos(np.radians(4 * h_bar - 63))
    )
    s_l = 1 + 0.015 * (l_bar - 50) ** 2 / np.sqrt(20 + (l_bar - 50) ** 2)
    s_c, s_h = 1 + 0.045 * c_bar, 1 + 0.015 * c_bar * t
    c_bar7 = c_bar**7
    r_t = (
        -2
        * np.sqrt(c_bar7 / (c_bar7 + 25.0**7))
        * np.sin(np.radians(60 * np.exp(-(((h_bar - 275) / 25) ** 2))))
    )
    dl, dc, dhh = (L2 - L1) / s_l, (c2 - c1) / s_c, d_hue / s_h
    return float(np.sqrt(dl**2 + dc**2 + dhh**2 + r_t * dc * dhh))


def linear_to_srgb(rgb) -> np.ndarray:
    rgb = np.asarray(rgb, float)
    return np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)


def nearest(word_lab, refs: dict[str, np.ndarray]) -> str:
    d = sorted((ciede2000(word_lab, r), name) for name, r in refs.items())
    return ", ".join(f"{name} {v:.1f}" for v, name in d[:2])


def colour_glosses(wordnet: WordNet, word: str) -> list[str]:
    out = []
    for pos in ("a", "n"):
        for base in wordnet.base_forms(word, pos):
            for key in wordnet.synsets(base, pos):
                s = wordnet.synset(key)
                if s.lexfile in (0, 7):  # adj.all, noun.attribute: the colour senses
                    out.append(f"{pos}: {s.gloss.split(';')[0].strip()}")
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--words", nargs="*", default=["amber", "lime"], metavar="WORD")
    args = ap.parse_args()
    vocab = load_vocabulary()
    palette = yaml.safe_load(resources.files("scenes").joinpath("objects.yaml").read_text())
    palette = palette["colors"]
    survey = {c: lab(to_rgb(XKCD_COLORS[f"xkcd:{c}"])) for c in vocab.colors}
    scene = {c: lab(linear_to_srgb(palette[c]["rgb"])) for c in vocab.colors}
    wordnet = WordNet()
    lexicon = Lexicon(vocab.trained_words(), wordnet)
    held = set(vocab.held_out_words())
    rows = [(w, c) for c in vocab.colors for w in vocab.color_synonyms[c]]
    rows += [(w, "-") for w in args.words]
    for word, label in rows:
        tag = "held out" if word in held else ("trained" if label != "-" else "not listed")
        sub = lexicon.match(word) if word not in lexicon.known else None
        lex = "trained word" if word in lexicon.known else (sub.concept if sub else "unchanged")
        print(f"{word!r} (label {label}, {tag}); lexicon: {lex}")
        for g in colour_glosses(wordnet, word)[:2]:
            print(f"    WordNet  {g}")
        hexcode = XKCD_COLORS.get(f"xkcd:{word}")
        if hexcode is None:
            print("    survey   (no entry)")
            continue
        w_lab = lab(to_rgb(hexcode))
        print(f"    survey   {hexcode}: nearest names {nearest(w_lab, survey)}")
        print(f"    palette  nearest scene colours {nearest(w_lab, scene)}")


if __name__ == "__main__":
    main()
