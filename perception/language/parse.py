"""The typed parse of a command, and the typed refusal.

A ``CommandParse`` is a small tree: the target ``ObjectPhrase`` (head class, colour, a ranking
``Rank``, a size filter), an optional ``Relation`` to one or two reference phrases, and every
token with the role it played. ``compact()`` writes it on one line, the form the hand-written
test commands state their expected parse in, e.g. ``red mug left_of(bowl)`` or
``* @largest`` (a generic head) or ``cube @leftmost#2``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

# refusal codes of NotUnderstood
REFUSALS = (
    "not_text", "empty", "too_long", "gibberish", "unknown_words", "negation", "several_targets",
    "no_object", "conflict", "too_complex", "not_understood", "no_place", "place_relation",
)  # fmt: skip


class NotUnderstood(ValueError):
    """A command the robot must not act on: ``code`` (one of REFUSALS), the words at fault,
    and a one-line message for the operator."""

    def __init__(self, code: str, message: str, words: tuple[str, ...] = ()) -> None:
        if code not in REFUSALS:
            raise ValueError(f"unknown refusal code {code!r}")
        self.code, self.words = code, tuple(words)
        super().__init__(message)

    def to_json(self) -> dict:
        return {"code": self.code, "message": str(self), "words": list(self.words)}


class WordMeaning(NamedTuple):
    """How one object word (or collocation) was read. word: as written; concept: the colour or
    class it names (the word itself for an open vocabulary); kind: colour | object; via: the
    trained word it matched ('' when it is one, 'wordnet:<word>' through the lexicon, 'open');
    direct: a trained word; plural: a plural form; open: an open-vocabulary noun; modifier: an
    object word before the head, dropped ("dish" in "dish plate"); also: the other classes it
    names as well (WordNet's "tin" is a can and a canister: either one is the target)."""

    word: str
    concept: str
    kind: str
    via: str = ""
    cost: float = 0.0
    direct: bool = True
    plural: bool = False
    open: bool = False
    modifier: bool = False
    also: tuple[str, ...] = ()

    def to_json(self) -> dict:
        """Plain JSON types (``also`` as a list), so a record read back compares equal."""
        return {**self._asdict(), "also": list(self.also)}


@dataclass(frozen=True)
class Rank:
    """A ranking qualifier. criterion: perception.spatial.vocabulary.CRITERIA or tallest /
    shortest; ordinal: 1 = the extreme (None for center / mid_depth); anchor: robot | operator
    for nearest / farthest (distance from whom); implicit_direction: an ordinal with no side
    ("the third cube"), counted from the left."""

    criterion: str
    ordinal: int | None = 1
    anchor: str | None = None
    implicit_direction: bool = False

    def compact(self) -> str:
        s = f"@{self.criterion}"
        if self.ordinal not in (None, 1):
            s += f"#{self.ordinal}"
        if self.anchor == "operator":
            s += ":me"
        return s


@dataclass(frozen=True)
class ObjectPhrase:
    """One object phrase. head: class concept or None (a generic head: any class); colour:
    colour concept or None; rank; size_filter: a positive size word beside a rank ("the small
    cube on the left": among the small ones); count: a stated number ("of the two mugs");
    plural; words: the object words as written; meanings: how each was read."""

    head: str | None
    colour: str | None = None
    rank: Rank | None = None
    size_filter: str | None = None
    count: int | None = None
    plural: bool = False
    words: tuple[str, ...] = ()
    meanings: tuple[WordMeaning, ...] = ()

    @property
    def head_meaning(self) -> WordMeaning | None:
        return next((m for m in self.meanings if m.kind == "object" and not m.modifier), None)

    @property
    def heads(self) -> tuple[str, ...]:
        """Every class the head names: the head, then the others its word names as well (()
        for a generic head)."""
        if self.head is None:
            return ()
        m = self.head_meaning
        return (self.head, *(() if m is None else m.also))

    @property
    def colour_meaning(self) -> WordMeaning | None:
        return next((m for m in self.meanings if m.kind == "colour"), None)

    @property
    def rank_pair(self) -> tuple[str, str | None] | None:
        return None if self.rank is None else (self.rank.criterion, self.rank.anchor)

    @property
    def phrase(self) -> str:
        """The canonical object phrase: colour and class concepts ("red mug"; "red" alone for a
        generic head)."""
        return " ".join(w for w in (self.colour, self.head) if w)

    @property
    def surface(self) -> str:
        """The object words as the user wrote them ("crimson cup")."""
        return " ".join(self.words)

    @property
    def substitutions(self) -> tuple[WordMeaning, ...]:
        """The words read through the WordNet lexicon."""
        return tuple(m for m in self.meanings if m.via.startswith("wordnet"))

    def compact(self) -> str:
        parts = [p for p in (self.colour, self.head or "*") if p]
        if self.rank is not None:
            parts.append(self.rank.compact())
        if self.size_filter is not None:
            parts.append(f"~{self.size_filter}")
        return " ".join(parts)

    def to_json(self) -> dict:
        return {
            "head": self.head,
            "colour": self.colour,
            "rank": None if self.rank is None else vars(self.rank),
            "size_filter": self.size_filter,
            "count": self.count,
            "words": list(self.words),
            "read_as": [m.to_json() for m in self.meanings],
        }


@dataclass(frozen=True)
class Relation:
    """kind: left_of, right_of, in_front_of, behind, near, above, below, on_top_of, inside,
    closest_to, farthest_from or between; references: one phrase, or two for between (the same
    phrase twice for "between the two cubes")."""

    kind: str
    references: tuple[ObjectPhrase, ...]

    def compact(self) -> str:
        return f"{self.kind}({', '.join(r.compact() for r in self.references)})"


@dataclass(frozen=True)
class CommandParse:
    """A whole understood command: its verb, target, relation and every token's role.
    place: where a place command puts the target ("put the cube in the bowl": inside(bowl)),
    one of words.PLACE_RELATIONS with one reference; None for a pick."""

    text: str
    verb: str | None
    target: ObjectPhrase
    relation: Relation | None = None
    tokens: tuple[tuple[str, str], ...] = ()
    place: Relation | None = None

    @property
    def phrases(self) -> tuple[ObjectPhrase, ...]:
        refs = () if self.relation is None else self.relation.references
        return (self.target, *dict.fromkeys(refs))

    def compact(self) -> str:
        rel = "" if self.relation is None else " " + self.relation.compact()
        place = "" if self.place is None else " -> " + self.place.compact()
        return self.target.compact() + rel + place

    def reference_parse(self) -> CommandParse | None:
        """The place reference as a command of its own (perception locates it like a target);
        None for a pick."""
        if self.place is None:
            return None
        return CommandParse(text=self.text, verb=None, target=self.place.references[0])

    def to_json(self) -> dict:
        return {
            "text": self.text,
            "verb": self.verb,
            "compact": self.compact(),
            "target": self.target.to_json(),
            "relation": None
            if self.relation is None
            else {
                "kind": self.relation.kind,
                "references": [r.to_json() for r in self.relation.references],
            },
            "tokens": [list(t) for t in self.tokens],
            "place": None
            if self.place is None
            else {"kind": self.place.kind, "reference": self.place.references[0].to_json()},
        }
