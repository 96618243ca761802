"""The closed word classes of the command grammar (``perception.language.grammar``).

Everything a command may contain is either one of these grammar words (or phrases) or an object
word: a colour or class of the backbone's vocabulary, a word the WordNet lexicon maps onto one,
or, for an open-vocabulary backbone, any alphabetic word in noun position. Anything else is not
understood. Phrases are matched longest first on whole tokens.

Spatial words are robot-convention (``perception.spatial.selection``): left = +y, front = nearer
the robot base, "you" / "the robot" = the robot, "me" = the operator behind the robot.
"""

from __future__ import annotations

# (category, value) for a grammar phrase; the parser dispatches on the category.
POLITE = "polite"  # politeness and fillers that carry nothing
VERB = "verb"
PLACE_VERB = "place_verb"  # "put", "place": a place relation and its reference follow
PARTICLE = "particle"  # "pick the mug up"
NEGATION = "negation"
CONJUNCTION = "conjunction"
QUANTIFIER = "quantifier"  # several targets
DETERMINER = "determiner"
PRONOUN = "pronoun"  # "it": refers to nothing in a single command
GENERIC = "generic"  # value: "one" or "plural"
NUMBER = "number"  # value: a cardinal
ORDINAL = "ordinal"  # value: its rank
SIZE = "size"  # value: (criterion, degree) degree: positive / comparative / superlative
RANK = "rank"  # value: (criterion, anchor or None)
FROM_SIDE = "from_side"  # "from the left": value: the criterion that counts from that side
ANCHOR = "anchor"  # "to you" after "closest": value: robot / operator
RELATION = "relation"  # value: relation kind; an object phrase follows
TO_FROM = "to_from"  # "to" / "from" after a comparative rank word: a superlative relation
CLAUSE = "clause"  # "that is", "which is", "located": a post-modifier follows
PARTITIVE = "partitive"  # "of" in "the left one of the two mugs"
SCENE = "scene"  # "on the table": true of every object

POSITIVE, COMPARATIVE, SUPERLATIVE = "positive", "comparative", "superlative"

_POLITE = (
    "please", "kindly", "could you", "can you", "would you", "will you", "could you please",
    "can you please", "would you please", "will you please", "hey", "hey robot", "robot", "ok",
    "okay", "now", "thanks", "thank you", "for me", "go ahead and", "i want you to",
    "i would like you to", "i need you to", "just", "quickly", "carefully", "gently", "right now",
    "for me please", "thank you very much", "if you can", "if you could", "would you kindly",
)  # fmt: skip
_VERBS = (
    "pick up", "pick", "grab", "grasp", "take", "get", "fetch", "lift", "lift up", "bring",
    "bring me", "hand me", "give me", "find", "locate", "show me", "point at", "point to",
    "select", "get me", "collect", "hold", "retrieve", "pick out", "take hold of", "go get",
    "go and get", "grab me", "fetch me", "i want", "i need", "i would like", "can i have",
    "may i have", "could i have", "give", "hand", "choose", "pick up for me", "take out",
    "get hold of", "lift out", "pass me", "pass", "hand over", "bring over", "grab hold of",
)  # fmt: skip
# pick verbs that may name the operator as the one who receives: "give the mug to me"
RECIPIENT_VERBS = ("give", "hand", "pass", "bring", "fetch", "get")
_PLACE_VERBS = (
    "put", "place", "move", "set", "drop", "put down", "place down", "set down", "stack",
    "transfer", "lay", "leave", "deposit", "relocate", "pick up and put", "pick and place",
    "take and put", "grab and put", "pick up and place", "put away", "stand", "rest",
)  # fmt: skip
# Relations a place can take (the others name no spot: "between", "above", "closest to").
PLACE_RELATIONS = frozenset(
    {"inside", "on_top_of", "left_of", "right_of", "in_front_of", "behind", "near"}
)
_NEGATION = (
    "not", "no", "never", "do not", "dont", "except", "without", "nothing", "neither", "nor",
    "other than", "anything but", "but not", "is not", "isnt", "are not", "rather than",
    "instead of", "apart from", "besides", "none", "avoid",
)  # fmt: skip
_CONJUNCTIONS = ("and", "or", "plus", "then", "also", "as well as", "along with", "and then")
_QUANTIFIERS = ("all", "every", "each", "both", "everything", "all of", "some", "several")
_DETERMINERS = ("the", "a", "an", "this", "that", "any")
_PRONOUNS = ("it", "them", "those", "these", "something", "anything")
_NUMBERS = {"two": 2, "three": 3, "four": 4, "five": 5, "six": 6, "seven": 7, "eight": 8}
_ORDINALS = {
    "first": 1, "second": 2, "third": 3, "fourth": 4, "fifth": 5, "sixth": 6, "seventh": 7,
    "eighth": 8, "ninth": 9, "tenth": 10,
}  # fmt: skip
_SIZES = {
    "smallest": ("small", "small"), "small": ("small", "small"), "smaller": ("small", "small"),
    "little": ("small", "small"), "littlest": ("small", "small"), "tiny": ("small", "small"),
    "tinier": ("small", "small"), "tiniest": ("small", "small"), "big": ("large", "large"),
    "bigger": ("large", "large"), "biggest": ("large", "large"), "large": ("large", "large"),
    "larger": ("large", "large"), "largest": ("large", "large"), "huge": ("large", "large"),
    "tall": ("tall", "tall"), "taller": ("tall", "tall"), "tallest": ("tall", "tall"),
    "short": ("short", "short"), "shorter": ("short", "short"), "shortest": ("short", "short"),
}  # fmt: skip
SIZE_CRITERIA = {"small": "smallest", "large": "largest", "tall": "tallest", "short": "shortest"}
_SIZE_DEGREE = {
    **dict.fromkeys(("small", "little", "tiny", "big", "large", "huge", "tall", "short"), POSITIVE),
    **dict.fromkeys(("smaller", "tinier", "bigger", "larger", "taller", "shorter"), COMPARATIVE),
}
# rank words before the head ("the left cube") or after it ("the cube on the left")
_RANKS: dict[str, tuple[str, str | None]] = {
    **dict.fromkeys(
        ("nearest", "closest", "nearer", "closer", "near", "close", "front", "frontmost",
         "in front", "at the front", "nearest to you", "closest to you", "nearest to the robot",
         "closest to the robot", "nearest you", "closest you", "closer to you", "nearer to you",
         "nearest to yourself", "closest to yourself"), ("nearest", "robot")),
    **dict.fromkeys(
        ("nearest to me", "closest to me", "nearest me", "closest me", "closer to me",
         "nearer to me", "nearest to the operator", "closest to the operator"),
        ("nearest", "operator")),
    **dict.fromkeys(
        ("farthest", "furthest", "farther", "further", "far", "distant", "back", "rear",
         "backmost", "at the back", "in the back", "farthest from you", "furthest from you",
         "farthest away", "furthest away", "far away", "farthest from the robot",
         "furthest from the robot", "farther from you", "further from you", "most distant",
         "farthest away from you", "furthest away from you", "at the rear", "far away from you",
         "far from you", "far from the robot", "far away from the robot"),
        ("farthest", "robot")),
    **dict.fromkeys(
        ("farthest from me", "furthest from me", "farther from me", "further from me",
         "farthest away from me", "furthest away from me", "far away from me", "far from me"),
        ("farthest", "operator")),
    **dict.fromkeys(
        ("leftmost", "left-most", "left", "left-hand", "on the left", "on your left",
         "on my left", "to the left", "at the left", "on the far left", "furthest to the left",
         "farthest to the left", "farthest left", "furthest left", "most to the left",
         "on the left-hand side", "on the left side", "on the left hand side", "far left",
         "on its left", "to your left", "to my left", "on the robot's left",
         "on the left of the table", "on the left side of the table"), ("leftmost", None)),
    **dict.fromkeys(
        ("rightmost", "right-most", "right", "right-hand", "on the right", "on your right",
         "on my right", "to the right", "at the right", "on the far right",
         "furthest to the right", "farthest to the right", "farthest right", "furthest right",
         "most to the right", "on the right-hand side", "on the right side",
         "on the right hand side", "far right", "to your right", "to my right",
         "on the robot's right", "on the right of the table", "on the right side of the table"),
        ("rightmost", None)),
    **dict.fromkeys(
        ("topmost", "top", "upper", "uppermost", "highest", "higher", "on top", "at the top"),
        ("topmost", None)),
    **dict.fromkeys(
        ("bottommost", "bottom", "lower", "lowest", "at the bottom"), ("bottommost", None)),
    **dict.fromkeys(
        ("center", "centre", "central", "middle", "centermost", "centremost", "in the middle",
         "in the center", "in the centre", "at the center", "at the centre",
         "in the middle of the table", "in the center of the table"), ("center", None)),
    **dict.fromkeys(("mid-depth", "middle depth"), ("mid_depth", None)),
}  # fmt: skip
# "the second cube from the left": the criterion that counts from that side
_FROM_SIDE = {
    "from the left": "leftmost", "from left": "leftmost", "from the right": "rightmost",
    "from right": "rightmost", "from the top": "topmost", "from top": "topmost",
    "from the bottom": "bottommost", "from bottom": "bottommost", "from the front": "nearest",
    "from the back": "farthest", "from you": "nearest", "from the robot": "nearest",
    "from me": "nearest",
}  # fmt: skip
_ANCHORS = {
    "to you": "robot", "to the robot": "robot", "to yourself": "robot", "to me": "operator",
    "from you": "robot", "from the robot": "robot", "from me": "operator",
}  # fmt: skip
_RELATIONS: dict[str, str] = {
    **dict.fromkeys(
        ("left of", "to the left of", "on the left of", "on the left side of",
         "to the left side of", "at the left of", "on the left-hand side of",
         "on the left hand side of", "left from", "to left of", "on left of"), "left_of"),
    **dict.fromkeys(
        ("right of", "to the right of", "on the right of", "on the right side of",
         "to the right side of", "at the right of", "on the right-hand side of",
         "on the right hand side of", "right from", "to right of", "on right of"), "right_of"),
    **dict.fromkeys(("in front of", "at the front of"), "in_front_of"),
    **dict.fromkeys(("behind", "in back of", "at the back of", "beyond", "back of"), "behind"),
    **dict.fromkeys(
        ("near", "near to", "next to", "beside", "by", "close to", "nearby", "alongside",
         "adjacent to", "by the side of", "right next to", "right beside", "close by"), "near"),
    **dict.fromkeys(("above", "over"), "above"),
    **dict.fromkeys(("below", "under", "beneath", "underneath"), "below"),
    **dict.fromkeys(
        ("on", "on top of", "atop", "upon", "onto", "resting on", "sitting on", "lying on",
         "standing on"), "on_top_of"),
    **dict.fromkeys(("in", "inside", "inside of", "within", "into"), "inside"),
    **dict.fromkeys(
        ("closest to", "nearest to", "nearest", "closest", "closer to", "nearer to", "nearer",
         "closer"), "closest_to"),
    **dict.fromkeys(
        ("farthest from", "furthest from", "farthest away from", "furthest away from",
         "farther from", "further from", "most distant from", "far from", "away from",
         "far away from"), "farthest_from"),
    **dict.fromkeys(("between", "in between", "in the middle of"), "between"),
}  # fmt: skip
_CLAUSES = (
    "that is", "which is", "who is", "that", "which", "located", "placed", "sitting",
    "standing", "lying", "resting", "positioned", "that sits", "that stands", "that lies",
    "which sits", "which stands", "that are", "that is located", "which is located",
    "that is sitting", "which is sitting", "that is standing", "that is lying", "is",
    "there", "over there", "that is placed", "which is placed",
)  # fmt: skip
_SCENE = ("on the table", "from the table", "off the table", "on the tabletop", "off the tabletop")

GENERIC_SINGULAR = ("one", "thing", "object", "item")
GENERIC_PLURAL = ("ones", "things", "objects", "items")

CONTRACTIONS = {
    "that's": "that is", "it's": "it is", "what's": "what is", "don't": "do not",
    "doesn't": "does not", "isn't": "is not", "aren't": "are not", "i'd": "i would",
    "let's": "let us", "there's": "there is", "you're": "you are", "i'm": "i am",
    "which's": "which is", "won't": "will not", "can't": "can not", "cannot": "can not",
    "shouldn't": "should not", "wouldn't": "would not",
    # typed without the apostrophe (the negations' bare forms are negation words already)
    "thats": "that is", "whats": "what is", "theres": "there is",
}  # fmt: skip


def _table() -> dict[tuple[str, ...], tuple[str, object]]:
    t: dict[tuple[str, ...], tuple[str, object]] = {}

    def add(phrases, cat, value=None) -> None:
        for p in phrases:
            t.setdefault(tuple(p.split()), (cat, p if value is None else value))

    # order matters only for phrases in two classes: the first one added wins
    add(_SCENE, SCENE)
    add(_NEGATION, NEGATION)
    for p, v in _RELATIONS.items():
        t.setdefault(tuple(p.split()), (RELATION, v))
    for p, v in _RANKS.items():
        key = tuple(p.split())
        if key in t and t[key][0] == RELATION:
            continue  # "nearest": a relation when an object follows (the parser decides)
        t[key] = (RANK, v)
    add(_POLITE, POLITE)
    add(_VERBS, VERB)
    add(_PLACE_VERBS, PLACE_VERB)
    add(("up", "out", "over here", "here"), PARTICLE)
    add(_CONJUNCTIONS, CONJUNCTION)
    add(_QUANTIFIERS, QUANTIFIER)
    add(_DETERMINERS, DETERMINER)
    add(_PRONOUNS, PRONOUN)
    add(GENERIC_SINGULAR, GENERIC, "one")
    add(GENERIC_PLURAL, GENERIC, "plural")
    for w, n in _NUMBERS.items():
        t.setdefault((w,), (NUMBER, n))
    for w, n in _ORDINALS.items():
        t.setdefault((w,), (ORDINAL, n))
    for w, (crit, _) in _SIZES.items():
        degree = _SIZE_DEGREE.get(w, SUPERLATIVE)
        t.setdefault((w,), (SIZE, (SIZE_CRITERIA[crit], degree)))
    for p, v in _FROM_SIDE.items():
        t.setdefault(tuple(p.split()), (FROM_SIDE, v))
    for p, v in _ANCHORS.items():
        t.setdefault(tuple(p.split()), (ANCHOR, v))
    add(("to",), TO_FROM, "to")
    add(("from",), TO_FROM, "from")
    add(_CLAUSES, CLAUSE)
    add(("of",), PARTITIVE)
    return t


PHRASES: dict[tuple[str, ...], tuple[str, object]] = _table()
MAX_PHRASE = max(len(k) for k in PHRASES)
# words with a grammar meaning in several phrases: a token is grammar if any phrase starts with it
GRAMMAR_WORDS = frozenset(w for k in PHRASES for w in k)
# phrases that are a rank when no object follows and a relation when one does
RANK_OR_RELATION = frozenset(
    k for k, (cat, _) in PHRASES.items() if cat == RELATION and " ".join(k) in _RANKS
)
RANK_OF_RELATION_WORDS = {k: _RANKS[" ".join(k)] for k in RANK_OR_RELATION}
