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
from sim.colour import ciede2000, lab, linear_to_srgb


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
