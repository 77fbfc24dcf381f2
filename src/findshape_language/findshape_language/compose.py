"""Word tags -> a task (a set of the 8 colour-shape kinds) or a refusal with its reason.

The trained tagger (``reader.py``) says what each word is (``lexicon.TAGS``); this module
says what the tagged sentence asks for. It is small set algebra, deterministic and shared
by the reader and the corpus generator's self-check:

- ``POS`` ("collect") opens what to collect, ``NEG`` ("except", "ignore", "not") what not
  to; a verb straight after a negation ("don't pick up") stays negated.
- Within each part, a colour binds to the next shape word ("red and blue balls": both
  colours to balls), or, after ``REL`` ("boxes that are red", "the boxes, they are red") or
  at the end of a part ("anything red"), to the shape word before it. A trailing colour after
  a phrase that already has one is an ellipsis ("red balls and blue" = blue balls too), as is
  "ones" ("the red boxes and the blue ones"); after a phrase without one, "ones" narrows it
  ("the boxes, the green ones").
- A shape with no colour is every colour; a colour with no shape is every shape.
- A sentence end ("." or "!") closes a negative part: "Not the boxes. Just the yellow
  balls." A shape after ``REL`` names what an "any shape" phrase is: "everything that is a
  box", "the blue ones that are boxes".
- Only negative parts: everything except them ("not the red ones", "anything but yellow").
- ``OTHER`` ("everything else", "the rest") is every kind the parts of the other polarity do
  not name: "leave the yellow balls, take everything else"; "collect the red balls and
  ignore the rest".
No torch here.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from findshape_sim.constants import COLORS, SHAPES
from findshape_sim.reading import KINDS

_COLOR_OF = {c.upper(): c for c in COLORS}
_SHAPE_OF = {s.upper(): s for s in SHAPES}
_SENTENCE_ENDS = (".", "!")
WORLD_COLORS = ", ".join(COLORS[:-1]) + " and " + COLORS[-1]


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
    for i, tag in enumerate(tags):
        repeated, prev = tag == prev and not pending, tag
        if repeated and (tag in _SHAPE_OF or tag == "THING"):
            continue  # "all things", "boxes crates": one noun
        if tag in _COLOR_OF:
            last = phrases[-1] if phrases else None
            if rel and last is not None:
                last.colors.append(_COLOR_OF[tag])
                fresh = False
            else:
                pending.append(_COLOR_OF[tag])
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
        elif tag in _SHAPE_OF or tag == "THING":
            phrases.append(_Phrase(pending, _SHAPE_OF.get(tag)))
            pending, rel, joined = [], False, False
        elif tag == "ONES":
            last = phrases[-1] if phrases else None
            named = _names_shape_after(tags, i)  # "the green ones that are balls"
            if named is None and last is not None and not last.colors and pending:
                last.colors.extend(pending)  # "the boxes, the green ones"
            else:  # "the red boxes and the blue ones"; "the red ones"
                shape = named or (last.shape if last is not None else None)
                phrases.append(_Phrase(pending, shape, True))
            pending, rel, joined = [], False, False
        elif tag == "REL":
            rel = fresh = True
        elif tag == "AND":
            last = phrases[-1] if phrases else None
            if (
                pending
                and not joined
                and last is not None
                and last.shape is None
                and (not last.colors)
            ):
                last.colors.extend(pending)  # "everything red, and ..."
                pending = []
            joined = joined or not pending
            rel = rel and fresh  # "balls which are either red or blue"
    if pending:
        last = phrases[-1] if phrases else None
        if last is not None and not last.colors and not joined:
            last.colors.extend(pending)  # "anything red", "every box, red"
        else:  # "red balls and blue" (ellipsis), or a colour alone ("collect red")
            phrases.append(_Phrase(pending, last.shape if last is not None else None))
    return phrases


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
    """The task the tagged words ask for, or why they are refused."""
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
    if "UNK" in tags:
        return Composition(
            refusal=f"I don't understand {_quoted(words, tags, 'UNK')} here: "
            "I can only collect balls and boxes by colour"
        )
    parts: list[tuple[bool, list[str]]] = [(True, [])]
    prev = "O"
    for word, tag in zip(words, tags, strict=True):
        if word in _SENTENCE_ENDS and not parts[-1][0] and parts[-1][1]:
            parts.append((True, []))  # "Not the boxes. Just the yellow balls."
            prev = "O"
            continue
        if tag == "NEG" and (parts[-1][0] or parts[-1][1]):
            parts.append((False, []))
        elif tag == "POS" and prev != "NEG" and not parts[-1][0]:
            parts.append((True, []))
        elif tag not in ("O", "NEG", "POS"):
            parts[-1][1].append(tag)
        if tag == "POS" and prev == "NEG":
            continue  # "don't pick up": every word of a negated verb stays negated
        if tag != "O":
            prev = tag
    named: dict[bool, set[tuple[str, str]]] = {True: set(), False: set()}
    other = {True: False, False: False}
    for positive, part in parts:
        other[positive] |= "OTHER" in part
        # "everything else": the noun belongs to the OTHER
        rest = [
            t
            for i, t in enumerate(part)
            if t != "OTHER" and not (t == "THING" and i + 1 < len(part) and part[i + 1] == "OTHER")
        ]
        if any(t != "AND" for t in rest):
            named[positive].update(_kinds(_bind(rest)))
    wanted, unwanted = set(named[True]), set(named[False])
    if other[True]:
        wanted = set(KINDS)
    if other[False]:
        unwanted |= set(KINDS) - named[True]
    if not wanted and unwanted:
        wanted = set(KINDS)
    kinds = wanted - unwanted
    if not kinds:
        return Composition(refusal="that leaves nothing to collect")
    return Composition(kinds=frozenset(kinds))
