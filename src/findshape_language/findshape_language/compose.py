"""Word tags -> a task (a set of the 8 colour-shape kinds) or a refusal with its reason.

The trained tagger (``reader.py``) says what each word is (``lexicon.TAGS``); this module
says what the tagged sentence asks for. It is small set algebra, deterministic and shared
by the reader and the corpus generator's self-check:

- ``POS`` ("collect") opens a clause of what to collect, ``NEG`` ("ignore", "not", "don't
  collect") one of what not to; a verb straight after a negation ("don't pick up") stays
  negated. A sentence end ("." or "!") ends a clause: "Not the boxes. Just the yellow balls."
- ``EXC`` ("except", "but not", "other than", "that isn't") right after a phrase excludes
  from that phrase, not from the whole sentence: "all balls except green and all boxes
  except blue", "all the balls but the green ones, plus every blue box". After a relative
  ("every box that isn't red", "any green thing that isn't a ball") it excludes from the
  phrase just before it; otherwise from the phrases since the last comma ("the boxes, and
  every ball besides the green ones": the balls only; "all balls and boxes except the
  green ones": both). An exclusion ends at a verb, a negation, a sentence end, ``PLUS``
  ("plus", "as well as", "and also"), or an "and" whose next phrase has an exclusion of its
  own.
- ``NON`` negates the colour after it: "the non-red balls".
- Within each clause, a colour binds to the next shape word ("red and blue balls": both
  colours to balls), or, after ``REL`` ("boxes that are red", "the boxes, they are red") or
  at the end of a part ("anything red"), to the shape word before it; "balls which are red
  or blue" keeps both colours on the balls. A trailing colour after a phrase that already has
  one is an ellipsis ("red balls and blue" = blue balls too), as is "ones" ("the red boxes
  and the blue ones"); after a phrase without one, "ones" narrows it ("the boxes, the green
  ones").
- A shape with no colour is every colour; a colour with no shape is every shape. A shape
  after ``REL`` names what an "any shape" phrase is: "everything that is a box", "the blue
  ones that are boxes".
- Only negative clauses: everything except them ("not the red ones", "no red, no green").
- ``OTHER`` ("everything else", "the rest") is every kind the clauses of the other polarity
  do not name: "leave the yellow balls, take everything else"; "collect the red balls and
  ignore the rest".
No torch here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

from findshape_sim.constants import COLORS, SHAPES
from findshape_sim.reading import KINDS

from .lexicon import SELECTOR_WORDS

_COLOR_OF = {c.upper(): c for c in COLORS}
_SHAPE_OF = {s.upper(): s for s in SHAPES}
_SENTENCE_ENDS = (".", "!")
_GROUP_BREAKS = (",", ";")
_NOUN_TAGS = (*_SHAPE_OF, "THING", "ONES")
_OBJECT_TAGS = (*_COLOR_OF, *_NOUN_TAGS)
WORLD_COLORS = ", ".join(COLORS[:-1]) + " and " + COLORS[-1]
_ORDINALS = ("first", "second", "third", "fourth", "fifth", "last", "next", "one", "two",
             "three", "four", "five", "six", "seven", "eight", "nine", "ten", "twelve",
             "twenty", "dozen", "couple", "few", "several", "half", "pair", "left",
             "right")  # fmt: skip
_SELECTING = frozenset((*SELECTOR_WORDS, *_ORDINALS))
# Words that leave a choice open ("either the red balls or the blue boxes, not sure which")
_UNDECIDED = frozenset(
    (
        "decide",
        "decided",
        "sure",
        "choose",
        "choice",
        "whichever",
        "maybe",
        "perhaps",
        "possibly",
        "call",
        "prefer",
        "dunno",
        "mind",
        "either",
        "up",
        "fine",
    )
)
_POSSESSIVES = ("your", "my", "our", "his", "her", "their", "ur", "yer")

NOTHING_LEFT = "that leaves nothing to collect"


@dataclass(frozen=True)
class Composition:
    """What a tagged sentence asks for: ``kinds`` (colour, shape) pairs, or a ``refusal``."""

    kinds: frozenset[tuple[str, str]] = frozenset()
    refusal: str = ""

    @property
    def refused(self) -> bool:
        return bool(self.refusal)


@dataclass
class _Phrase:
    colors: list[str]
    shape: str | None  # "ball", "box" or None for any shape
    anaphor: bool = False  # from "ones": its shape may still be named ("ones that are boxes")


def _bind(tags: Sequence[str]) -> list[_Phrase]:
    """Colour/shape/AND/REL/ONES tags of one part -> phrases."""
    phrases: list[_Phrase] = []
    pending: list[str] = []
    rel = fresh = False  # fresh: a REL that no colour has followed yet
    joined = False  # an AND came between the last phrase and the pending colours
    prev = ""
    negated = False  # a NON before the next colour
    head: tuple[int, str | None] | None = None  # (phrase, its shape) a relative is on
    either: set[int] = set()  # the ORs, and the joiners right after one ("or else")
    for i, t in enumerate(tags):
        if t == "OR" or (t == "AND" and i - 1 in either):
            either.add(i)
    plus = {i for i, t in enumerate(tags) if t == "PLUS"}  # "also", "as well as"
    tags = ["AND" if t in ("OR", "PLUS") else t for t in tags]
    for i, tag in enumerate(tags):
        prev_tag = prev
        repeated, prev = tag == prev and not pending, tag
        if repeated and (tag in _SHAPE_OF or tag == "THING"):
            continue  # "all things", "boxes crates": one noun
        if tag == "AND" and i + 1 < len(tags) and tags[i + 1] == "AND":
            prev = prev_tag
            continue  # ", and": one joiner
        if tag == "REL":
            if i - 1 in either and head is not None and head[0] == len(phrases) - 1:
                phrases.append(_Phrase([], head[1]))  # "anything that's a box or is red"
            head = (len(phrases) - 1, phrases[-1].shape) if phrases else None
        if _colours_of_bare_thing(tags, i, phrases, pending):
            phrases[-1].colors, phrases[-1].shape = pending, _SHAPE_OF.get(tag)
            pending = []  # "all the red stuff" read "all the"/THING
            continue
        if tag == "NON":
            negated = True
            continue
        if tag in _COLOR_OF:
            named = [_COLOR_OF[tag]]
            if negated:  # "non-red": every other colour
                named, negated = [c for c in COLORS if c != _COLOR_OF[tag]], False
            last = phrases[-1] if phrases else None
            if rel and last is not None:
                last.colors.extend(named)
                fresh = False
            else:
                pending.extend(named)
        elif (
            tag in _SHAPE_OF
            and rel
            and phrases
            and (phrases[-1].shape is None or phrases[-1].anaphor)
        ):
            phrases[-1].shape = _SHAPE_OF[tag]  # "everything that is a box"
            phrases[-1].anaphor = False
            fresh = False
            phrases[-1].colors.extend(pending)
            pending = []
        elif (
            tag in _SHAPE_OF
            and prev_tag == "THING"
            and not pending
            and phrases[-1].shape is None
            and not phrases[-1].colors
        ):
            phrases[-1].shape = _SHAPE_OF[tag]  # "all the boxes" read "all the"/THING
        elif tag in ("THING", "ONES") and _shape_before_colours(tags, i, phrases, pending):
            phrases[-1].colors.extend(pending)  # "round red things" read "round"/BALL
            pending, rel, joined = [], False, False
        elif tag in _SHAPE_OF or tag == "THING":
            phrases.append(_Phrase(pending, _SHAPE_OF.get(tag)))
            pending, rel, joined = [], False, False
        elif tag == "ONES":
            last = phrases[-1] if phrases else None
            named = _names_shape_after(tags, i)  # "the green ones that are balls"
            if rel and not pending and prev_tag in _COLOR_OF and named is None:
                pass  # "the balls (red ones only)": the phrase just coloured
            elif named is None and last is not None and not last.colors and pending:
                last.colors.extend(pending)  # "the boxes, the green ones"
            else:  # "the red boxes and the blue ones"; "the red ones"
                shape = named or (last.shape if last is not None else None)
                phrases.append(_Phrase(pending, shape, True))
            pending, rel, joined = [], False, False
        elif tag == "REL":
            rel = fresh = True
        elif tag == "AND":
            last = phrases[-1] if phrases else None
            if i in plus and pending and last is not None and last.shape and not last.colors:
                last.colors.extend(pending)  # "the balls, both blue and green, and also
                pending = []  # every red box": the colours said between were the balls'
            if (
                pending
                and not joined
                and last is not None
                and last.shape is None
                and (not last.colors)
            ):
                last.colors.extend(pending)  # "everything red, and ..."
                pending = []
            if pending and i + 1 < len(tags) and tags[i + 1] in (*_SHAPE_OF, "THING"):
                phrases.append(_Phrase(pending, None))  # "neither red nor a ball"
                pending, rel, joined = [], False, False
                continue
            joined = joined or not pending
            # "balls which are either red or blue": a colour list goes on the relative
            rel = rel and (fresh or _colour_list_follows(tags, i))
    if pending:
        last = phrases[-1] if phrases else None
        if last is not None and not last.colors and not joined:
            last.colors.extend(pending)  # "anything red", "every box, red"
        else:  # "red balls and blue" (ellipsis), or a colour alone ("collect red")
            phrases.append(_Phrase(pending, last.shape if last is not None else None))
    return phrases


def _colours_of_bare_thing(
    tags: Sequence[str], i: int, phrases: Sequence[_Phrase], pending: Sequence[str]
) -> bool:
    """The noun at ``i`` follows colours that follow an any-shape noun with nothing of its
    own ("all the red stuff" read "all the"/THING): the colours and the noun are its."""
    if not pending or (tags[i] not in _SHAPE_OF and tags[i] != "THING") or not phrases:
        return False
    last = phrases[-1]
    if last.colors or last.shape is not None or last.anaphor:
        return False
    k = i - 1
    while k >= 0 and (tags[k] in _COLOR_OF or tags[k] == "NON"):
        k -= 1
    return k >= 0 and tags[k] == "THING"


def _shape_before_colours(
    tags: Sequence[str], i: int, phrases: Sequence[_Phrase], pending: Sequence[str]
) -> bool:
    """The any-shape noun at ``i`` follows colours that follow a shape word with nothing
    between ("round red things" read "round"/BALL, "square green ones"): the shape is an
    adjective of the noun, and the colours are the phrase's."""
    if not pending or not phrases or phrases[-1].colors or phrases[-1].shape is None:
        return False
    k = _colour_run_start(tags, i)
    return k > 0 and k < i and tags[k - 1] in _SHAPE_OF


def _colour_list_follows(tags: Sequence[str], i: int) -> bool:
    """After the AND at ``i``: colours follow that no shape word takes ("red or blue")."""
    j = i + 1
    if j >= len(tags) or tags[j] not in _COLOR_OF:
        return False
    while j < len(tags) and tags[j] in _COLOR_OF:
        j += 1
        if j + 1 < len(tags) and tags[j] == "AND" and tags[j + 1] in _COLOR_OF:
            j += 1  # "red or blue or green"
    return j >= len(tags) or tags[j] not in _NOUN_TAGS


def _names_shape_after(tags: Sequence[str], i: int) -> str | None:
    """The shape a "ones" at ``i`` is said to be by a REL right after it, or None."""
    j = i + 1
    if j >= len(tags) or tags[j] != "REL":
        return None
    while j < len(tags) and tags[j] in ("REL", "O"):
        j += 1
    return _SHAPE_OF.get(tags[j]) if j < len(tags) else None


def _kinds(phrases: Sequence[_Phrase]) -> set[tuple[str, str]]:
    out: set[tuple[str, str]] = set()
    for p in phrases:
        for c in p.colors or COLORS:
            for s in (p.shape,) if p.shape else SHAPES:
                out.add((c, s))
    return out


def _quoted(words: Sequence[str], tags: Sequence[str], wanted: str) -> str:
    found = list(dict.fromkeys(w for w, t in zip(words, tags, strict=True) if t == wanted))
    return ", ".join(f"'{w}'" for w in found)


def compose(words: Sequence[str], tags: Sequence[str]) -> Composition:
    """The task the tagged words ask for, or why they are refused.

    A restriction after what it restricts keeps what both name: "collect the boxes, but
    only the yellow and green ones", "every colour except red, but only boxes", "all
    colours but green, balls only". Where the two name nothing in common ("the red balls,
    the blue ones only") the words are read as a list, as without the rule."""
    if _choice_left_open(words):
        return Composition(refusal=_OPEN_CHOICE)
    cut = _restriction_at(words, tags)
    if cut is not None:
        before, after = (
            _compose(words[: cut[0]], tags[: cut[0]]),
            _compose(words[cut[1] :], tags[cut[1] :]),
        )
        if not before.refused and not after.refused and before.kinds & after.kinds:
            return Composition(kinds=before.kinds & after.kinds)
    return _compose(words, tags)


_OPEN_CHOICE = (
    "I can't tell which you want (the choice is left to the fleet): say exactly what to "
    "collect, e.g. 'collect the red balls and the blue boxes'"
)
_CHOOSERS = ("whichever", "whatever", "any", "either")
_CHOOSING = ("like", "want", "prefer", "choose", "pick", "fancy")
_NOT_A_SET = ("order", "way", "route", "speed", "pace", "time")  # "in any order you like"


_YOUR_CALL = (("up", "to", "you"), ("your", "call"), ("your", "choice"), ("you", "decide"),
              ("you", "choose"), ("dealer's", "choice"))  # fmt: skip


def _choice_left_open(words: Sequence[str]) -> bool:
    """The words leave the fleet to choose what to collect ("grab some balls, whichever
    colour you like"; "whatever you want"; "the red balls or the green balls, up to you"):
    no task names that. Not a choice of order or way ("in any order you like")."""
    ws = [w.lower() for w in words]
    if "or" in ws and not any(w in _NOT_A_SET for w in ws):
        for i in range(len(ws)):
            if any(tuple(ws[i : i + len(p)]) == p for p in _YOUR_CALL):
                return True
    for i, w in enumerate(ws):
        if w not in _CHOOSERS:
            continue
        for j in range(i + 1, min(i + 4, len(ws) - 1)):
            if ws[j] in _NOT_A_SET:
                break
            if ws[j] == "you" and ws[j + 1] in _CHOOSING:
                return True
    return False


def _restriction_at(words: Sequence[str], tags: Sequence[str]) -> tuple[int, int] | None:
    """(end of what is restricted, start of the restriction) for "... but only X", "...
    and only X" and a final "..., balls only"; else None."""
    for i in range(1, len(words) - 1):
        # not after a bare comma: "..., and the boxes, only the green ones" narrows the
        # boxes alone, which the clauses already do
        if words[i] in ("but", "and") and words[i + 1] == "only" and tags[i + 1] == "O":
            return i, i + 1
    end = len(words)
    while end and not words[end - 1][0].isalnum():
        end -= 1
    if end >= 3 and words[end - 1] == "only" and tags[end - 1] == "O":
        comma = max((i for i in range(end - 1) if words[i] == ","), default=-1)
        named = [t for t in tags[comma + 1 : end - 1] if t != "O"]
        # a bare shape only: "..., deep green only" may end a colour list, "..., balls only"
        # restricts ("everything that isn't blue, balls only")
        if comma > 0 and named and all(t in _SHAPE_OF for t in named):
            return comma, comma + 1
    return _both_shapes_restated(words, tags)


def _both_shapes_restated(words: Sequence[str], tags: Sequence[str]) -> tuple[int, int] | None:
    """A last part that names both shapes bare ("anything green, balls or crates";
    "everything that's red, balls or boxes, doesn't matter") after a part that names no
    shape says what "anything" covers: (its comma, its start). As a list it would add
    every object, which no one asks for beside a colour."""
    parts = [i for i, w in enumerate(words) if w == "," and tags[i] in ("AND", "O")]
    for k in reversed(parts):
        after = [t for t in tags[k + 1 :] if t != "O"]
        if not after:
            continue  # ", doesn't matter": the named part is further back
        shapes = {t for t in after if t in _SHAPE_OF}
        joined = all(t in _SHAPE_OF or t == "AND" for t in after)
        before = tags[:k]
        if (
            joined
            and len(shapes) == len(_SHAPE_OF)
            and any(t in _COLOR_OF for t in before)
            and not any(t in _SHAPE_OF for t in before)
        ):
            return k, k + 1
        return None
    return None


def _compose(words: Sequence[str], tags: Sequence[str]) -> Composition:
    stray = _stray_undo(words, tags)
    if stray:  # "on top of that": a "that" alone takes nothing back
        return Composition(refusal=f"I'm not sure what '{stray}' means here; please rephrase")
    undone = ""  # the one shape of what a self-correction takes back
    if "UNDO" in tags:  # "red balls - no wait, the blue ones": the last word counts
        k = len(tags) - list(reversed(tags)).index("UNDO")
        taken_off = _taken_off(words, tags, k)
        if taken_off is not None:
            return taken_off
        undone = _undone_shape(tags, k)
        words, tags = words[k:], tags[k:]
        if not any(t in _OBJECT_TAGS or t == "OTHER" for t in tags):
            return Composition(
                refusal="this is not a request to collect objects: what it asked for is "
                "taken back; say what to collect, e.g. 'collect the red boxes'"
            )
    words, tags = _negated_shapes(words, tags)
    words, tags = _shared_colours(words, tags)
    if "UNK_COLOR" in tags:
        return Composition(
            refusal=f"I don't know the colour {_quoted(words, tags, 'UNK_COLOR')}"
            f": this world's objects are {WORLD_COLORS}"
        )
    if "UNK_SHAPE" in tags:
        return Composition(
            refusal=f"I don't know {_quoted(words, tags, 'UNK_SHAPE')}: this "
            "world has balls and boxes"
        )
    if "Q" in tags:
        return Composition(
            refusal="this is a question, not a request to collect objects; "
            "say what to collect, e.g. 'collect the red boxes'"
        )
    objects = [
        t for t in tags if t in _COLOR_OF or t in _SHAPE_OF or t in ("THING", "ONES", "OTHER")
    ]
    if not objects:
        return Composition(
            refusal="this is not a request to collect objects; say what to "
            "collect, e.g. 'collect the red boxes'"
        )
    if set(objects) == {"ONES"}:  # "collect the ones I mentioned earlier": ones of what?
        return Composition(
            refusal="I don't know which ones you mean: say their colour or shape, e.g. "
            "'collect the red ones' or 'collect the balls'"
        )
    owned = [f"'{words[i - 1]} {w}'" for i, (w, t) in enumerate(zip(words, tags, strict=True))
             if t == "THING" and i and words[i - 1] in _POSSESSIVES]  # fmt: skip
    if owned:  # "do your thing": no object of this world
        return Composition(
            refusal=f"I don't know what {', '.join(owned)} means here: I can only collect "
            "balls and boxes by colour"
        )
    if "UNK" in tags:
        unknown = [w for w, t in zip(words, tags, strict=True) if t == "UNK"]
        if any(w in _UNDECIDED for w in unknown):
            return Composition(
                refusal=f"I can't tell which you want ({_quoted(words, tags, 'UNK')}): say "
                "exactly what to collect, e.g. 'collect the red balls and the blue boxes'"
            )
        if any(w in _SELECTING or w.isdigit() for w in unknown):
            return Composition(
                refusal=f"I can't choose objects by {_quoted(words, tags, 'UNK')}: a task "
                "is every ball or box of the colours named, whatever its size, place, "
                "number or agent"
            )
        return Composition(
            refusal=f"I don't understand {_quoted(words, tags, 'UNK')} here: "
            "I can only collect balls and boxes by colour"
        )
    parts = _clauses(words, tags, undone)
    named: dict[bool, set[tuple[str, str]]] = {True: set(), False: set()}
    other: dict[bool, set[tuple[str, str]]] = {True: set(), False: set()}
    for part in parts:
        for seg in part.segments:  # "the rest - everything except the blue balls"
            taken = seg.excluded()[0]
            other[part.positive] |= _other_scope([t for _, t in seg.pairs]) - taken
        named[part.positive] |= part.kinds()
    wanted, unwanted = named[True] | other[True], set(named[False])
    unwanted |= other[False] - named[True]
    if not wanted and unwanted:
        wanted = set(KINDS)
    kinds = wanted - unwanted
    if not kinds:
        return Composition(refusal=NOTHING_LEFT)
    return Composition(kinds=frozenset(kinds))


def _taken_off(words: Sequence[str], tags: Sequence[str], k: int) -> Composition | None:
    """A correction that only takes something off what came before ("the yellow balls and
    the green ones too - no, forget the green ones"): what came before, less what the
    negation names. None when the correction asks for something of its own."""
    rest = [t for t in tags[k:] if t != "O"]
    if not rest or rest[0] != "NEG" or "OTHER" in rest:
        return None
    if any(t == "POS" and rest[i - 1] not in ("NEG", "POS") for i, t in enumerate(rest) if i):
        return None  # "no, not the red balls, the blue ones": a request of its own
    start = k
    while start > 0 and tags[start - 1] == "UNDO":
        start -= 1
    before, after = _compose(words[:start], tags[:start]), _compose(words[k:], tags[k:])
    if before.refused or after.refused:
        return None
    kinds = before.kinds & after.kinds  # ``after`` is everything but what it negates
    return Composition(kinds=kinds) if kinds else Composition(refusal=NOTHING_LEFT)


_POINTING = ("that", "this", "it", "those", "these", "one", "ones")


def _stray_undo(words: Sequence[str], tags: Sequence[str]) -> str:
    """The first word of a run of UNDO tags that has nothing but pointing words and marks in
    it ("leave that one too", "on top of that" with "that"/UNDO), or ""."""
    i = 0
    while i < len(tags):
        if tags[i] != "UNDO":
            i += 1
            continue
        j = i
        while j < len(tags) and tags[j] == "UNDO":
            j += 1
        run = [w for w in words[i:j] if w[0].isalnum()]
        if all(w in _POINTING for w in run):
            return run[0] if run else words[i]
        i = j
    return ""


def _undone_shape(tags: Sequence[str], k: int) -> str:
    """The shape tag of what the self-correction ending at ``k`` takes back, when it names
    one shape and no any-shape noun ("round up every yellow crate, scratch that, the green
    ones": BOX); else ""."""
    start = k
    while start > 0 and tags[start - 1] == "UNDO":
        start -= 1  # the last correction's words: "scratch that ,"
    before = tags[:start]
    if "UNDO" in before:  # what an earlier correction put in place
        before = before[len(before) - list(reversed(before)).index("UNDO") :]
    shapes = {t for t in before if t in _SHAPE_OF}
    return shapes.pop() if len(shapes) == 1 and "THING" not in before else ""


def _negated_shapes(words: Sequence[str], tags: Sequence[str]) -> tuple[list[str], list[str]]:
    """ "non-box objects", "the non-ball things": NON before a shape names the other shape
    (this world has two); an any-shape noun right after it is the same noun."""
    ws, ts = list(words), list(tags)
    others = {t: [o for o in _SHAPE_OF if o != t] for t in _SHAPE_OF}
    for i, t in enumerate(ts):
        j = _next_said(ts, i)
        if t != "NON" or j is None or ts[j] not in _SHAPE_OF or len(others[ts[j]]) != 1:
            continue
        ts[i], ts[j] = "O", others[ts[j]][0]
        k = _next_said(ts, j)
        if k is not None and ts[k] in ("THING", "ONES"):
            ts[k] = "O"
    return ws, ts


def _next_said(tags: Sequence[str], i: int) -> int | None:
    """Index of the first tag after ``i`` that is not O, or None."""
    return next((j for j in range(i + 1, len(tags)) if tags[j] != "O"), None)


Pair = tuple[str, str]  # (word, tag)
SHARING_JOINERS = ("and", "or", "&", "n")  # "yellow balls and boxes": both yellow


def _shared_colours(words: Sequence[str], tags: Sequence[str]) -> tuple[list[str], list[str]]:
    """Copies of the colours inserted before a bare shape that shares them: right after
    "and" ("or", "&") after a coloured shape ("yellow balls and boxes"), or after a comma or
    dash after a coloured any-shape noun ("all the blue stuff, both balls and boxes") or a
    coloured "ones" with no shape before it ("the green ones, balls and boxes alike"; the
    shapes after it say what the ones are, so the "ones" itself no longer counts). Not when
    the shape has colours of its own after it ("... and boxes that are red")."""
    ws: list[str] = []
    ts: list[str] = []
    for i, (w, t) in enumerate(zip(words, tags, strict=True)):
        if t in _SHAPE_OF and not _coloured_after(tags, i):
            # the last three words before it, past "both" and a hyphen ("yellow-balls")
            seen = [k for k in range(len(ts)) if not _passed_over(ws, ts, k)]
            if len(seen) >= 3:
                c, noun, joiner = seen[-3:]
                after_shape = ws[joiner] in SHARING_JOINERS and ts[noun] in _SHAPE_OF
                after_thing, after_ones = _set_off(ws, ts, noun, joiner)
                said = [k for k in seen if ts[k] != "O"]
                if (
                    not (after_shape or after_thing or after_ones)
                    and len(said) >= 3
                    and said[-1] == seen[-1]
                ):
                    # words that ask nothing between the noun and the comma: "all the red
                    # ones before then, balls and boxes alike"
                    c, noun, joiner = said[-3:]
                    after_thing, after_ones = _set_off(ws, ts, noun, joiner)
                if (
                    ts[c] in _COLOR_OF
                    and (ts[joiner] == "AND" or (after_ones and ws[joiner] == "?"))
                    and ((after_shape and ts[noun] != t) or after_thing or after_ones)
                ):
                    run = range(_shared_run_start(ws, ts, c), c + 1)
                    ws += [ws[k] for k in run]
                    ts += [ts[k] for k in run]
                    if after_ones:
                        ts[noun] = "O"
        ws.append(w)
        ts.append(t)
    return ws, ts


def _set_off(ws: Sequence[str], ts: Sequence[str], noun: int, joiner: int) -> tuple[bool, bool]:
    """Whether shapes after ``joiner`` (a comma, dash or parenthesis) are set off after a
    coloured any-shape noun, or after a coloured "ones" with no shape before it."""
    mark = ws[joiner] in (",", "-", "(")
    # "the blue ones? Balls and boxes both": the answer to the question it leaves
    ones = (mark or ws[joiner] == "?") and ts[noun] == "ONES"
    ones = ones and not any(x in _SHAPE_OF for x in ts[:noun])
    return mark and ts[noun] == "THING", ones


_DETERMINERS = ("the", "a", "an", "all", "every", "each", "any", "some", "those", "these", "both")


def _shared_run_start(ws: Sequence[str], ts: Sequence[str], c: int) -> int:
    """Where the colour list ending at ``c`` starts, past the words that shade a colour
    ("sea blue or forest yellow"); past a comma only between two colours ("red, blue")."""
    k = start = c
    while k > 0:
        t, w = ts[k - 1], ws[k - 1]
        shade = t == "O" and w.isalpha() and w not in _DETERMINERS
        joins = (
            t == "AND"
            and k > 1
            and (
                ((w.isalpha() or w in ("&", "/")) and ts[k - 2] in (*_COLOR_OF, "O"))
                or (ts[k - 2] in _COLOR_OF and ts[k] in (*_COLOR_OF, "NON"))
            )
        )
        if t in _COLOR_OF or t == "NON":
            start = k - 1
        elif not (shade or joins):
            break
        k -= 1
    return start


def _passed_over(ws: Sequence[str], ts: Sequence[str], k: int) -> bool:
    """A hyphen ("yellow-balls"), a pause, "both" after a comma, dash or parenthesis
    ("..., both balls"), "the" after "ones" and a comma ("the yellow ones, the balls"), or
    the first word of a two-word shape ("round things")."""
    if ts[k] in _SHAPE_OF and k + 1 < len(ts) and ts[k + 1] == ts[k]:
        return True
    if ts[k] != "O":
        return False
    if ws[k] == "the":  # "the yellow ones, the balls"; not "the yellow stuff, the boxes"
        return k > 1 and ws[k - 1] in (",", "-", "?") and ts[k - 2] == "ONES"
    return ws[k] in ("-", "\u2026") or (ws[k] == "both" and k > 0 and ws[k - 1] in (",", "-", "("))


def _coloured_after(tags: Sequence[str], i: int) -> bool:
    """Colours of its own follow the noun at ``i``: a relative ("boxes that are red")."""
    rest = [t for t in tags[i + 1 :] if t != "O"]
    return bool(rest) and (rest[0] == "REL" or rest[0] in _COLOR_OF)


@dataclass
class _Segment:
    """Phrases of a clause, and what an exclusion after them takes away."""

    pairs: list[Pair] = field(default_factory=list)
    exclusion: list[Pair] | None = None
    relative: bool = False  # the exclusion follows a relative: it takes from the last phrase
    negated: int | None = None  # where a negated relative in the exclusion starts

    def kinds(self) -> tuple[set[tuple[str, str]], set[tuple[str, str]]]:
        """(what the segment names, what its exclusion takes from the rest of the clause)."""
        tags = _tags(self.pairs)
        if self.exclusion is None:
            return _phrase_kinds(tags), set()
        rest, scope = self._split(tags)
        taken, added = self.excluded()
        if scope & taken:
            return rest | (scope - taken) | added, set()
        # an exclusion takes something: from the whole segment, else from the whole clause
        # ("all the balls plus the green boxes, but no red balls")
        whole = rest | scope
        return ((whole - taken) | added, set()) if whole & taken else (whole, taken)

    def _split(self, tags: list[str]) -> tuple[set[tuple[str, str]], set[tuple[str, str]]]:
        """(what the phrases before the exclusion's scope name, what its scope names)."""
        if self.relative:  # from the last noun and its colours on
            k = _last_phrase_start(self.pairs)
            return _phrase_kinds(tags[:k]), _phrase_kinds(tags[k:])
        b = _last_group_break(self.pairs)
        return _phrase_kinds(tags[: max(b, 0)]), _phrase_kinds(tags[b + 1 :])

    def excluded(self) -> tuple[set[tuple[str, str]], set[tuple[str, str]]]:
        """(what the exclusion takes, what it adds): the phrases after a comma in it that
        name nothing of what it takes from are added, not excluded: "all the balls except
        the red one, and the blue boxes"."""
        tags = _tags(self.exclusion or ())
        rest, scope = self._split(_tags(self.pairs))
        basis = scope or rest
        k = self.negated

        def taken(part: list[str]) -> set[tuple[str, str]]:
            if k is None:
                return _phrase_kinds(part)
            # "all the balls except any that aren't red": what the exclusion names (else
            # what it excludes from: "any", "the ones") but not what its relative says
            return (_phrase_kinds(part[:k]) or basis) - _phrase_kinds(part[k:])

        for b, (word, _) in enumerate(self.exclusion or ()):
            first = next((t for t in tags[b:] if t != "AND"), "")
            if (
                word not in _GROUP_BREAKS
                or (k is not None and (b <= k or not any(t in _NOUN_TAGS for t in tags[b:])))
                or not (_phrase_ends_at(tags, b) or first in _SHAPE_OF or first == "THING")
            ):
                continue  # not after a phrase: "except the red, blue ones"
            head, tail = taken(tags[:b]), _phrase_kinds(tags[b:])
            if head & basis and tail and not tail & basis:
                return head, tail
        return taken(tags), set()


def _tags(pairs: Sequence[Pair]) -> list[str]:
    """The tags of ``pairs`` for _bind: an "or" is OR (a relative after it is a second
    predicate: "anything that's a box or is red"); PLUS joins as AND does, and closes a
    colour run said after a bare noun."""
    return ["OR" if t == "AND" and w == "or" else t for w, t in pairs]


def _phrase_kinds(tags: list[str]) -> set[tuple[str, str]]:
    tags = _without_other(tags)
    return _kinds(_bind(tags)) if any(t not in ("AND", "PLUS") for t in tags) else set()


@dataclass
class _Clause:
    positive: bool
    segments: list[_Segment] = field(default_factory=lambda: [_Segment()])

    def empty(self) -> bool:
        return all(not s.pairs and s.exclusion is None for s in self.segments)

    def kinds(self) -> set[tuple[str, str]]:
        out: set[tuple[str, str]] = set()
        unplaced: set[tuple[str, str]] = set()
        for seg in self.segments:
            named, taken = seg.kinds()
            out |= named
            unplaced |= taken
        return out - unplaced


def _clauses(words: Sequence[str], tags: Sequence[str], undone: str = "") -> list[_Clause]:
    """Split the tagged words into clauses of what (not) to collect, with exclusions;
    ``undone``: the shape of what a self-correction before them took back."""
    parts = [_Clause(True)]
    pairs = list(zip(words, tags, strict=True))
    prev = "O"
    wanted_shape = ""  # the last shape named in a clause of what to collect
    corrected_shape = ""  # the one coloured shape named in a clause of what not to collect
    corrected: set[str] = set()  # the shapes named in the clauses of what not to collect
    plain = False  # one of them without a colour ("not the balls, the blue ones": unclear)
    fresh = True  # a shape to collect came since: the next one not to collect starts anew
    for i, (word, tag) in enumerate(pairs):
        part = parts[-1]
        seg = part.segments[-1]
        if tag == "NEG" and part.positive and _postposed(pairs, i, seg):
            parts.append(_Clause(False, [_Segment(_split_last_phrases(seg))]))
            prev = tag
            continue
        if tag == "ONES" and part.positive and _antecedent_elsewhere(pairs, i, seg):
            tag = wanted_shape or corrected_shape or undone or tag  # "collect the balls;
            # don't leave out the yellow ones": balls, named in another part of what to
            # collect; "not the red balls, the blue ones": balls, a coloured shape
            # corrected; "red balls - no wait, the blue ones": balls, taken back
        if tag in _SHAPE_OF and part.positive:
            wanted_shape = tag
            fresh = True
        elif tag in _SHAPE_OF and tag != prev:  # not twice for "square things"
            if fresh:
                corrected, plain, fresh = set(), False, False
            corrected.add(tag)
            plain = plain or prev not in _COLOR_OF
            # "not the red balls or the blue balls, the green ones": balls; two shapes, or
            # one without a colour: no shape for "ones"
            corrected_shape = next(iter(corrected)) if len(corrected) == 1 and not plain else ""
        ends = word in _SENTENCE_ENDS or (word in (";", ",") and _other_phrase_follows(tags, i))
        if ends and (not part.positive or seg.exclusion is not None):
            if not part.empty():  # "Not the boxes. Just the yellow balls."
                parts.append(_Clause(True))
            prev = "O"
            continue
        if tag == "NEG":
            if part.positive or not part.empty():
                parts.append(_Clause(False))
        elif tag == "EXC":
            if seg.exclusion is not None and prev == "REL" and seg.negated is None:
                k = len(seg.exclusion)  # "... except the ones that aren't green": the
                while k > 0 and seg.exclusion[k - 1][1] == "REL":  # relative is negated
                    k -= 1
                seg.negated = k
            elif prev == "EXC" or seg.exclusion is not None:
                pass  # "but not", "except for"
            elif not part.positive and prev == "AND":
                parts.append(_Clause(False))  # "not the yellow ones, not the green ones"
            elif any(t in _OBJECT_TAGS for _, t in seg.pairs):
                while seg.pairs and seg.pairs[-1][1] == "REL":
                    seg.pairs.pop()  # "every box that isn't red"
                    seg.relative = True
                seg.exclusion = []
            elif part.positive or not part.empty():
                parts.append(_Clause(False))  # nothing before it to exclude from
        elif tag == "POS" and prev != "NEG" and not _participle(tags, i):
            if not part.positive:
                parts.append(_Clause(True))
            elif seg.pairs:  # a verb ends the phrases before it: "red and grab blue balls"
                part.segments.append(_Segment())
        elif seg.exclusion is not None and (
            tag == "PLUS" or (tag == "AND" and _excluding_phrase_follows(pairs, i))
        ):
            part.segments.append(_Segment())  # the exclusion ends here
        elif tag not in ("O", "NEG", "POS", "EXC"):
            target = seg.exclusion if seg.exclusion is not None else seg.pairs
            target.append((word, tag))
        if tag == "POS" and prev == "NEG":
            continue  # "don't pick up": every word of a negated verb stays negated
        if tag != "O":
            prev = tag
    return parts


def _participle(tags: Sequence[str], i: int) -> bool:
    """The verb at ``i`` comes right after its noun and ends the phrase ("I need boxes
    loaded - the blue ones and the green ones"): it says what to do with them and starts
    no new part, so what follows still narrows the noun."""
    k = i
    while k > 0 and tags[k - 1] == "POS":
        k -= 1
    if k == 0 or tags[k - 1] not in _NOUN_TAGS:
        return False
    j = i + 1
    while j < len(tags) and tags[j] in ("POS", "O"):
        j += 1
    return j < len(tags) and tags[j] == "AND"


def _other_phrase_follows(tags: Sequence[str], i: int) -> bool:
    """The words after ``i`` (to the next break) name "the rest": "avoid the yellow boxes;
    everything else is fair game" ends the negation at the ';', where "don't take the red
    balls or anything else" goes on."""
    for t in tags[i + 1 :]:
        if t == "OTHER":
            return True
        if t not in ("O", "THING", "POS"):
            return False
    return False


def _postposed(pairs: Sequence[Pair], i: int, seg: _Segment) -> bool:
    """The NEG at ``i`` comes after what it negates ("everything else can stay", "the boxes
    are not needed"): the segment names something and no object follows the NEG (and the
    verb it negates) before a verb, another negation or the end of a sentence."""
    if seg.exclusion is not None or not any(
        t in _OBJECT_TAGS or t == "OTHER" for _, t in seg.pairs
    ):
        return False
    j = i + 1
    while j < len(pairs) and (pairs[j][1] in ("POS", "NEG") or pairs[j][0] == "\u2026"):
        j += 1  # "not be collected", "don't pick up": the negated verb
    for word, tag in pairs[j:]:
        if tag in _OBJECT_TAGS or tag == "OTHER":
            return False
        if tag in ("POS", "NEG") or word in (*_SENTENCE_ENDS, ";"):
            return True
    return True


def _split_last_phrases(seg: _Segment) -> list[Pair]:
    """Take from ``seg`` the phrases after its last comma, semicolon, dash, sentence end or
    PLUS (what a postposed negation negates) and return them."""
    b = max((k for k, (w, t) in enumerate(seg.pairs)
             if t == "PLUS" or (t == "AND" and w in (*_GROUP_BREAKS, *_SENTENCE_ENDS, "-"))),
            default=-1)  # fmt: skip
    taken, seg.pairs[:] = seg.pairs[b + 1 :], seg.pairs[: max(b, 0)]
    return taken


def _antecedent_elsewhere(pairs: Sequence[Pair], i: int, seg: _Segment) -> bool:
    """The "ones" at ``i`` has no noun before it in its own segment (nor a relative naming
    its shape after it): it refers back to a shape named in an earlier part."""
    if seg.exclusion is not None:
        return False  # "all balls and boxes except the green ones": ones of its scope
    nxt = next((t for _, t in pairs[i + 1 :] if t != "O"), "")
    return nxt != "REL" and not any(t in _NOUN_TAGS for _, t in seg.pairs)


def _excluding_phrase_follows(pairs: Sequence[Pair], i: int) -> bool:
    """After the AND at ``i``: a phrase with an exclusion of its own ("... and all boxes
    except blue"), before any other joiner, verb, negation or sentence end."""
    seen = noun = False
    rest = [p for p in pairs[i + 1 :] if p[1] != "O" or p[0] in _SENTENCE_ENDS]
    tags = [t for _, t in rest]
    before = next((t for _, t in reversed(pairs[:i]) if t != "O"), "")
    if before in _COLOR_OF and tags and tags[0] in _COLOR_OF:
        return False  # "except red / green ...": still the colours excluded
    for k, (word, tag) in enumerate(rest):
        if tag == "EXC":
            return seen
        # an AND inside a colour list: "yellow, red balls except ...", "balls that are red
        # or blue except ...", but not "everything blue and the yellow items"
        in_colour_list = (
            tag == "AND"
            and 0 < k < len(tags) - 1
            and tags[k - 1] in _COLOR_OF
            and tags[k + 1] in _COLOR_OF
            and (not noun or _colour_list_follows(tags, k))
        )
        if (tag in ("AND", "PLUS") and not in_colour_list) or tag in ("POS", "NEG"):
            return False
        if word in _SENTENCE_ENDS:
            return False
        seen = seen or tag in _OBJECT_TAGS
        noun = noun or tag in _NOUN_TAGS
    return False


def _last_group_break(pairs: Sequence[Pair]) -> int:
    """Index in ``pairs`` of the last comma or semicolon that separates two phrases (not a
    colour list: "red, blue and green balls"), or -1."""
    tags = [t for _, t in pairs]
    for b in range(len(pairs) - 1, 0, -1):
        word, tag = pairs[b]
        if tag != "PLUS" and (tag != "AND" or word not in _GROUP_BREAKS):
            continue
        noun_after = any(t in _NOUN_TAGS for t in tags[b + 1 :])
        if noun_after and _phrase_ends_at(tags, b):
            return b
    return -1


def _last_phrase_start(pairs: Sequence[Pair]) -> int:
    """Where the last noun phrase starts: its colours (back to a comma), its noun, and the
    any-shape noun a relative names ("the green ones that are balls", "all objects")."""
    tags = [t for _, t in pairs]
    k = max((i for i, t in enumerate(tags) if t in _NOUN_TAGS), default=0)
    while True:
        while k > 0 and tags[k - 1] == tags[k]:
            k -= 1  # "all objects": one noun
        noun = k
        k = _colour_run_start(tags, k, [w for w, _ in pairs])
        if 0 < k < noun and tags[noun] in ("THING", "ONES") and tags[k - 1] in _SHAPE_OF:
            k -= 1  # "round red things": the shape word is the noun's
        r = k
        while r > 0 and tags[r - 1] == "REL":
            r -= 1
        if r < k and r > 0 and tags[k] in _SHAPE_OF and tags[r - 1] in ("THING", "ONES"):
            k = r - 1  # "... ones that are balls"
            continue
        break
    while k < len(tags) and tags[k] == "AND":
        k += 1
    return k


def _colour_run_start(tags: Sequence[str], k: int, words: Sequence[str] = ()) -> int:
    """Back from ``k`` over the colour list just before it ("red, blue and non-green"); with
    ``words``, not over a comma."""
    while k > 0:
        t = tags[k - 1]
        joins = t == "AND" and k > 1 and tags[k - 2] in _COLOR_OF and tags[k] in (*_COLOR_OF, "NON")
        if words and joins and words[k - 1] in _GROUP_BREAKS:
            break
        if not (t in _COLOR_OF or t == "NON" or joins):
            break
        k -= 1
    return k


def _phrase_ends_at(tags: Sequence[str], b: int) -> bool:
    """A phrase ends before ``b``: a noun, or colours after a noun ("anything greenish,"),
    not colours waiting for theirs ("red, blue and green balls")."""
    k = b - 1
    while k >= 0 and tags[k] in ("AND", "PLUS"):
        k -= 1
    if k < 0:
        return False
    if tags[k] not in _COLOR_OF:
        return tags[k] in _OBJECT_TAGS
    k = _colour_run_start(tags, k + 1)
    return k > 0 and tags[k - 1] in (*_NOUN_TAGS, "REL")


def _other_colours(tags: Sequence[str], i: int) -> int:
    """After the OTHER at ``i``: the end of the colour list a noun follows ("the other blue
    things", "every other red or green box"), or ``i + 1`` if none."""
    j = i + 1
    while j < len(tags) and (
        tags[j] in _COLOR_OF
        or (tags[j] == "AND" and j > i + 1 and j + 1 < len(tags) and tags[j + 1] in _COLOR_OF)
    ):
        j += 1
    noun = j < len(tags) and tags[j] in (*_SHAPE_OF, "THING")
    return j if noun and tags[j - 1] in _COLOR_OF else i + 1


def _other_nouns(tags: Sequence[str]) -> list[int]:
    """Indices of the OTHERs and of the nouns (and colours) that belong to them: "everything
    else", "the rest of the objects", "all the other boxes", "all the other blue things"."""
    out = []
    for i, t in enumerate(tags):
        before = t == "THING" and i + 1 < len(tags) and tags[i + 1] == "OTHER"
        if t == "OTHER":
            j = _other_colours(tags, i)
            out += range(i, j)
            while j < len(tags) and tags[j] in (*_SHAPE_OF, "THING"):
                out.append(j)  # "the other boxes", "the other square things": one noun
                j = j + 1 if j + 1 < len(tags) and tags[j + 1] == tags[j] else len(tags)
        elif before:
            out.append(i)
    return sorted(set(out))


def _other_scope(tags: Sequence[str]) -> set[tuple[str, str]]:
    """The kinds an OTHER ranges over: every kind, or those of the colours and the shape
    after it ("the other boxes", "the other blue things")."""
    scope: set[tuple[str, str]] = set()
    for i, t in enumerate(tags):
        if t != "OTHER":
            continue
        j = _other_colours(tags, i)
        colours = {_COLOR_OF[x] for x in tags[i + 1 : j] if x in _COLOR_OF} or set(COLORS)
        noun = tags[j] if j < len(tags) else ""
        shapes = [_SHAPE_OF[noun]] if noun in _SHAPE_OF else list(SHAPES)
        scope |= {k for k in KINDS if k[1] in shapes and k[0] in colours}
    return scope


def _without_other(tags: list[str]) -> list[str]:
    """Tags without OTHER and the nouns that belong to it (see _other_nouns)."""
    drop = set(_other_nouns(tags))
    return [t for i, t in enumerate(tags) if i not in drop]
