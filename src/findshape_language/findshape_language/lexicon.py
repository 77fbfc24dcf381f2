"""Words of operator language, the tags the reader gives them, and word-level hints.

The reader (``reader.py``) tags every word of an instruction with one of ``TAGS``; the tags
are then combined into a task by ``compose.py``. This module holds what is known about words
before any model runs: how text is split into words, and a lexicon of word classes with a
one-edit typo match. The lexicon is an input *hint* to the trained tagger, not a grammar:
the tagger decides from context (and from words the lexicon does not list) what each word
means. No torch here.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Iterable, Sequence

from findshape_sim.constants import COLORS, SHAPES

# What a word can be, for the composer (compose.py):
#   O          says nothing about what to collect (articles, politeness, framing, punctuation)
#   <colour>   one of this world's colours;  BALL / BOX: one of its shapes
#   THING      any shape ("objects", "things", "everything", "anything")
#   ONES       "one(s)": the shape of the phrase before, or any shape
#   OTHER      "else", "the rest", "the others": every kind the other part does not name
#   AND        joins phrases ("and", "or", ",", "&", "/")
#   PLUS       adds a phrase and ends an exclusion ("plus", "as well as", "and also")
#   REL        introduces a colour after its noun ("that are", "which is", "they are", "in")
#   NEG        starts a clause of what not to collect ("ignore", "skip", "don't collect",
#              "not the boxes", "no red")
#   EXC        excludes from the phrase before it ("except", "but not", "other than",
#              "apart from", "that isn't", "neither")
#   NON        negates the colour after it ("non-red balls")
#   POS        starts what to collect ("collect", "pick up", "find", "go to", "but" after "not",
#              "don't forget", "don't leave ... behind")
#   Q          a question ("how many", "where", "is there")
#   UNDO       takes back what came before it: "red balls - no wait, blue balls",
#              "scratch that", "actually, make that", "I meant"
#   UNK_COLOR  a colour this world does not have;  UNK_SHAPE: an object it does not have
#   UNK        any other word that asks for something this world cannot do or has not got
COLOR_TAGS = tuple(c.upper() for c in COLORS)
SHAPE_TAGS = tuple(s.upper() for s in SHAPES)
TAGS = (
    "O", *COLOR_TAGS, *SHAPE_TAGS, "THING", "ONES", "OTHER", "AND", "PLUS", "REL", "NEG", "EXC",
    "NON", "POS", "Q", "UNDO", "UNK_COLOR", "UNK_SHAPE", "UNK",
)  # fmt: skip
TAG_INDEX = {t: i for i, t in enumerate(TAGS)}

# Lexicon classes: the tags plus FILLER (a word known to carry no meaning here).
HINT_CLASSES = (*TAGS[1:], "FILLER")
_HINT_INDEX = {c: i for i, c in enumerate(HINT_CLASSES)}

COLOR_WORDS: dict[str, tuple[str, ...]] = {
    "red": ("red", "reddish", "crimson", "scarlet", "ruby", "cherry", "rouge", "vermilion"),
    "blue": ("blue", "bluish", "blueish", "navy", "azure", "cobalt", "sapphire", "cerulean"),
    "green": ("green", "greenish", "emerald", "jade", "lime", "olive"),
    "yellow": ("yellow", "yellowish", "gold", "golden", "lemon", "amber", "mustard", "canary"),
}
SHAPE_WORDS: dict[str, tuple[str, ...]] = {
    "ball": ("ball", "balls", "sphere", "spheres", "orb", "orbs", "globe", "globes", "marble",
             "marbles"),
    "box": ("box", "boxes", "boxs", "crate", "crates", "cube", "cubes", "carton", "cartons",
            "chest", "chests", "block", "blocks", "package", "packages", "parcel", "parcels",
            "container", "containers"),
}  # fmt: skip
# A shape said as an adjective of an any-shape noun: "round things", "the square ones".
# ("round" alone is not listed: "round up" is a verb, "go round" a motion.)
SHAPE_PHRASES: dict[str, tuple[str, ...]] = {
    "ball": tuple(f"{a} {n}" for a in ("round", "spherical", "ball-shaped", "sphere-shaped")
                  for n in ("things", "thing", "objects", "object", "ones", "one", "items",
                            "shapes", "stuff")),
    "box": tuple(f"{a} {n}" for a in ("square", "cubic", "boxy", "cube-shaped", "box-shaped")
                 for n in ("things", "thing", "objects", "object", "ones", "one", "items",
                           "shapes", "stuff")),
}  # fmt: skip
THING_WORDS = (
    "object", "objects", "thing", "things", "item", "items", "stuff", "shape", "shapes",
    "everything", "anything", "piece", "pieces", "whatever", "whatever's",
    "all things", "evrything", "everythin", "eveything", "everyting", "evrythng",
)  # fmt: skip
ONES_WORDS = ("one", "ones", "1s")
OTHER_WORDS = ("else", "rest", "others", "remainder", "everything else", "anything else",
               "all the rest", "the rest", "all others", "other", "remaining")  # fmt: skip
UNKNOWN_COLORS = (
    "purple", "violet", "orange", "pink", "white", "black", "brown", "grey", "gray", "silver",
    "magenta", "cyan", "teal", "turquoise", "beige", "indigo", "lavender", "maroon", "tan",
    "bronze", "copper", "cream", "ivory", "rainbow", "transparent", "striped",
)  # fmt: skip
UNKNOWN_SHAPES = (
    "triangle", "triangles", "cone", "cones", "pyramid", "pyramids", "cylinder", "cylinders",
    "star", "stars", "circle", "circles", "square", "squares", "disc", "discs", "disk",
    "disks", "ring", "rings", "key", "keys", "door", "doors", "coin", "coins", "bottle",
    "bottles", "cup", "cups", "toy", "toys", "tube", "tubes", "rock", "rocks", "stick",
    "sticks", "bag", "bags", "hexagon", "hexagons", "rectangle", "rectangles", "balloon",
    "balloons", "brick", "bricks", "barrel", "barrels", "can", "cans",
)  # fmt: skip
VERB_PHRASES = (
    "collect", "pick up", "pick", "grab", "get", "fetch", "gather", "find", "locate",
    "search for", "look for", "go to", "go get", "go and get", "go grab", "head to",
    "head for", "move to", "move towards", "move toward", "go towards", "go toward", "bring",
    "retrieve", "take", "obtain", "seek", "hunt for", "hunt down", "round up", "scoop up",
    "nab", "snag", "acquire", "track down", "navigate to", "drive to", "approach",
    "pick out", "clear", "clean up", "sweep up", "capture", "harvest", "secure",
    "bring back", "go for", "head over to", "head towards", "go and find", "grab hold of",
    "want", "need", "like", "going after", "focus on", "concentrate on", "target", "go after",
    "get me", "bring me", "go after", "collected", "picked up", "gathered",
    "grabbed", "fetched", "retrieved", "brought back", "rounded up", "brought in",
    "collecting", "picking up", "gathering", "grabbing", "fetching", "retrieving",
    "gimme", "give me", "pickup",
    "start collecting", "start picking up", "start gathering", "start grabbing",
    "begin collecting", "keep collecting", "get collecting", "go collecting",
)  # fmt: skip
NEG_PHRASES = (
    "not", "no", "ignore", "skip", "avoid", "leave", "exclude", "omit", "don't", "dont",
    "do not", "never", "forget", "forget about", "never mind", "stay away from", "leave out",
    "pass on", "don't bother with", "do not bother with", "instead of", "stay", "stays",
    "hold off on", "hold off", "hold back on", "don't touch", "do not touch", "dont touch",
    "never touch", "hands off", "keep away from", "keep off",
    "stay put", "off limits", "none of", "none", "nothing", "none of the", "no more",
)  # fmt: skip
EXC_PHRASES = (
    "except", "except for", "excepting", "excluding", "but", "but not", "without", "other than",
    "apart from", "aside from", "save for", "minus", "bar", "barring", "besides", "isn't",
    "aren't", "is not", "are not", "not including", "neither", "but no", "other then",
    "not counting", "leaving out", "with the exception of", "exempting",
    "leaving aside", "setting aside", "but none of", "unless", "ignoring", "skipping",
    "without touching", "not touching", "but leaving",
)  # fmt: skip
NON_WORDS = ("non",)
# A negated negative verb asks to collect: "don't forget the blue boxes".
DOUBLE_NEGATIVES = (
    *(f"{n} {v}" for n in ("don't", "dont", "do not", "never")
      for v in ("forget", "forget about", "miss", "skip", "leave", "ignore", "overlook",
                "pass up", "neglect", "leave out")),
    "leave no", "skip nothing", "miss nothing", "make sure to get", "nothing but",
    "no skipping", "can't skip", "cannot skip", "leave nothing", "leave none",
    "no leaving out", "don't you dare skip", "make sure you don't miss",
)  # fmt: skip
# A choice this world's tasks cannot express: by size, position, nearness or agent ("the
# small balls", "the box in the corner", "the ball closest to agent 2"). A task is every
# object of some kinds, so these are refused rather than widened to the whole kind.
SELECTOR_WORDS = (
    "small", "smaller", "smallest", "big", "bigger", "biggest", "large", "larger", "largest",
    "tiny", "huge", "little", "closest", "nearest", "farthest", "furthest", "corner",
    "corners", "middle", "centre", "center", "bottom", "top", "edge", "heaviest", "lightest",
    # part of a kind: "some of the boxes", "a few red balls", "most of them"
    "some of", "a few", "few", "several", "a couple", "couple of", "a handful", "handful",
    "most of", "half", "half of", "part of", "majority",
    # one object, whichever: "pick something up"
    "something",
    # a place on the grid: "the ball at row 5, column 12"
    "row", "rows", "column", "columns", "coordinate", "coordinates",
    "tile", "tiles",
)  # fmt: skip
UNDO_PHRASES = (
    "no wait", "wait no", "scratch that", "strike that", "actually no", "no actually",
    "make that", "i meant", "i mean", "sorry i meant", "correction", "change that to",
    "on second thought", "on second thoughts", "cancel that", "forget that", "my bad",
    "oops", "sorry, make that", "let me rephrase", "change of plan",
    "change of plans", "new plan", "wait, actually", "hang on", "no, sorry", "forget it",
    "forget all that", "scrap that", "never mind all that", "hold on", "hold up",
    "make it", "make those", "make them", "change it to", "switch that to", "wait, no",
    "no, wait",
)  # fmt: skip
UNKNOWN_ACTIONS = (
    "paint", "kick", "push", "throw", "drop", "stack", "open", "close", "destroy", "break",
    "sort", "build", "describe", "list", "show", "dance", "sing", "eat", "cook", "make",
    "rotate", "spin", "jump", "draw", "hide", "burn", "wash", "arrange", "swap", "count",
    "sandwich", "coffee", "window", "table", "chair", "pizza", "music", "lights", "report",
    "put", "put down", "put back", "put away", "set down", "return", "deliver", "repaint",
    "recolour", "recolor",
)  # fmt: skip
AND_PHRASES = ("and", "or", ",", ";", "&", "/", "then", "and then", "nor", "n", "'n'")
PLUS_PHRASES = (
    "plus", "+", "as well as", "along with", "together with", "also", "and also", ", also",
    "as well", "in addition to", "and additionally", "additionally", "on top of that",
)  # fmt: skip
REL_PHRASES = (
    "that are", "which are", "that is", "which is", "they are", "they're", "theyre",
    "those are", "it is", "it's", "in", "colored", "coloured", "painted", "of color",
    "of colour", "with the color", "with the colour", "that look", "that happen to be",
    "with", "with a", "whose colour is", "whose color is", "that's", "thats",
    "that happens to be", "that happen to be", "which happen to be", "which happens to be",
    "dat r", "dat are", "dat is", "dats", "that r", "which r", "they r", "dey r", "dey are",
    "r",
)  # fmt: skip
QUESTION_PHRASES = (
    "how many", "how", "what", "where", "which", "is there", "are there", "do you see",
    "can you see", "why", "who", "when", "whats", "what's",
)  # fmt: skip
FILLER_WORDS = (
    "the", "a", "an", "every", "each", "any", "some", "of", "please", "pls", "plz", "kindly",
    "team", "fleet", "agents", "agent", "robots", "robot", "bots", "bot", "guys", "everyone",
    "folks",
    "now", "quickly", "asap", "thanks", "thank", "you", "i", "we", "me", "us", "for",
    "could", "would", "can", "will", "should", "must", "to", "up", "ahead", "go", "ok",
    "okay", "alright", "right", "hey", "hi", "only", "just", "too", "single", "those",
    "these", "that", "this", "there", "here", "around", "on", "field", "map", "grid", "world",
    "area", "board", "your", "our", "my", "mind", "is", "are", "be", "it", "them", "their",
    "its", "with", "at", "all", "every", "shade", "colour", "color", "coloured", "colored",
    "light", "dark", "bright", "pale", "deep", "sky", "royal", "forest", "baby", "so",
    "let's", "lets", "like", "want", "need", "start",
    "begin", "mission", "task", "job", "next", "first", "then", "finally", "really", "very",
    "remaining", "nearby", "visible", "loose", "scattered", "available",
    "spare", "lone", "individual", "leftover", "same", "both", "either", "u", "ya", "alone",
    "back", "base", "in any order", "in whatever order", "any order", "this time", "behind",
    "grass", "sea", "ocean", "yes", "yeah", "yep", "um", "uh", "umm", "uhh", "er", "erm",
    "hmm", "well", "yo", "aight", "y'all", "yall", "you all", "you guys", "everybody",
    "squad", "gang", "people", "da", "teh", "tha", "dem", "dese", "dose", "ur",
    "plz", "thx", "pls", "k", "kk", "priority", "top priority", "the priority", "focus",
    "main", "important", "alike", "that's all", "thats all", "that is all",
    "that's it", "thats it", "only those", "just those", "only these", "just these",
    "instead", "nothing more", "whatever their colour", "whatever their color", "targets",
    "kinds", "kind", "sorts", "following", "items below", "goal", "goals",
    "blood", "fire", "sunny", "sunshine", "neon", "electric", "hunter", "kelly", "midnight",
    "someone", "somebody", "anyone", "anybody", "possible", "able", "chance", "sorry",
    "again", "guess", "today", "ish", "roger", "over", "out",
    "acknowledge", "acknowledged",
    "copy", "standby", "unit", "units", "tower", "control", "command", "dispatch", "wilco",
    "affirmative", "whole", "tonight", "floor", "ground", "lot", "engine",
    "evry", "evey", "eveyr", "ever1", "every1", "al", "alll", "idk", "tbh", "lol",
    # said of what to collect, changing nothing: "balls or boxes, doesn't matter",
    # "irrespective of hue", "both shapes"
    "doesn't matter", "does not matter", "doesnt matter", "no matter", "don't care",
    "no matter which", "doesn't matter which", "does not matter which", "doesnt matter which",
    "dont care", "regardless", "regardless of", "irrespective", "irrespective of", "hue",
    "hues", "tint", "both shapes", "either shape", "any shape", "both kinds", "both types",
    # context around a request: "before the end of the shift", "chop chop"
    "before", "after", "end", "shift", "customer", "client", "boss", "chop chop",
    "pronto", "on the double", "hurry", "hurry up", "execute", "proceed",
    "no exceptions", "no exception", "without exception", "status is green", "status green",
    "green light", "code red", "code green", "code blue", "code yellow",
    "!", ".", "?", ":", "-", "'", '"', "(", ")", "…",
)  # fmt: skip

_TYPO_CLASSES = (*COLOR_TAGS, *SHAPE_TAGS, "THING", "OTHER", "NEG", "EXC", "POS", "UNK_COLOR",
                 "UNK_SHAPE", "FILLER")  # fmt: skip


def _entries() -> dict[tuple[str, ...], str]:
    """Every lexicon phrase (as a word tuple) -> its hint class; later classes win."""
    table: dict[tuple[str, ...], str] = {}

    def add(phrases: Iterable[str], cls: str) -> None:
        for p in phrases:
            table[tuple(_WORD.findall(p.lower()))] = cls

    add(FILLER_WORDS, "FILLER")
    add(QUESTION_PHRASES, "Q")
    add(REL_PHRASES, "REL")
    add(AND_PHRASES, "AND")
    add(PLUS_PHRASES, "PLUS")
    add(VERB_PHRASES, "POS")
    add(NEG_PHRASES, "NEG")
    add(EXC_PHRASES, "EXC")
    add(NON_WORDS, "NON")
    add(DOUBLE_NEGATIVES, "POS")
    add(UNKNOWN_ACTIONS, "UNK")
    add(SELECTOR_WORDS, "UNK")
    add(UNDO_PHRASES, "UNDO")
    add(ONES_WORDS, "ONES")
    add(OTHER_WORDS, "OTHER")
    add(THING_WORDS, "THING")
    add(UNKNOWN_COLORS, "UNK_COLOR")
    add(UNKNOWN_SHAPES, "UNK_SHAPE")
    for color, ws in COLOR_WORDS.items():
        add(ws, color.upper())
    for shape, ws in SHAPE_WORDS.items():
        add(ws, shape.upper())
    for shape, ws in SHAPE_PHRASES.items():
        add(ws, shape.upper())
    return table


_WORD = re.compile(r"[^\W_]+(?:'[^\W_]+)?|[^\w\s]", re.UNICODE)
_DASHES = re.compile(r"[\u2010-\u2015\u2212]")  # en/em dashes, minus: "-"
# A line break between words separates as a comma does: "collect:\nall balls\nyellow boxes"
# (lists typed one item per line, with no mark or with a bullet: "- anything blue").
_LINE_BREAK = re.compile(r"(?<=[^\W_)])[ \t]*(?:\r?\n\s*)+(?=[^\W_]|[-*\u2022]\s)")
_ELLIPSIS = re.compile(r"\.{2,}|\u2026+")  # "..." (NFKC's form of "…"): one word "…"


def words(text: str) -> list[str]:
    """Lower-case words and punctuation marks, in order: "Red-balls, please!" ->
    ["red", "-", "balls", ",", "please", "!"]; a dash of any length is "-", an ellipsis
    ("...", "…") one word "…" (a pause, not a sentence end)."""
    text = text.lower().replace("\u2019", "'").replace("\u2018", "'")
    text = _LINE_BREAK.sub(" , ", text)
    text = _ELLIPSIS.sub(" \u2026 ", _DASHES.sub("-", text))
    return _unstopped(_split_compounds(_WORD.findall(text)))


def _split_compounds(ws: list[str]) -> list[str]:
    """A colour run into its noun is two words: "redballs" -> "red", "balls" (the
    lexicon's own entries are never split)."""
    if not any(len(w) >= 6 and w.isalpha() for w in ws):
        return ws
    table, colours, nouns = lexicon(), _compound_colours(), _compound_nouns()
    out: list[str] = []
    for w in ws:
        if len(w) >= 6 and w.isalpha() and (w,) not in table:
            for i in range(3, len(w) - 2):
                if w[:i] in colours and (w[i:] in nouns or _shape_typo(w[i:])):
                    out += [w[:i], w[i:]]
                    break
            else:
                out += _run_on(w) if len(w) >= _RUN_ON else [w]
        else:
            out.append(w)
    return out


def _shape_typo(w: str) -> bool:
    """A shape word typed one letter off, run into its colour: the "bals" of "bluebals"."""
    return len(w) >= 4 and typo_class(w) in SHAPE_TAGS


_RUN_ON = 12  # shorter unlisted words are left whole: "another" is not "an other"


def _run_on(w: str) -> list[str]:
    """A request typed without spaces, into the fewest listed words ("pickupallthegreenballs"
    -> "pick", "up", "all", "the", "green", "balls"), or [w]: only when every piece is a
    listed word of two letters or more (or "a"), there are three or more, and one of them
    names a colour, a shape or "any shape"."""
    table = lexicon()
    best: list[list[str] | None] = [[]] + [None] * len(w)
    for end in range(1, len(w) + 1):
        for start in range(max(0, end - 14), end):
            piece, head = w[start:end], best[start]
            if head is None or (len(piece) < 2 and piece != "a") or (piece,) not in table:
                continue
            if best[end] is None or len(head) + 1 < len(best[end]):
                best[end] = [*head, piece]
    pieces = best[-1]
    named = ("THING", *COLOR_TAGS, *SHAPE_TAGS)
    if pieces is None or len(pieces) < 3 or not any(table[(p,)] in named for p in pieces):
        return [w]
    return pieces


@functools.cache
def _compound_colours() -> frozenset[str]:
    return frozenset((*(c for cs in COLOR_WORDS.values() for c in cs), *UNKNOWN_COLORS))


@functools.cache
def _compound_nouns() -> frozenset[str]:
    ws = (*(s for ss in SHAPE_WORDS.values() for s in ss), *UNKNOWN_SHAPES, *THING_WORDS,
          *ONES_WORDS)  # fmt: skip
    return frozenset(w for w in ws if " " not in w)


def _unstopped(ws: list[str]) -> list[str]:
    """Emphasis by full stops is one sentence: "PLEASE. PICK. UP. THE. RED. BOXES." -> one
    stop at the end. Only a run of four or more one-word sentences with a verb or a filler
    among them: "Red box. Green ball." and "Balls. Boxes." stay lists."""
    if "." not in ws:
        return ws
    table = lexicon()
    out: list[str] = []
    i = 0
    while i < len(ws):
        j = i
        while j + 1 < len(ws) and ws[j].isalnum() and ws[j + 1] == ".":
            j += 2
        run = ws[i:j:2]
        if len(run) >= 4 and any(table.get((w,)) in ("POS", "FILLER") for w in run):
            out += [*run, "."]
            i = j
        else:
            out.append(ws[i])
            i += 1
    return out


@functools.cache
def lexicon() -> dict[tuple[str, ...], str]:
    return _entries()


@functools.cache
def _longest_phrase() -> int:
    return max(len(p) for p in lexicon())


@functools.cache
def _typo_targets() -> dict[str, str]:
    """Single words of the classes a typo match may suggest, longest first."""
    out = {p[0]: c for p, c in lexicon().items() if len(p) == 1 and c in _TYPO_CLASSES}
    return {w: out[w] for w in sorted(out, key=len, reverse=True) if len(w) >= 3}


def one_edit_apart(a: str, b: str) -> bool:
    """True when a and b differ by one insertion, deletion, substitution or swap of
    neighbours (Damerau distance 1)."""
    if a == b or abs(len(a) - len(b)) > 1:
        return False
    if len(a) == len(b):
        diff = [i for i in range(len(a)) if a[i] != b[i]]
        if len(diff) == 1:
            return True
        return (
            len(diff) == 2
            and diff[1] == diff[0] + 1
            and a[diff[0]] == b[diff[1]]
            and (a[diff[1]] == b[diff[0]])
        )
    short, long_ = (a, b) if len(a) < len(b) else (b, a)
    i = 0
    while i < len(short) and short[i] == long_[i]:
        i += 1
    return short[i:] == long_[i + 1 :]


@functools.lru_cache(maxsize=65536)
def typo_class(word: str) -> str | None:
    """The class of the lexicon word ``word`` is one edit away from, for words of 3 letters
    or more that the lexicon does not list ("blu" -> BLUE, "bxoes" -> BOX), or, for a word
    with no vowels after its first letter, whose consonants it is ("grn" -> GREEN); None if
    none or if two classes are equally near."""
    if len(word) < 2 or not word.isalpha() or (word,) in lexicon():
        return None
    if len(word) == 2:  # "rd", "bx": texting without vowels, by consonants only
        if set(word) & set("aeiouy"):
            return None
        found = {c for w, c in _typo_targets().items() if skeleton(w) == word}
        found = found if found <= {*COLOR_TAGS, *SHAPE_TAGS} else set()
        return found.pop() if len(found) == 1 else None
    found = {c for w, c in _typo_targets().items() if one_edit_apart(word, w)}
    if len(found) > 1:  # "bals": a doubled letter typed once ("balls") beats "bags"
        found = {c for w, c in _typo_targets().items() if doubled_letter_apart(word, w)}
    if not found and not set(word[1:]) & set("aeiou"):  # "grn", "yllw": vowels left out
        found = {c for w, c in _typo_targets().items() if skeleton(w) == skeleton(word)}
    return found.pop() if len(found) == 1 else None


def skeleton(word: str) -> str:
    """The word's first letter and its other consonants, doubled letters once: "green" ->
    "grn", "yellow" -> "ylw", "boxes" -> "bxs"."""
    out = word[:1]
    for ch in word[1:]:
        if ch not in "aeiou" and ch != out[-1]:
            out += ch
    return out


def edit_distance(a: str, b: str) -> int:
    """Insertions, deletions and substitutions from a to b (Levenshtein)."""
    prev = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        cur = [i]
        for j, cb in enumerate(b, 1):
            cur.append(min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (ca != cb)))
        prev = cur
    return prev[-1]


@functools.cache
def colour_words() -> tuple[str, ...]:
    """Every single-word colour the lexicon lists, in this world or not."""
    return tuple(
        p[0] for p, c in lexicon().items() if len(p) == 1 and c in (*COLOR_TAGS, "UNK_COLOR")
    )


def doubled_letter_apart(a: str, b: str) -> bool:
    """True when one of a and b is the other with a doubled letter typed once ("bals",
    "balls"; "gren", "green") or a letter typed twice."""
    short, long_ = (a, b) if len(a) < len(b) else (b, a)
    if len(long_) != len(short) + 1:
        return False
    return any(
        long_[i] == long_[i + 1] and long_[:i] + long_[i + 1 :] == short
        for i in range(len(long_) - 1)
    )


def hints(ws: Sequence[str]) -> list[tuple[str | None, str | None]]:
    """Per word: (the lexicon class of the longest listed phrase covering it, the class a
    one-edit typo match suggests)."""
    return list(_hints(tuple(ws)))


def phrase_lengths(ws: Sequence[str]) -> list[int]:
    """Per word: how many words the listed phrase covering it has (the longest match, as
    ``hints`` takes it), 0 for a word no phrase covers."""
    return [n for _, n in _spans(tuple(ws))]


@functools.lru_cache(maxsize=4096)  # the reader asks twice per sentence (features, refusal)
def _hints(ws: tuple[str, ...]) -> tuple[tuple[str | None, str | None], ...]:
    return tuple(
        (e, None if e is not None else typo_class(w))
        for (e, _), w in zip(_spans(ws), ws, strict=True)
    )


@functools.lru_cache(maxsize=4096)
def _spans(ws: tuple[str, ...]) -> tuple[tuple[str | None, int], ...]:
    """Per word: (the class of the longest listed phrase covering it, that phrase's length),
    phrases matched left to right; (None, 0) where none covers it."""
    table = lexicon()
    longest = _longest_phrase()
    out: list[tuple[str | None, int]] = [(None, 0)] * len(ws)
    i = 0
    while i < len(ws):
        for n in range(min(longest, len(ws) - i), 0, -1):
            cls = table.get(tuple(ws[i : i + n]))
            if cls is not None:
                out[i : i + n] = [(cls, n)] * n
                i += n
                break
        else:
            i += 1
    return tuple(out)


HINT_FEATURES = 2 * len(HINT_CLASSES) + 3


def hint_features(ws: Sequence[str]) -> list[list[float]]:
    """Per word: one-hot exact class, one-hot typo class, is-punctuation, is-number,
    unknown-to-the-lexicon."""
    out = []
    for w, (exact, typo) in zip(ws, hints(ws), strict=True):
        row = [0.0] * HINT_FEATURES
        if exact is not None:
            row[_HINT_INDEX[exact]] = 1.0
        if typo is not None:
            row[len(HINT_CLASSES) + _HINT_INDEX[typo]] = 1.0
        row[-3] = float(not w[0].isalnum())
        row[-2] = float(w.isdigit())
        row[-1] = float(exact is None and typo is None)
        out.append(row)
    return out
