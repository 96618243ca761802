"""The state of one object phrase while the grammar reads it (``PhraseBuilder``), and the
rules that turn it into an ``ObjectPhrase``: the last object word is the head, a size word
is a superlative unless a rank is there too (then it filters), a bare ordinal counts from the
left, a partitive ("the left one of the two mugs") takes its object from its inner phrase.
Conflicts (two colours, ranks or sizes) are refused through the parser's ``refuse``."""

from __future__ import annotations

from typing import Protocol

from perception.language.parse import NotUnderstood, ObjectPhrase, Rank, WordMeaning


class Refuser(Protocol):
    def refuse(self, code: str, message: str, words: tuple[str, ...] = ()) -> NotUnderstood: ...


class PhraseBuilder:
    """Mutable state of one object phrase while it is parsed; ``build`` freezes it."""

    def __init__(self, role: str) -> None:
        self.role = role
        self.count: int | None = None
        self.ordinal: int | None = None
        self.size: str | None = None
        self.rank: tuple[str, str | None] | None = None
        self.side: str | None = None
        self.colour: WordMeaning | None = None
        self.head: WordMeaning | None = None
        self.generic = False
        self.plural = False
        self.open_head = False
        self.words: list[str] = []
        self.subs: list[WordMeaning] = []

    def set_colour(self, p: Refuser, m: WordMeaning, toks: list[str]) -> None:
        if self.colour is not None and self.colour.concept != m.concept:
            raise p.refuse(
                "conflict",
                f"two colours for one object ({self.colour.word!r}, {m.word!r})",
                (self.colour.word, m.word),
            )
        self.colour = m
        self.words += toks

    def set_ordinal(self, p: Refuser, k: int, toks: list[str]) -> None:
        if self.ordinal is not None or k < 1:
            raise p.refuse("conflict", "two ordinals for one object", tuple(toks))
        self.ordinal = k

    def set_size(self, p: Refuser, val, toks: list[str]) -> None:
        crit, degree = val
        if self.size is not None and self.size != crit:
            raise p.refuse("conflict", "two sizes for one object", tuple(toks))
        self.size = crit
        self.size_degree = degree

    def set_rank(self, p: Refuser, val, toks: list[str]) -> None:
        crit, anchor = val
        if self.rank is not None and self.rank[0] != crit:
            raise p.refuse(
                "conflict",
                f"two spatial qualifiers for one object ({self.rank[0]}, {crit}); use one",
                tuple(toks),
            )
        self.rank = (crit, anchor if anchor is not None else (self.rank or (None, None))[1])

    def set_side(self, p: Refuser, crit: str, toks: list[str]) -> None:
        if self.rank is not None and self.rank[0] != crit:
            raise p.refuse("conflict", "two spatial qualifiers for one object", tuple(toks))
        self.rank = (crit, "robot" if crit in ("nearest", "farthest") else None)
        self.side = crit

    def set_head(self, p: Refuser, heads: list[tuple[WordMeaning, list[str]]]) -> None:
        # compounds: the last object word is the head; an earlier one is a modifier only
        # when it is no trained object word of its own ("dish plate" read by WordNet)
        *mods, (head, toks) = heads
        for m, mt in mods:
            if m.direct:  # "mug bowl", "mug mug": two objects named
                raise p.refuse(
                    "several_targets", f"two objects named ({m.word!r}, {head.word!r})",
                    (m.word, head.word),
                )  # fmt: skip
            self.words += mt
            if not m.direct:
                self.subs.append(m._replace(concept=head.concept, modifier=True))
        self.head = head
        self.plural = head.plural
        self.open_head = head.open
        self.words += toks

    def absorb(self, p: Refuser, inner: ObjectPhrase) -> None:
        """A partitive: "the left one of the two mugs" takes its object from "the two mugs"."""
        if inner.rank is not None and self.rank is not None:
            raise p.refuse("conflict", "two spatial qualifiers for one object")
        self.head_phrase = inner
        self.generic = inner.head is None
        self.plural = False
        self.count = inner.count

    def build(self, p: Refuser) -> ObjectPhrase:
        inner: ObjectPhrase | None = getattr(self, "head_phrase", None)
        colour = self.colour or (None if inner is None else inner.colour_meaning)
        if inner is not None and self.colour is not None and inner.colour is not None:
            if inner.colour != self.colour.concept:
                raise p.refuse("conflict", "two colours for one object")
        head = self.head if inner is None else inner.head_meaning
        if self.plural and self.role == "target":
            raise p.refuse("several_targets", "one object at a time, please; name just one")
        rank = self.rank if self.rank is not None else (None if inner is None else inner.rank_pair)
        ordinal = self.ordinal
        implicit = False
        if ordinal is not None and rank is None:
            if self.size is not None:  # "the second biggest box"
                rank, size = (self.size, None), None
            else:  # "the third cube": counted from the left, as one reads
                rank, implicit = ("leftmost", None), True
        size = self.size if not (ordinal is not None and rank and rank[0] == self.size) else None
        if rank is None and size is not None and getattr(self, "size_degree", "") != "positive":
            rank, size = (size, None), None  # "the biggest object", "the smaller cube"
        if rank is None and size is not None:
            rank, size = (size, None), None  # "the small thing": the smallest of them
        q = None
        if rank is not None:
            crit, anchor = rank
            if crit in ("nearest", "farthest") and anchor is None:
                anchor = "robot"
            q = Rank(
                criterion=crit,
                ordinal=None if crit in ("center", "mid_depth") else (ordinal or 1),
                anchor=anchor,
                implicit_direction=implicit,
            )
        words = tuple(self.words) + (() if inner is None else inner.words)
        subs = tuple(self.subs) + (() if inner is None else inner.meanings)
        meanings = tuple(m for m in (colour, head) if m is not None)
        return ObjectPhrase(
            head=None if head is None else head.concept,
            colour=None if colour is None else colour.concept,
            rank=q,
            size_filter=size,
            count=self.count,
            plural=self.plural,
            words=words,
            meanings=tuple(dict.fromkeys(meanings + subs)),
        )
