"""The object vocabulary: colour and class names, their synonyms, and the held-out words.

Data that scenes, perception (the training and validation splits, the WordNet lexicon's
evaluation) and episodes share, read from ``scenes/objects.yaml``. Held out from training
(``held_out_words``): the first synonym of every colour and class, or the words an entry lists
under ``held_out`` (orange and green list none: see the note in that file). The novel classes
(``novel_classes``) are words of the world outside training: only ``all_words`` has them.
The training query phrasings and held-out colour-class combinations live with the training code
(``perception/training/vocab.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import yaml

SPLITS = ("train", "val")


@dataclass(frozen=True)
class Vocabulary:
    """colors / classes: canonical names in the shards' order; *_synonyms: name -> words;
    held_out: name -> its held-out synonyms, for the names that override the default (the
    first synonym)."""

    colors: tuple[str, ...]
    classes: tuple[str, ...]
    color_synonyms: dict[str, tuple[str, ...]]
    class_synonyms: dict[str, tuple[str, ...]]
    held_out: dict[str, tuple[str, ...]] = field(default_factory=dict)
    novel_synonyms: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for c in self.colors:
            if c not in self.color_synonyms:
                raise ValueError(f"colour {c!r} has no synonyms entry")
        for c in self.classes:
            if c not in self.class_synonyms:
                raise ValueError(f"class {c!r} has no synonyms entry")
        synonyms = {**self.color_synonyms, **self.class_synonyms}
        for name, words in self.held_out.items():
            if name not in synonyms:
                raise ValueError(f"held_out names {name!r}, which is no colour or class")
            stray = set(words) - set(synonyms[name])
            if stray:
                raise ValueError(f"{name}: held-out words {sorted(stray)} are not its synonyms")

    def color_words(self, color: str, split: str) -> tuple[str, ...]:
        """Words that may name ``color`` in ``split`` (val: the name and every synonym; train:
        those without a held-out word in them, e.g. not "coffee cup" when "cup" is held out)."""
        return self._words(color, self.color_synonyms[color], split)

    def class_words(self, cls: str, split: str) -> tuple[str, ...]:
        return self._words(cls, self.class_synonyms[cls], split)

    def _words(self, name: str, syn: tuple[str, ...], split: str) -> tuple[str, ...]:
        _check_split(split)
        if split == "val":
            return (name, *syn)
        held = set(self.held_out_words())
        # a held-out word or phrase, or a phrase with a held-out word in it ("coffee cup")
        return (name, *(w for w in syn if w not in held and not held & set(w.split())))

    def trained_words(self) -> dict[str, dict[str, list[str]]]:
        """Every word the training split names each concept with, by kind: ``{"colour": {"red":
        ["red", "scarlet", ...]}, "object": {...}}``. Shipped with the backbone checkpoint so
        the Localizer's lexicon knows which words the backbone was trained on."""
        return {
            "colour": {c: list(self.color_words(c, "train")) for c in self.colors},
            "object": {c: list(self.class_words(c, "train")) for c in self.classes},
        }

    def held_out_of(self, name: str) -> tuple[str, ...]:
        """The held-out synonyms of one colour or class: its ``held_out`` words, by default its
        first synonym."""
        synonyms = self.color_synonyms.get(name, self.class_synonyms.get(name))
        if synonyms is None:
            raise ValueError(f"{name!r} is no colour or class")
        return self.held_out.get(name, synonyms[:1])

    def all_words(self) -> dict[str, dict[str, list[str]]]:
        """Every word of every concept, by kind (``{"colour": {"red": ["crimson", ...]},
        "object": {...}}``), the novel classes (never trained on) included: how the ground
        truth reads a command."""
        objects = {c: list(self.class_synonyms[c]) for c in self.classes}
        objects.update({c: list(w) for c, w in self.novel_synonyms.items()})
        return {"colour": {c: list(self.color_synonyms[c]) for c in self.colors}, "object": objects}

    def with_novel(self) -> Vocabulary:
        """This vocabulary with the novel classes as trained ones, after the base classes (the
        index order datagen's ``class_order`` gives them). Their first synonym is held out like
        every class's ("plantain" for banana)."""
        novel = tuple(sorted(set(self.novel_synonyms) - set(self.classes)))
        return Vocabulary(
            self.colors,
            (*self.classes, *novel),
            self.color_synonyms,
            {**self.class_synonyms, **{c: self.novel_synonyms[c] for c in novel}},
            self.held_out,
            {},
        )

    def held_out_words(self) -> tuple[str, ...]:
        """The words no training query contains, colours first."""
        return tuple(w for c in (*self.colors, *self.classes) for w in self.held_out_of(c))


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"split {split!r}; allowed: {SPLITS}")


def load_vocabulary(path: str | Path | None = None) -> Vocabulary:
    """From ``scenes/objects.yaml`` (default: the packaged file). Colours/classes sorted, the
    order datagen uses for its index arrays."""
    if path is None:
        text = resources.files("scenes").joinpath("objects.yaml").read_text()
    else:
        text = Path(path).read_text()
    raw = yaml.safe_load(text)
    colors = tuple(sorted(raw["colors"]))
    classes = tuple(sorted(raw["classes"]))
    entries = {**raw["colors"], **raw["classes"]}
    return Vocabulary(
        colors,
        classes,
        {c: tuple(raw["colors"][c].get("synonyms", ())) for c in colors},
        {c: tuple(raw["classes"][c].get("synonyms", ())) for c in classes},
        {c: tuple(e["held_out"]) for c, e in entries.items() if "held_out" in e},
        {c: tuple(e.get("synonyms", ())) for c, e in (raw.get("novel_classes") or {}).items()},
    )
