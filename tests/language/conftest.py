"""A tiny WordNet database in the wndb(5) file format, written by the tests (no system package).

Each synset: (name, pos, lexfile, lemmas, pointers as (symbol, target name)). Offsets are the
byte offsets of the data lines, 8 digits wide, so every line's length is known before they are.
"""

from __future__ import annotations

from pathlib import Path

import pytest

HEADER = "  1 A test WordNet database written by tests/language/conftest.py.  \n"

# lexfiles: 0 adj.all, 6 noun.artifact, 7 noun.attribute, 13 noun.food, 20 noun.plant
SYNSETS = [
    ("color", "n", 7, ["color", "colour"], []),
    ("red_n", "n", 7, ["red", "redness"], [("@", "color")]),
    ("crimson_n", "n", 7, ["crimson", "deep_red"], [("@", "red_n")]),
    ("blue_n", "n", 7, ["blue"], [("@", "color")]),
    ("navy_n", "n", 7, ["navy_blue", "navy"], [("@", "blue_n")]),
    ("green_n", "n", 7, ["green"], [("@", "color")]),
    ("drug", "n", 6, ["jet", "green", "special_k"], []),  # a rare sense of a colour word
    ("vessel", "n", 6, ["vessel"], []),
    ("cup", "n", 6, ["cup"], [("@", "vessel"), ("~", "teacup")]),
    ("teacup", "n", 6, ["teacup"], [("@", "cup")]),
    ("mug", "n", 6, ["mug"], [("@", "vessel")]),
    ("bottle", "n", 6, ["bottle"], [("@", "vessel"), ("~", "flask")]),
    ("flask", "n", 6, ["flask"], [("@", "bottle")]),
    ("box", "n", 6, ["box"], [("@", "vessel"), ("~", "carton")]),
    ("carton", "n", 6, ["carton"], [("@", "box")]),
    ("can", "n", 6, ["can", "tin", "tin_can"], [("@", "vessel")]),  # "tin" names two synsets
    ("canister", "n", 6, ["canister", "tin"], [("@", "vessel")]),
    ("dish", "n", 6, ["dish"], [("@", "vessel"), ("~", "bowl"), ("~", "plate")]),
    ("bowl", "n", 6, ["bowl"], [("@", "dish")]),
    ("plate", "n", 6, ["plate"], [("@", "dish")]),
    ("citrus", "n", 13, ["citrus"], [("~", "lemon"), ("~", "lime")]),
    ("lemon", "n", 13, ["lemon"], [("@", "citrus")]),
    ("lime", "n", 13, ["lime"], [("@", "citrus")]),
    # a fruit is a food (13) or a plant (20); a plate is also a main course (food)
    ("pear", "n", 13, ["pear"], [("~", "bosc")]),
    ("bosc", "n", 13, ["bosc"], [("@", "pear")]),
    ("herb", "n", 20, ["herb"], [("~", "banana_tree")]),
    ("banana_tree", "n", 20, ["banana", "banana_tree"], [("@", "herb"), ("~", "dwarf_banana")]),
    ("dwarf_banana", "n", 20, ["dwarf_banana"], [("@", "banana_tree")]),
    ("main_course", "n", 13, ["main_course", "plate"], []),
    ("red_a", "a", 0, ["red", "scarlet", "crimson"], [("+", "red_n")]),
    ("dark_a", "a", 0, ["dark"], [("&", "black_a")]),
    ("black_a", "a", 0, ["black"], []),
]


def _data_line(name, syn, offsets) -> str:
    _, pos, lexfile, lemmas, ptrs = syn
    words = " ".join(f"{w} 0" for w in lemmas)
    pp = " ".join(f"{sym} {offsets[t]:08d} {by_name(t)[1]} 0000" for sym, t in ptrs)
    head = f"{offsets.get(name, 0):08d} {lexfile:02d} {pos} {len(lemmas):02x} {words} "
    return f"{head}{len(ptrs):03d} {pp + ' ' if pp else ''}| the {name} synset  \n"


def by_name(name):
    return next(s for s in SYNSETS if s[0] == name)


def write_wordnet(root: Path) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    offsets: dict[str, int] = {}
    for pos in ("n", "a"):
        at = len(HEADER.encode())
        for s in (
            s for s in SYNSETS if s[1] == pos
        ):  # every field is fixed width, so a placeholder line has the real length
            offsets[s[0]] = at
            at += len(_data_line(s[0], s, {k[0]: 0 for k in SYNSETS}).encode())
    for pos, file in (("n", "noun"), ("a", "adj")):
        syns = [s for s in SYNSETS if s[1] == pos]
        data = HEADER + "".join(_data_line(s[0], s, offsets) for s in syns)
        (root / f"data.{file}").write_text(data)
        index: dict[str, list[str]] = {}
        for s in syns:
            for w in s[3]:
                index.setdefault(w.lower(), []).append(s[0])
        lines = [HEADER]
        for lemma in sorted(index):
            names = index[lemma]
            offs = " ".join(f"{offsets[n]:08d}" for n in names)
            lines.append(f"{lemma} {pos} {len(names)} 0 {len(names)} 0 {offs}  \n")
        (root / f"index.{file}").write_text("".join(lines))
    (root / "noun.exc").write_text("dishes dish\n")
    (root / "adj.exc").write_text("")
    return root


@pytest.fixture(scope="session")
def wordnet_root(tmp_path_factory) -> Path:
    return write_wordnet(tmp_path_factory.mktemp("wordnet"))


@pytest.fixture(scope="session")
def wordnet_synsets() -> list:
    return SYNSETS
