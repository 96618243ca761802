"""Command understanding without a language model: a small grammar over closed word classes.

    command    := filler* [verb] filler* object filler*
                | filler* place-verb filler* object [relation object] place filler*
                | filler* verb filler* object ("and" | "and then") place-verb "it" place filler*
    place      := place-relation object   (in, on, left of, right of, in front of, behind,
                                            next to; the relation after the target phrase)
    object     := [det] [number] premod* head postmod*
    premod     := ordinal | size | rank | colour | shade
    head       := class word | generic ("one", "thing", "object", "item") | partitive
    partitive  := [head] "of" [det] [number] object          ("the left one of the two mugs")
    postmod    := clause-filler | "on the table" | colour | size | rank | "from the <side>"
                | anchor ("to you", "to me") | relation object | ("to" | "from") object
    relation   := left of | right of | in front of | behind | near | on | in | above | below
                | closest to | farthest from | between object ("and" object)?

The word classes are in ``perception.language.words``; object words come from an
``ObjectWords`` table (the backbone's trained words, the WordNet lexicon for others, or any
noun for an open-vocabulary backbone). Every token is accounted for: the parse records each
token's role, and a command with a token of no role is refused (``NotUnderstood``) with the
words named. Refused outright: negation, several targets, no object, pronouns, conflicting
attributes, nested relations. Ambiguity that geometry can settle ("the third cube" on a table
with one cube) is not the parser's business: the parse goes through and selection says why.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass

from perception.language import words as W
from perception.language.objects import ObjectWords, WordMeaning
from perception.language.parse import (
    CommandParse,
    NotUnderstood,
    ObjectPhrase,
    Relation,
)
from perception.language.phrase import PhraseBuilder

MAX_CHARS = 300
MAX_TOKENS = 40
_WORD_RE = re.compile(r"[a-z]+(?:['-][a-z]+)*|\d+(?:st|nd|rd|th)")
_STRIP = ',.!?;:"()[]'
_SEPARATORS = frozenset(",.!?;:")
_NEGATING = frozenset(
    {"not", "no", "never", "dont", "except", "without", "nothing", "neither", "nor", "none",
     "avoid", "isnt", "besides", "instead"}
)  # fmt: skip
_NEGATING_PAIRS = {("other", "than"), ("anything", "but"), ("rather", "than"), ("apart", "from")}
_SHADES = frozenset({"light", "dark", "pale", "bright", "deep", "pastel", "vivid"})
_ORDINAL_DIGITS = re.compile(r"(\d+)(st|nd|rd|th)")


@dataclass
class _Token:
    text: str
    role: str = ""


def tokenize(text: str) -> list[str]:
    """Lower-case tokens: words (hyphens and apostrophes inside), digit ordinals, and any other
    chunk kept whole so that it can be named as not understood. Contractions are expanded."""
    text = unicodedata.normalize("NFKC", text).lower().replace("\u2019", "'")
    out: list[str] = []
    for chunk in text.split():
        core = chunk.strip(_STRIP)
        if not core:
            continue
        if core in W.CONTRACTIONS:
            out += W.CONTRACTIONS[core].split()
            continue
        if _WORD_RE.fullmatch(core):
            if core.endswith("'s") and core[:-2] and core not in W.GRAMMAR_WORDS:
                out += [core[:-2], "'s"]  # "the robot's left"
            elif "-" in core and core not in W.GRAMMAR_WORDS:
                out += [p for p in core.split("-") if p]  # "second-nearest"
            else:
                out.append(core)
        else:
            # punctuation inside a chunk ("mug,please") splits it; anything else stays whole
            parts = [p for p in re.split(r"[,.!?;:]+", core) if p]
            out += parts if all(_WORD_RE.fullmatch(p) for p in parts) else [core]
    return out


class _Parser:
    def __init__(self, text: str, tokens: list[str], vocab: ObjectWords) -> None:
        self.text = text
        self.toks = [_Token(t) for t in tokens]
        self.vocab = vocab
        self.i = 0
        self.placing = False  # a place verb: a relation after the target phrase is the place

    # ---- token access ------------------------------------------------------------------

    def _words(self, k: int = 0) -> tuple[str, ...]:
        return tuple(t.text for t in self.toks[self.i + k :])

    def grammar(self, k: int = 0) -> tuple[int, str, object] | None:
        """The longest grammar phrase at the cursor (+k): (length, category, value)."""
        rest = self._words(k)
        for n in range(min(W.MAX_PHRASE, len(rest)), 0, -1):
            hit = W.PHRASES.get(rest[:n])
            if hit is not None:
                return n, hit[0], hit[1]
        return None

    def object_word(self, k: int = 0) -> tuple[int, WordMeaning] | None:
        return self.vocab.lookup(self._words(k))

    def take(self, n: int, role: str) -> list[str]:
        got = self.toks[self.i : self.i + n]
        for t in got:
            t.role = role
        self.i += n
        return [t.text for t in got]

    @property
    def done(self) -> bool:
        return self.i >= len(self.toks)

    def refuse(self, code: str, message: str, words: tuple[str, ...] = ()) -> NotUnderstood:
        return NotUnderstood(code, f"{message} (in {self.text.strip()!r})", words)

    # ---- the command -------------------------------------------------------------------

    def command(self) -> CommandParse:
        verb = None
        self._fillers()
        g = self.grammar()
        if g is not None and g[1] in (W.VERB, W.PLACE_VERB):
            self.placing = g[1] == W.PLACE_VERB
            verb = " ".join(self.take(g[0], "verb"))
        self._fillers()
        if self.done:
            raise self.refuse("no_object", "the command names no object; say which one")
        target, relation = self.object_phrase("target")
        self._fillers(particles=True)
        if not self.placing and verb is not None and verb.split()[0] in W.RECIPIENT_VERBS:
            if self._words()[:2] == ("to", "me"):  # "give the mug to me": as "give me the mug"
                self.take(2, "recipient")
                self._fillers(particles=True)
        if not self.placing and self._and_put_it():  # "pick up the cube and put it in the bowl"
            self.placing = True
        place = None
        if self.placing:
            relation, place = self._place(relation)
            self._fillers(particles=True)
        if not self.done:
            g = self.grammar()
            if g is not None and g[1] in (W.CONJUNCTION, W.QUANTIFIER):
                raise self.refuse("several_targets", "one object at a time, please; name just one")
            left = " ".join(t.text for t in self.toks[self.i :])
            raise self.refuse("not_understood", f"I did not understand {left!r} here", (left,))
        return CommandParse(
            text=self.text,
            verb=verb,
            target=target,
            relation=relation,
            tokens=tuple((t.text, t.role) for t in self.toks),
            place=place,
        )

    def _place(self, relation: Relation | None) -> tuple[Relation | None, Relation]:
        """(qualifier, place) of a place command: the relation that follows the target phrase
        is the place ("put the cube in the bowl"); with none left, the target's own relation
        is ("put the cube left of the mug": beside the mug)."""
        g = None if self.done else self.grammar()
        if g is not None and g[1] in (W.CONJUNCTION, W.QUANTIFIER):
            raise self.refuse("several_targets", "one object at a time, please; name just one")
        if g is not None and g[1] == W.RELATION:
            n, _, kind = g
            self.take(n, "place")
            place = self._place_reference(str(kind))
        elif self.done and relation is not None:
            relation, place = None, self._as_place(relation)
        else:
            raise self.refuse(
                "no_place", "where should it go? say e.g. 'in the bowl' or 'left of the mug'"
            )
        return relation, place

    def _and_put_it(self) -> bool:
        """'and' [then] <place verb> 'it' at the cursor: the second half of "pick X and put it
        in the bowl" (the pronoun is the object just named). Consumes it when found."""
        words = self._words()
        if not words or words[0] not in ("and", "then"):
            return False
        k = 1 + (len(words) > 1 and words[0] == "and" and words[1] == "then")
        g = self.grammar(k)
        if g is None or g[1] != W.PLACE_VERB or self._words(k + g[0])[:1] != ("it",):
            return False
        self.take(k, "conjunction")
        self.take(g[0], "verb")
        self.take(1, "pronoun")
        return True

    def _as_place(self, rel: Relation) -> Relation:
        if rel.kind not in W.PLACE_RELATIONS:
            nice = rel.kind.replace("_", " ")
            raise self.refuse(
                "place_relation",
                f"I can put things in, on, left of, right of, in front of, behind or next to "
                f"an object, not '{nice}' it",
                (nice,),
            )
        return rel

    def _place_reference(self, kind: str) -> Relation:
        rel = self._relation_object(kind)
        return self._as_place(rel)

    def _fillers(self, particles: bool = False) -> None:
        cats = {W.POLITE, W.SCENE} | ({W.PARTICLE} if particles else set())
        while not self.done:
            g = self.grammar()
            if g is not None and g[1] in cats:
                self.take(g[0], g[1])
            elif self.toks[self.i].text in _SEPARATORS:
                self.take(1, "punctuation")
            else:
                return

    # ---- one object phrase -------------------------------------------------------------

    def object_phrase(self, role: str) -> tuple[ObjectPhrase, Relation | None]:
        st = PhraseBuilder(role)
        g = self.grammar()
        if g is not None and g[1] == W.QUANTIFIER and role == "target":
            raise self.refuse("several_targets", "one object at a time, please; name just one")
        if g is not None and g[1] == W.PRONOUN:
            w = " ".join(self._words()[: g[0]])
            raise self.refuse(
                "no_object", f"{w!r} refers to nothing I was told about; name the object"
            )
        if g is not None and g[1] == W.DETERMINER:
            self.take(g[0], "determiner")
        g = self.grammar()
        if g is not None and g[1] == W.NUMBER:
            st.count = int(g[2])  # "the two mugs"
            self.take(g[0], "number")
        self._premods(st)
        self._head(st)
        relation = self._postmods(st)
        return st.build(self), relation

    def _premods(self, st: PhraseBuilder) -> None:
        while not self.done:
            tok = self.toks[self.i].text
            if tok in _SHADES and self._colour_follows(1):
                self.take(1, "shade")  # "dark blue", "light green"
                continue
            ow = self.object_word()
            g = self.grammar()
            if ow is not None and ow[1].kind == "colour" and (g is None or ow[0] >= g[0]):
                st.set_colour(self, ow[1], self.take(ow[0], "colour"))
                continue
            digits = _ORDINAL_DIGITS.fullmatch(tok)
            if digits:
                st.set_ordinal(self, int(digits.group(1)), self.take(1, "ordinal"))
                continue
            if g is None:
                return
            n, cat, val = g
            if cat == W.ORDINAL:
                st.set_ordinal(self, int(val), self.take(n, "ordinal"))
            elif cat == W.SIZE:
                st.set_size(self, val, self.take(n, "size"))
            elif cat == W.RANK or (
                cat == W.RELATION
                and val in ("closest_to", "near")
                and tuple(self._words()[:n]) in W.RANK_OR_RELATION
            ):
                rank = W.RANK_OF_RELATION_WORDS.get(tuple(self._words()[:n]), val)
                if cat == W.RELATION and n > 1:
                    return  # "next to", "close to": not a premodifier
                st.set_rank(self, rank, self.take(n, "qualifier"))
            else:
                return

    def _colour_follows(self, k: int) -> bool:
        ow = self.object_word(k)
        return ow is not None and ow[1].kind == "colour"

    def _head(self, st: PhraseBuilder) -> None:
        heads: list[tuple[WordMeaning, list[str]]] = []
        while not self.done:
            if self.vocab.noun_modifier(self._words()):
                st.words += self.take(1, "modifier")  # "coffee" in "coffee cup": no object
                continue
            ow = self.object_word()
            g = self.grammar()
            if ow is not None and ow[1].kind == "object" and (g is None or ow[0] >= g[0]):
                heads.append((ow[1], self.take(ow[0], "head")))
                continue
            if ow is not None and ow[1].kind == "colour" and heads:
                break  # "the mug red"? left to the post-modifiers
            break
        if heads:
            st.set_head(self, heads)
            return
        g = self.grammar()
        if g is not None and g[1] == W.GENERIC:
            st.generic = True
            st.plural = g[2] == "plural"
            self.take(g[0], "head")
        if self._at(W.PARTITIVE):
            self.take(1, "partitive")
            inner, rel = self.object_phrase("partitive")
            if rel is not None:
                raise self.refuse("too_complex", "one relation per command, please")
            st.absorb(self, inner)
            return
        if not st.generic and not st.open_head:
            what = "no object word"
            raise self.refuse("no_object", f"{what}: name an object, e.g. 'the red mug'")

    def _at(self, cat: str) -> bool:
        g = self.grammar()
        return g is not None and g[1] == cat

    def _starts_object(self, k: int) -> bool:
        """Does an object phrase start at cursor + k (so a rank word there is a relation)?"""
        if self.i + k >= len(self.toks):
            return False
        if self.object_word(k) is not None:
            return True
        g = self.grammar(k)
        return g is not None and g[1] in (
            W.DETERMINER, W.NUMBER, W.GENERIC, W.SIZE, W.ORDINAL, W.PRONOUN, W.QUANTIFIER,
        )  # fmt: skip

    def _postmods(self, st: PhraseBuilder) -> Relation | None:
        relation = None
        while not self.done:
            g = self.grammar()
            ow = self.object_word()
            if ow is not None and (g is None or ow[0] >= g[0]):
                if ow[1].kind == "colour":
                    st.set_colour(self, ow[1], self.take(ow[0], "colour"))
                    continue
                raise self.refuse("several_targets", "one object at a time, please")
            if self.toks[self.i].text in ("that", "which") or (g and g[1] == W.CLAUSE):
                n = g[0] if g and g[1] == W.CLAUSE else 1
                self.take(n, "clause")
                continue
            if g is None:
                return relation
            n, cat, val = g
            if cat == W.SCENE:
                self.take(n, "scene")
            elif cat == W.SIZE:
                st.set_size(self, val, self.take(n, "size"))
            elif cat == W.RANK:
                st.set_rank(self, val, self.take(n, "qualifier"))
            elif cat == W.FROM_SIDE and st.ordinal is not None:
                st.set_side(self, str(val), self.take(n, "qualifier"))
            elif cat == W.ANCHOR and st.rank is not None and st.rank[0] in ("nearest", "farthest"):
                st.rank = (st.rank[0], str(val))
                self.take(n, "qualifier")
            elif cat == W.TO_FROM and st.rank is not None and st.rank[0] in ("nearest", "farthest"):
                # "the closest mug to the plate": a superlative relation
                if relation is not None or st.role != "target":
                    raise self.refuse("too_complex", "one relation per command, please")
                self.take(n, "relation")
                kind = "closest_to" if st.rank[0] == "nearest" else "farthest_from"
                st.rank = None
                relation = self._relation_object(kind)
            elif cat == W.RELATION:
                words = tuple(self._words()[:n])
                if words in W.RANK_OR_RELATION and not self._starts_object(n):
                    st.set_rank(self, W.RANK_OF_RELATION_WORDS[words], self.take(n, "qualifier"))
                    continue
                if self.placing and (relation is not None or st.role != "target"):
                    return relation  # the place relation follows: command() takes it
                if relation is not None or st.role != "target":
                    raise self.refuse("too_complex", "one relation per command, please")
                self.take(n, "relation")
                relation = self._relation_object(str(val))
            elif cat == W.PARTICLE:
                return relation
            else:
                return relation
        return relation

    def _relation_object(self, kind: str) -> Relation:
        if self.done or not self._starts_object(0):
            raise self.refuse("no_object", f"'{kind.replace('_', ' ')}' what? name the reference")
        ref, _ = self.object_phrase("reference")
        refs = [ref]
        if kind == "between":
            if self._at(W.CONJUNCTION) and self.toks[self.i].text == "and":
                self.take(1, "conjunction")
                ref2, _ = self.object_phrase("reference")
                refs.append(ref2)
            elif ref.plural and ref.count in (None, 2):
                refs.append(ref)  # "between the two cubes": two instances of one phrase
            else:
                raise self.refuse("no_object", "between what and what? name two objects")
        elif ref.plural:
            raise self.refuse("several_targets", "the reference must be one object")
        return Relation(kind=kind, references=tuple(refs))


def understand(text: object, vocab: ObjectWords, max_chars: int = MAX_CHARS) -> CommandParse:
    """Parse a whole command ("could you grab the red mug left of the bowl, please") into a
    ``CommandParse``, or raise ``NotUnderstood`` with its code and the words at fault."""
    if not isinstance(text, str):
        raise NotUnderstood("not_text", f"a command must be text, got {type(text).__name__}")
    if any(unicodedata.category(c) in ("Cc", "Cf", "Co", "Cs") and c not in "\t\n\r" for c in text):
        raise NotUnderstood("gibberish", "the command contains control characters")
    if len(text) > max_chars:
        raise NotUnderstood(
            "too_long", f"the command has {len(text)} characters; at most {max_chars}"
        )
    tokens = tokenize(text)
    if not tokens:
        raise NotUnderstood("empty", "the command is empty; name an object, e.g. 'the red mug'")
    if len(tokens) > MAX_TOKENS:
        raise NotUnderstood(
            "too_long", f"the command has {len(tokens)} words; at most {MAX_TOKENS}"
        )
    pairs = set(zip(tokens, tokens[1:], strict=False))
    neg = [t for t in tokens if t in _NEGATING] or [" ".join(p) for p in pairs & _NEGATING_PAIRS]
    if neg:
        raise NotUnderstood(
            "negation", f"I do not act on negated commands ({neg[0]!r}); say what to pick",
            tuple(neg),
        )  # fmt: skip
    unknown = vocab.unknown_words(tokens, W.GRAMMAR_WORDS | _SHADES | _SEPARATORS | {"'s"})
    if unknown:
        # nothing known and no single plain word ("rm -f *.txt", "asdf qwer"): gibberish
        plain_word = len(tokens) == 1 and tokens[0].isalpha()
        code = "gibberish" if set(tokens) <= set(unknown) and not plain_word else "unknown_words"
        names = ", ".join(repr(u) for u in unknown[:6])
        raise NotUnderstood(code, f"I did not understand {names}", tuple(unknown))
    return _Parser(text, tokens, vocab).command()
