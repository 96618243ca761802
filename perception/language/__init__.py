"""Language without a language model: the command grammar (``grammar``, closed word classes in
``words``, object words in ``objects``, the typed parse in ``parse``), the object vocabulary
(``vocabulary``), WordNet lookups (``wordnet``) and the lexicon that maps unseen words onto a
closed-vocabulary backbone's trained words (``lexicon``). Imports nothing above perception."""

from __future__ import annotations

import logging

from perception.language.lexicon import Lexicon, LexiconConfig, Rewrite, Substitution
from perception.language.wordnet import WordNet, WordNetError

LEXICON_MODES = ("auto", "wordnet", "none")
_log = logging.getLogger(__name__)

__all__ = [
    "LEXICON_MODES",
    "Lexicon",
    "LexiconConfig",
    "Rewrite",
    "Substitution",
    "WordNet",
    "WordNetError",
    "build_lexicon",
    "describe",
]


def build_lexicon(
    vocabulary: dict | None, mode: str = "auto", wordnet_root: str | None = None
) -> Lexicon | None:
    """The lexicon for a backbone trained on ``vocabulary`` (``SemanticBackbone.vocabulary``).

    mode: 'wordnet' needs the WordNet database (WordNetError with the install hint otherwise);
    'auto' uses it where installed and logs a warning where not; 'none' never rewrites. An
    open-vocabulary backbone (vocabulary None) gets no lexicon in any mode.
    """
    if mode not in LEXICON_MODES:
        raise ValueError(f"lexicon mode {mode!r}; allowed: {', '.join(LEXICON_MODES)}")
    if mode == "none" or not vocabulary:
        return None
    try:
        wordnet = WordNet(wordnet_root)
    except WordNetError as e:
        if mode == "wordnet":
            raise
        _log.warning("%s; unseen words go to the backbone unchanged", e)
        return None
    return Lexicon(vocabulary, wordnet)


def describe(substitutions) -> list[str]:
    """One line per substitution (``Substitution`` or its dict), for the CLIs to print: the
    operator sees how an unseen word was read before anything moves."""
    out = []
    for s in substitutions:
        d = s._asdict() if hasattr(s, "_asdict") else dict(s)
        via = str(d["via"]).removeprefix("wordnet:")
        concepts = " or ".join(repr(c) for c in (d["concept"], *d.get("also", ())))
        out.append(f"read {d['word']!r} as {concepts} (WordNet: via {via!r})")
    return out
