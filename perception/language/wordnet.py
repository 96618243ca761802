"""A small reader of the WordNet 3.0 database files (the wndb(5) format), nouns and adjectives.

The files come from the system package (Debian ``wordnet-base``: ``/usr/share/wordnet``) or any
folder given as ``root`` / ``$WNSEARCHDIR``; nothing is downloaded. Index files are sorted by
lemma, so a lookup is a binary search over the file (a few seeks), and a synset is read at its
byte offset in the data file: nothing is loaded up front.

Only what the lexicon needs: a lemma's synsets in WordNet's sense order, each synset's lemmas and
pointers (hypernym, hyponym, similar-to, ...), and the noun/adjective exception lists for
inflected forms ("dishes" -> "dish", "better" -> "good").
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import BinaryIO, NamedTuple

DEFAULT_ROOTS = ("/usr/share/wordnet", "/usr/local/share/wordnet", "/usr/share/wordnet-3.0/dict")
POS_FILES = {"n": "noun", "a": "adj"}  # satellite adjectives ('s') live in the adj files
HYPERNYM = frozenset({"@", "@i"})
HYPONYM = frozenset({"~", "~i"})
SIMILAR = "&"


class WordNetError(RuntimeError):
    """The WordNet database is missing or unreadable; the message says where it looked."""


class Pointer(NamedTuple):
    """A relation from a synset: symbol (wndb(5): '@' hypernym, '~' hyponym, '&' similar to, ...)
    and the target synset (offset, pos)."""

    symbol: str
    offset: int
    pos: str


@dataclass(frozen=True)
class Synset:
    """offset: byte offset in the data file (its id within ``pos``); pos: 'n' or 'a' (satellites
    read as 'a'); lexfile: the lexicographer file (wndb(5) ``lex_filenum``: 0 adj.all, 6
    noun.artifact, 7 noun.attribute, ...); lemmas: lower-case, spaces for underscores;
    pointers; gloss."""

    offset: int
    pos: str
    lexfile: int
    lemmas: tuple[str, ...]
    pointers: tuple[Pointer, ...]
    gloss: str

    @property
    def key(self) -> tuple[int, str]:
        return (self.offset, self.pos)


def find_wordnet_root(root: str | Path | None = None) -> Path:
    """The folder holding index.noun etc.: ``root``, else $WNSEARCHDIR, else a system default."""
    candidates = [Path(root)] if root is not None else []
    if root is None and os.environ.get("WNSEARCHDIR"):
        candidates.append(Path(os.environ["WNSEARCHDIR"]))
    if root is None:
        candidates += [Path(p) for p in DEFAULT_ROOTS]
    for c in candidates:
        if all(
            (c / f"{kind}.{name}").is_file()
            for kind in ("index", "data")
            for name in ("noun", "adj")
        ):
            return c
    tried = ", ".join(str(c) for c in candidates)
    raise WordNetError(
        f"no WordNet 3.0 database (index.noun, data.noun, index.adj, data.adj) in: {tried}; "
        "install it with `apt-get install wordnet-base` or set WNSEARCHDIR"
    )


def _norm_pos(pos: str) -> str:
    return "a" if pos in ("a", "s") else pos


class WordNet:
    """Read-only access to one WordNet database folder. Thread-unsafe file handles are opened
    per call, so instances can be shared read-only between Localizers."""

    def __init__(self, root: str | Path | None = None) -> None:
        self.root = find_wordnet_root(root)
        self._exceptions = {p: self._read_exceptions(n) for p, n in POS_FILES.items()}

    def _read_exceptions(self, name: str) -> dict[str, tuple[str, ...]]:
        path = self.root / f"{name}.exc"
        if not path.is_file():
            return {}
        out: dict[str, tuple[str, ...]] = {}
        for line in path.read_text(encoding="latin-1").splitlines():
            parts = line.split()
            if len(parts) >= 2:
                out[parts[0]] = tuple(parts[1:])
        return out

    # ---- lemmas ------------------------------------------------------------------------

    def synsets(self, lemma: str, pos: str) -> tuple[tuple[int, str], ...]:
        """Synset keys of ``lemma`` (spaces or underscores) as ``pos`` ('n' / 'a'), in WordNet's
        sense order (most frequent first); () where it is not a lemma."""
        return _synsets(self.root, _key(lemma), _norm_pos(pos))

    def base_forms(self, word: str, pos: str) -> tuple[str, ...]:
        """``word`` and its possible base forms ("cups" -> cup, "boxes" -> box), those that are
        lemmas of ``pos`` only, the word itself first."""
        pos = _norm_pos(pos)
        w = _key(word)
        forms = [w, *self._exceptions[pos].get(w, ())]
        rules = (
            (
                ("s", ""),
                ("ses", "s"),
                ("xes", "x"),
                ("zes", "z"),
                ("ches", "ch"),
                ("shes", "sh"),
                ("ies", "y"),
            )
            if pos == "n"
            else (("er", ""), ("est", ""), ("er", "e"), ("est", "e"))
        )
        forms += [
            w[: -len(suf)] + rep for suf, rep in rules if w.endswith(suf) and len(w) > len(suf) + 1
        ]
        return tuple(f.replace("_", " ") for f in dict.fromkeys(forms) if self.synsets(f, pos))

    # ---- synsets -----------------------------------------------------------------------

    def synset(self, key: tuple[int, str]) -> Synset:
        offset, pos = key
        return _synset(self.root, offset, _norm_pos(pos))


def _key(lemma: str) -> str:
    return "_".join(lemma.strip().lower().split())


@lru_cache(maxsize=65536)
def _synsets(root: Path, key: str, pos: str) -> tuple[tuple[int, str], ...]:
    if not key or " " in key:
        return ()
    with open(root / f"index.{POS_FILES[pos]}", "rb") as f:
        line = _bisect_line(f, key.encode("latin-1", errors="replace"))
    if line is None:
        return ()
    # lemma pos synset_cnt p_cnt [ptr_symbol...] sense_cnt tagsense_cnt offset...
    parts = line.split()
    n_synsets, n_ptrs = int(parts[2]), int(parts[3])
    offsets = parts[4 + n_ptrs + 2 :]
    if len(offsets) != n_synsets:
        raise WordNetError(f"malformed index line for {key!r} in {root}")
    return tuple((int(o), pos) for o in offsets)


def _bisect_line(f: BinaryIO, key: bytes) -> str | None:
    """Binary search of a sorted wndb index file for the line whose first field is ``key``."""
    f.seek(0, os.SEEK_END)
    lo, hi = 0, f.tell()
    while lo < hi:
        mid = (lo + hi) // 2
        if mid:  # to the first line starting at or after mid
            f.seek(mid - 1)
            f.readline()
        else:
            f.seek(0)
        start = f.tell()
        line = f.readline()
        if not line:
            hi = mid
            continue
        if line.startswith(b"  "):  # the licence header sorts before every lemma
            lo = start + len(line)
            continue
        word = line.split(b" ", 1)[0]
        if word == key:
            return line.decode("latin-1")
        if word < key:
            lo = start + len(line)
        else:
            hi = mid
    return None


@lru_cache(maxsize=65536)
def _synset(root: Path, offset: int, pos: str) -> Synset:
    with open(root / f"data.{POS_FILES[pos]}", "rb") as f:
        f.seek(offset)
        line = f.readline().decode("latin-1")
    head, _, gloss = line.partition(" | ")
    parts = head.split()
    if not parts or int(parts[0]) != offset:
        raise WordNetError(f"no synset at offset {offset} in data.{POS_FILES[pos]} ({root})")
    n_words = int(parts[3], 16)
    words = parts[4 : 4 + 2 * n_words : 2]
    lemmas = tuple(w.split("(")[0].replace("_", " ").lower() for w in words)
    i = 4 + 2 * n_words
    n_ptrs = int(parts[i])
    ptrs = []
    for j in range(n_ptrs):
        sym, off, p = parts[i + 1 + 4 * j : i + 4 + 4 * j]
        if _norm_pos(p) in POS_FILES:
            ptrs.append(Pointer(sym, int(off), _norm_pos(p)))
    return Synset(offset, pos, int(parts[1]), lemmas, tuple(ptrs), gloss.strip())
