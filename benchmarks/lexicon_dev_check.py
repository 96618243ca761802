"""The lexicon on words it can be checked on without the validation split: leave one out.

For every training synonym of a colour or class (``scarlet``, ``crate``, ``coffee mug``, ...),
remove it from the trained vocabulary and ask the lexicon (``perception.language.Lexicon`` on
the system WordNet) what it reads it as. Right = the concept it names in
``scenes/objects.yaml``; unchanged = no confident match (the word goes to the backbone as it
is); wrong = another concept. The held-out words of the validation split are not used here
(``benchmarks/held_out_words_check.py`` prints those).

    .venv/bin/python benchmarks/lexicon_dev_check.py
"""

from __future__ import annotations

from perception.language import Lexicon, WordNet
from perception.language.vocabulary import load_vocabulary


def main() -> None:
    trained = load_vocabulary().trained_words()
    wordnet = WordNet()
    counts = {"right": 0, "unchanged": 0, "wrong": 0}
    for kind, concepts in trained.items():
        for concept, words in concepts.items():
            for word in words[1:]:  # the synonyms; the name itself stays known
                left = {
                    k: {c: [w for w in ws if w != word] for c, ws in cs.items()}
                    for k, cs in trained.items()
                }
                r = Lexicon(left, wordnet).rewrite(word)
                got = {s.concept for s in r.substitutions}
                known = set(r.phrase.split()) <= {t for w in left[kind][concept] for t in w.split()}
                if got == {concept} or (not got and known):
                    verdict = "right"
                elif not got:
                    verdict = "unchanged"
                else:
                    verdict = "wrong"
                counts[verdict] += 1
                via = ", ".join(f"{s.word} via {s.via!r} ({s.cost})" for s in r.substitutions)
                print(f"{kind:6s} {concept:7s} {word!r:15s} -> {r.phrase!r:16s} {verdict:9s} {via}")
    total = sum(counts.values())
    print(
        f"\n{total} trained synonyms, each left out: "
        + ", ".join(f"{v} {k}" for k, v in counts.items())
    )


if __name__ == "__main__":
    main()
