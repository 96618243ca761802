"""Out-of-vocabulary words -> the words a closed-vocabulary backbone was trained on, by WordNet.

A backbone trained on a fixed vocabulary (the sim backbone: 8 colours and 8 classes with a few
synonyms each) only understands the words it saw; its frozen sentence encoder maps many unseen
synonyms to the wrong concept ("crimson" lands nearer "purple" than "red"). SAM3 needs none of
this: its text encoder was trained on the open web. The lexicon gives the small backbone some of
that world knowledge without a language model: each word of the object phrase that no training
query contained is looked up in WordNet and, where it is a synonym, a kind (hypernym chain) or
a direct generalisation of exactly one trained concept, replaced by that concept's name.

Relation costs (``LexiconConfig``): synonym (shared synset) 0; each hypernym step up from the
word's synset, each similar-to step between adjectives and each derivation step (adjective
"amber" <-> noun "amber") ``step``; one hyponym step down (the trained word is a kind of the
query word: "block" -> "cube") ``down``; a word's later WordNet senses add ``sense`` per rank.
No sibling paths (up then down): "lime" is not "lemon". The best concept must beat every other
concept by ``margin``, otherwise the word is ambiguous and stays as it is, unless it is a
near-synonym (cost at most ``shared_max``) of each tied object concept: WordNet's "tin" is both
a can and a canister, so it names either one (``Substitution.also``) and the scene decides.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

from perception.language.wordnet import HYPERNYM, HYPONYM, SIMILAR, WordNet

_WORD_RE = re.compile(r"[a-z][a-z'-]*")
DERIVATION = "+"
# Which WordNet senses of a trained word count, by the kind of concept it names (wndb(5)
# lexicographer files): a colour is an adjective or a noun.attribute ("green" is also a street
# name of a drug, a noun.artifact); an object is a noun.artifact, noun.shape or noun.object.
KIND_LEXFILES: dict[str, frozenset[int]] = {
    "colour": frozenset({0, 7}),
    "object": frozenset({6, 17, 25}),
}
# A fruit on the table: an object concept whose own name is first a noun.food or noun.plant
# ("apple", "banana") also counts those senses, where WordNet files its kinds ("bosc" is a pear,
# the food; "plantain" a banana tree, the plant). Other objects do not: a plate is also a main
# course, a box a shrub.
NOUN_FOOD, NOUN_PLANT = 13, 20
FRUIT_LEXFILES = frozenset({NOUN_FOOD, NOUN_PLANT})


@dataclass(frozen=True)
class LexiconConfig:
    """step: cost of one hypernym / similar-to / derivation step; down: cost of the one allowed
    hyponym step; sense: added per rank of the query word's sense (0 = most frequent);
    max_cost: a worse match is no match; max_up: hypernym steps at most; margin: the best
    concept's lead over the runner-up concept; shared_max: a word tied between concepts names
    all of them when its best match costs at most this (a synonym of each, not a broader word:
    "container" is a box, a can and a glass, and stays refused)."""

    step: float = 1.0
    down: float = 1.5
    sense: float = 0.1
    max_cost: float = 2.5
    max_up: int = 2
    margin: float = 0.3
    shared_max: float = 0.5

    def __post_init__(self) -> None:
        for name in ("step", "down", "sense", "max_cost", "margin", "shared_max"):
            if getattr(self, name) < 0:
                raise ValueError(f"LexiconConfig.{name} must be >= 0")
        if self.max_up < 0:
            raise ValueError("LexiconConfig.max_up must be >= 0")


class Substitution(NamedTuple):
    """One rewritten word: the query's word(s), the concept it now names, the trained word it
    matched in WordNet, the match cost (0 = synonym), and the other concepts it names as well
    (a synonym of several: "tin" -> can, also canister)."""

    word: str
    concept: str
    via: str
    cost: float
    also: tuple[str, ...] = ()


class Rewrite(NamedTuple):
    """phrase: the phrase for the backbone; substitutions: what changed (empty: unchanged)."""

    phrase: str
    substitutions: tuple[Substitution, ...]


class Lexicon:
    """vocabulary: kind (a key of KIND_LEXFILES) -> concept name -> the words the backbone was
    trained on for it, e.g. ``{"colour": {"red": ("red", "scarlet")}, "object": {"mug":
    ("mug", "coffee mug")}}``; wordnet: a WordNet reader. ``rewrite(phrase)`` is cached."""

    def __init__(
        self,
        vocabulary: Mapping[str, Mapping[str, Sequence[str]]],
        wordnet: WordNet,
        config: LexiconConfig = LexiconConfig(),
    ) -> None:
        unknown = set(vocabulary) - set(KIND_LEXFILES)
        if unknown:
            raise ValueError(
                f"unknown concept kinds {sorted(unknown)}; allowed: {list(KIND_LEXFILES)}"
            )
        self.kinds = {c: k for k, cs in vocabulary.items() for c in cs}
        self.concepts = {
            c: tuple(w.lower() for w in ws) for cs in vocabulary.values() for c, ws in cs.items()
        }
        if not self.concepts:
            raise ValueError("Lexicon needs at least one concept")
        self.wordnet = wordnet
        self.config = config
        # every token of every trained word is known ("coffee" from "coffee mug")
        self.known = frozenset(t for ws in self.concepts.values() for w in ws for t in w.split())
        self._trained = frozenset(w for ws in self.concepts.values() for w in ws)
        self._word_concept = {w: c for c, ws in self.concepts.items() for w in ws if " " not in w}
        self._targets = self._target_synsets()
        self._cache: dict[str, Rewrite] = {}
        self._word_cache: dict[str, Substitution | None] = {}

    def _target_synsets(self) -> dict[tuple[int, str], list[tuple[str, str, int]]]:
        """synset -> [(concept, trained word, sense rank)] over every sense of every trained
        word that belongs to its concept's kind."""
        out: dict[tuple[int, str], list[tuple[str, str, int]]] = {}
        for concept, words in self.concepts.items():
            lexfiles = KIND_LEXFILES[self.kinds[concept]]
            if self.kinds[concept] == "object" and self._first_lexfile(concept) in FRUIT_LEXFILES:
                lexfiles = lexfiles | FRUIT_LEXFILES
            for w in words:
                for pos in ("n", "a"):
                    for base in self.wordnet.base_forms(w, pos):
                        for rank, key in enumerate(self.wordnet.synsets(base, pos)):
                            if self.wordnet.synset(key).lexfile in lexfiles:
                                out.setdefault(key, []).append((concept, w, rank))
        return out

    def _first_lexfile(self, name: str) -> int | None:
        """The lexicographer file of the most frequent noun sense of ``name``, None if none."""
        for base in self.wordnet.base_forms(name, "n"):
            for key in self.wordnet.synsets(base, "n"):
                return self.wordnet.synset(key).lexfile
        return None

    # ---- one word ----------------------------------------------------------------------

    def match(self, word: str) -> Substitution | None:
        """The concept ``word`` (one word or a WordNet collocation such as "navy blue") names,
        or None (known already, not in WordNet, too far, or ambiguous between concepts)."""
        word = word.lower().strip()
        if word in self._word_cache:
            return self._word_cache[word]
        best: dict[str, tuple[float, str]] = {}  # concept -> (cost, trained word)
        # "navy-blue" is WordNet's "navy blue"; some hyphenated lemmas ("sky-blue") are as written
        forms = dict.fromkeys((word, word.replace("-", " ")))
        bases = dict.fromkeys(
            (pos, b) for pos in ("n", "a") for f in forms for b in self.wordnet.base_forms(f, pos)
        )
        for pos, base in bases:
            for rank, key in enumerate(self.wordnet.synsets(base, pos)):
                for reached, cost in self._reach(key).items():
                    for concept, via, t_rank in self._targets.get(reached, ()):
                        total = cost + self.config.sense * (rank + t_rank)
                        if concept not in best or total < best[concept][0]:
                            best[concept] = (total, via)
        result = None
        order = {c: i for i, c in enumerate(self.concepts)}  # ties: the vocabulary's order
        ranked = sorted(best.items(), key=lambda kv: (kv[1][0], order[kv[0]]))
        if ranked and ranked[0][1][0] <= self.config.max_cost:
            concept, (cost, via) = ranked[0]
            lead = ranked[1][1][0] - cost if len(ranked) > 1 else float("inf")
            tied = tuple(c for c, (k, _) in ranked[1:] if k - cost < self.config.margin)
            if lead >= self.config.margin:
                result = Substitution(word, concept, via, round(cost, 3))
            elif cost <= self.config.shared_max and all(
                self.kinds[c] == "object" for c in (concept, *tied)
            ):  # a colour between two colours says nothing checkable: stays refused
                result = Substitution(word, concept, via, round(cost, 3), tied)
        self._word_cache[word] = result
        return result

    def _reach(self, start: tuple[int, str]) -> dict[tuple[int, str], float]:
        """Synsets reachable from ``start`` with their cost: up the hypernym chain (``max_up``
        steps), across similar-to / derivation links, and one hyponym step down from the start
        (or from its similar-to / derivation neighbours)."""
        cfg = self.config
        out: dict[tuple[int, str], float] = {start: 0.0}
        # lateral: similar-to and derivation neighbours of the start, one step
        lateral = {start: 0.0}
        for p in self.wordnet.synset(start).pointers:
            if p.symbol in (SIMILAR, DERIVATION):
                lateral.setdefault((p.offset, p.pos), cfg.step)
        for key, base_cost in lateral.items():
            out[key] = min(out.get(key, base_cost), base_cost)
            frontier = [key]
            for depth in range(1, cfg.max_up + 1):
                nxt = []
                for k in frontier:
                    for p in self.wordnet.synset(k).pointers:
                        if p.symbol in HYPERNYM:
                            t = (p.offset, p.pos)
                            c = base_cost + depth * cfg.step
                            if c < out.get(t, float("inf")):
                                out[t] = c
                            nxt.append(t)
                frontier = nxt
            for p in self.wordnet.synset(key).pointers:
                t = (p.offset, p.pos)
                # a step down ends the path: only a trained concept's synset can matter, and
                # none that is a plant ("herb" is no banana, though a banana tree is one)
                if (
                    p.symbol in HYPONYM
                    and t in self._targets
                    and self.wordnet.synset(t).lexfile != NOUN_PLANT
                ):
                    out[t] = min(out.get(t, float("inf")), base_cost + cfg.down)
        return out

    # ---- a phrase ----------------------------------------------------------------------

    def rewrite(self, phrase: str) -> Rewrite:
        """Replace each unknown word (or two-word WordNet collocation, tried first) of ``phrase``
        that names one trained concept by that concept's name; everything else is kept. In a
        compound the last object word is the head: an unknown word before it that names an
        object ("dish" in "dish plate") is dropped, not turned into a second object."""
        if phrase in self._cache:
            return self._cache[phrase]
        tokens = phrase.lower().split()
        out: list[tuple[str, Substitution | None]] = []
        i = 0
        while i < len(tokens):
            pair = " ".join(tokens[i : i + 2]) if i + 1 < len(tokens) else ""
            if pair and not set(tokens[i : i + 2]) <= self.known and pair not in self._trained:
                s = self.match(pair)
                if s is not None:
                    out.append((s.concept, s))
                    i += 2
                    continue
            tok = tokens[i]
            s = None if tok in self.known or not _WORD_RE.fullmatch(tok) else self.match(tok)
            out.append((s.concept if s is not None else tok, s))
            i += 1
        # the head (last) object word decides; unknown object words before it are dropped
        objs = [j for j, (w, sub) in enumerate(out) if self._object_concept(w, sub) is not None]
        if objs:
            head = self._object_concept(*out[objs[-1]])
            for j in objs[:-1]:
                w, sub = out[j]
                if sub is not None:  # "dish plate" -> plate, "cuboid block" -> cube
                    out[j] = ("", sub._replace(concept=head, via=f"modifier of {head!r}"))
        subs = tuple(s for _, s in out if s is not None)
        text = " ".join(w for w, _ in out if w)
        result = Rewrite(text if subs else phrase, subs)
        self._cache[phrase] = result
        return result

    def _object_concept(self, word: str, sub: Substitution | None) -> str | None:
        """The object concept a rewritten word names (a substitution, or a one-word trained
        word such as "plate"), else None."""
        concept = sub.concept if sub is not None else self._word_concept.get(word)
        return concept if concept is not None and self.kinds[concept] == "object" else None
