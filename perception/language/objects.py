"""Object words of the command grammar: what a colour or class word is, and which words are
not understood.

``ObjectWords`` knows a backbone's trained words (``SemanticBackbone.vocabulary``: kind ->
concept -> words), reads plurals, asks the WordNet ``Lexicon`` about any other word (built only
when such a word first appears, so commands in trained words never touch WordNet), and, for an
open-vocabulary backbone, accepts any alphabetic word as a noun of the object phrase.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Mapping, Sequence

from perception.language.lexicon import Lexicon
from perception.language.parse import WordMeaning
from perception.language.words import GRAMMAR_WORDS

_ALPHA = re.compile(r"[a-z]+(?:['-][a-z]+)*")
_MAX_WORDS = 3
KINDS = {"colour": "colour", "object": "object"}


def plural_forms(word: str) -> tuple[str, ...]:
    """English plurals of a noun (or of a compound's last word): box -> boxes, dice -> dice."""
    *pre, last = word.split()
    if last.endswith(("s", "x", "z", "ch", "sh")):
        forms = [last + "es"]
    elif last.endswith("y") and last[-2:-1] not in "aeiou":
        forms = [last[:-1] + "ies"]
    else:
        forms = [last + "s"]
    return tuple(" ".join((*pre, f)) for f in forms)


class ObjectWords:
    """vocabulary: kind ('colour' / 'object') -> concept -> its trained words, or None for an
    open-vocabulary backbone; lexicon: a Lexicon or a zero-argument factory of one (None: no
    WordNet); open_vocabulary: unknown alphabetic words are object nouns (SAM3)."""

    def __init__(
        self,
        vocabulary: Mapping[str, Mapping[str, Sequence[str]]] | None,
        lexicon: Lexicon | Callable[[], Lexicon | None] | None = None,
        open_vocabulary: bool | None = None,
    ) -> None:
        self.open = vocabulary is None if open_vocabulary is None else open_vocabulary
        self._entries: dict[tuple[str, ...], WordMeaning] = {}
        for kind, concepts in (vocabulary or {}).items():
            if kind not in KINDS:
                raise ValueError(f"unknown word kind {kind!r}; allowed: {list(KINDS)}")
            for concept, ws in concepts.items():
                for w in (concept, *ws):
                    w = w.lower()
                    self._entries.setdefault(tuple(w.split()), WordMeaning(w, concept, kind))
                    if kind == "object":
                        for p in plural_forms(w):
                            key = tuple(p.split())
                            self._entries.setdefault(
                                key, WordMeaning(p, concept, kind, f"plural of {w}", plural=True)
                            )
        self.concepts = {kind: tuple(concepts) for kind, concepts in (vocabulary or {}).items()}
        self._lexicon_factory = lexicon if callable(lexicon) else None
        self._lexicon = None if callable(lexicon) else lexicon
        self._cache: dict[str, WordMeaning | None] = {}

    @property
    def classes(self) -> tuple[str, ...]:
        return self.concepts.get("object", ())

    @property
    def lexicon(self) -> Lexicon | None:
        if self._lexicon is None and self._lexicon_factory is not None:
            self._lexicon = self._lexicon_factory()
            self._lexicon_factory = None
        return self._lexicon

    def lookup(self, tokens: Sequence[str]) -> tuple[int, WordMeaning] | None:
        """The longest object word at the start of ``tokens``: (tokens used, meaning)."""
        for n in range(min(_MAX_WORDS, len(tokens)), 0, -1):
            hit = self._entries.get(tuple(tokens[:n]))
            if hit is not None:
                return n, hit

        if not tokens or tokens[0] in GRAMMAR_WORDS:
            return None
        if len(tokens) > 1 and self.lexicon is not None and not self.open:
            pair = self._wordnet(f"{tokens[0]} {tokens[1]}", grammar=frozenset())
            if pair is not None:
                return 2, pair
        m = self._wordnet(tokens[0])
        return None if m is None else (1, m)

    def _wordnet(self, word: str, grammar: frozenset[str] | None = None) -> WordMeaning | None:
        if word in self._cache:
            return self._cache[word]
        out = None
        if _ALPHA.fullmatch(word.replace(" ", "-")) and word not in (grammar or GRAMMAR_WORDS):
            if self.open:
                out = WordMeaning(word, word, "object", via="open", direct=False, open=True)
            elif self.lexicon is not None:
                s = self.lexicon.match(word)
                if s is not None:
                    kind = self.lexicon.kinds[s.concept]
                    plural = self._is_plural(word, kind)
                    out = WordMeaning(
                        word, s.concept, kind, f"wordnet:{s.via}", s.cost, False, plural,
                        also=s.also,
                    )  # fmt: skip
        self._cache[word] = out
        return out

    def _is_plural(self, word: str, kind: str) -> bool:
        if kind != "object" or self.lexicon is None:
            return False
        bases = self.lexicon.wordnet.base_forms(word, "n")
        return bool(bases) and word not in bases

    def noun_modifier(self, tokens: Sequence[str]) -> bool:
        """Is ``tokens[0]`` a noun (and no adjective) that WordNet knows, modifying the object
        word right after it ("coffee" in "coffee cup", "tea" in "tea cup")? Such a word names
        no object itself and is recorded with the role "modifier"."""

        if len(tokens) < 2 or self.open or self.lexicon is None:
            return False
        w = tokens[0]
        if w in GRAMMAR_WORDS or (w,) in self._entries or not w.isalpha():
            return False
        nxt = self.lookup(tokens[1:])
        if nxt is None or nxt[1].kind != "object":
            return False
        wn = self.lexicon.wordnet
        if any(wn.synsets(b, "a") for b in wn.base_forms(w, "a")):
            return False  # an adjective ("glowing") says something we cannot check: refused
        return any(wn.synsets(b, "n") for b in wn.base_forms(w, "n"))

    def unknown_words(self, tokens: Sequence[str], grammar: Iterable[str]) -> list[str]:
        """Tokens that are neither grammar nor an object word, in order (each once)."""
        grammar = frozenset(grammar)
        out: list[str] = []
        i = 0
        while i < len(tokens):
            t = tokens[i]
            if t in grammar or re.fullmatch(r"\d+(st|nd|rd|th)", t):
                i += 1
                continue
            hit = self.lookup(tokens[i:])
            if hit is None and self.noun_modifier(tokens[i:]):
                i += 1
                continue
            if hit is None:
                if t not in out:
                    out.append(t)
                i += 1
            else:
                i += hit[0]
        return out
