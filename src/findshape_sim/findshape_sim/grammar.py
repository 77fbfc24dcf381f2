"""A small English grammar that turns an instruction into a Task.

    parse_instruction("Please pick up the red boxes and the blue balls")
    -> Task(targets=(Target(RED, BOX), Target(BLUE, BALL)), instruction="Please pick up ...")

What it understands (``VOCABULARY`` lists every word and phrase):

- colors red, blue, green, yellow; shapes ball(s), box(es); "object(s)", "thing(s)", "item(s)",
  "shape(s)" for any shape; "everything", "anything", "something" for any object;
- noun phrases "the red boxes", "all yellow objects", "every box", "anything red",
  "balls that are green", "objects in blue", "balls of any color", "red objects of any shape",
  "the blue ones" (after a noun);
- lists joined by "and", commas, "plus", "as well as", "along with", ...; a color list before
  one noun distributes: "red and blue balls" is red balls + blue balls;
- verbs (collect, pick up, find, locate, search for, go to, ... all mean collect), articles and
  quantifiers (the, a, all, every, each, any, some), politeness (please, can you, ...).

Anything else raises ``InstructionError`` (a ValueError) naming the words it did not know, or
saying what was ambiguous, e.g. a color with no noun ("collect the red").
Parsing is case- and punctuation-insensitive, deterministic and takes microseconds.
"""

from __future__ import annotations

import functools
import re
import unicodedata
from dataclasses import dataclass
from typing import NoReturn

from .constants import ANY, BALL, BOX, COLOR_CODES, COLOR_NAMES
from .tasks import Target, Task

MAX_LENGTH = 500  # characters; longer text is refused before it is looked at


class InstructionError(ValueError):
    """An instruction the grammar cannot turn into targets; the message says why."""


# --- the lexicon -----------------------------------------------------------------------
# Each entry maps a phrase (space-separated words, already lower-case) to a category.
_COLOR, _NOUN, _EVERY, _ONES, _DET, _CONJ, _REL, _ANYCOLOR, _ANYSHAPE, _SKIP = range(10)

_COLOR_WORDS = {name: code for name, code in COLOR_CODES.items()}
_SHAPE_WORDS = {"ball": BALL, "balls": BALL, "box": BOX, "boxes": BOX}
_GENERIC_NOUNS = ("object", "objects", "thing", "things", "item", "items", "shape", "shapes")
_EVERY_WORDS = ("everything", "anything", "something")
_ONES_WORDS = ("one", "ones")
_DETERMINERS = (
    "the", "a", "an", "all", "all the", "all of the", "every", "every single", "each",
    "each and every", "each of the", "any", "any of the", "some", "some of the", "both",
    "both of the", "these", "those",
)  # fmt: skip
_JOINERS = (
    "and", ",", ";", "plus", "as well as", "along with", "together with", "in addition to",
)  # fmt: skip
_RELATIVES = (
    "that are", "which are", "that is", "which is", "thats", "in", "colored", "coloured",
    "of color", "of colour", "of the color", "of the colour",
)  # fmt: skip


def _any_of(kind: str) -> tuple[str, ...]:
    """The phrases meaning "whatever the color" (kind 'color') or "the shape" (kind 'shape')."""
    spellings = ("color", "colour") if kind == "color" else ("shape",)
    out: list[str] = []
    for k in spellings:
        plural = k + "s"
        out += [
            f"of any {k}", f"any {k}", f"in any {k}", f"of all {plural}", f"of every {k}",
            f"regardless of {k}", f"whatever {k}", f"whatever their {k}", f"of whatever {k}",
            f"no matter the {k}", f"no matter what {k}",
        ]  # fmt: skip
    return tuple(out)


_ANY_COLOR_PHRASES = _any_of("color")
_ANY_SHAPE_PHRASES = _any_of("shape")
_VERBS = (
    "collect", "gather", "pick up", "pick", "grab", "get", "fetch", "retrieve", "bring",
    "bring back", "take", "obtain", "find", "locate", "search for", "look for", "seek",
    "seek out", "hunt for", "track down", "round up", "go to", "move to", "head to",
    "navigate to", "go after", "go for",
)  # fmt: skip
_POLITENESS = (
    "please", "kindly", "can you", "could you", "would you", "will you", "can we", "could we",
    "i want you to", "i need you to", "i would like you to", "id like you to", "we want you to",
    "we need you to", "i want", "i need", "i would like", "id like", "we want", "we need",
    "your task is to", "your job is to", "your goal is to", "the task is to", "the goal is to",
    "try to", "go ahead and", "lets", "let us", "thanks", "thank you", "hey", "ok", "okay",
    "team", "agents", "robots", "fleet", "everyone", "everybody", "all of you",
)  # fmt: skip
_FILLERS = (
    "go", "then", "also", "too", "as well", "now", "right now", "me", "us", "for me", "for us",
    "just", "first", "next", "finally", "quickly",
)  # fmt: skip

VOCABULARY: dict[str, tuple[str, ...]] = {
    "colors": tuple(_COLOR_WORDS),
    "shapes": tuple(_SHAPE_WORDS),
    "any-shape nouns": _GENERIC_NOUNS,
    "any object": _EVERY_WORDS,
    "after a noun": _ONES_WORDS,
    "any color": _ANY_COLOR_PHRASES,
    "any shape": _ANY_SHAPE_PHRASES,
    "color after a noun": _RELATIVES,
    "joiners": _JOINERS,
    "articles and quantifiers": _DETERMINERS,
    "verbs (all mean collect)": _VERBS,
    "politeness": _POLITENESS,
    "fillers": _FILLERS,
}
"""Every word and phrase the grammar accepts, by role (for error messages and docs)."""

_LEXICON: dict[tuple[str, ...], tuple[int, int]] = {}


def _add(phrases, category: int, value: int = 0) -> None:
    for phrase in phrases:
        _LEXICON[tuple(phrase.split())] = (category, value)


_add(_DETERMINERS, _DET)
_add(_JOINERS, _CONJ)
_add(_RELATIVES, _REL)
_add(_VERBS + _POLITENESS + _FILLERS, _SKIP)
_add(_ANY_COLOR_PHRASES, _ANYCOLOR)
_add(_ANY_SHAPE_PHRASES, _ANYSHAPE)
_add(_GENERIC_NOUNS, _NOUN, ANY)
_add(_EVERY_WORDS, _EVERY, ANY)
_add(_ONES_WORDS, _ONES)
for _word, _code in _SHAPE_WORDS.items():
    _add((_word,), _NOUN, _code)
for _word, _code in _COLOR_WORDS.items():
    _add((_word,), _COLOR, _code)
_MAX_PHRASE = max(len(p) for p in _LEXICON)
_LEXICON_WORDS = frozenset(w for p in _LEXICON for w in p)


def vocabulary_summary() -> str:
    """One compact paragraph of the accepted vocabulary, for error messages."""

    def join(words, limit: int | None = None) -> str:
        shown = list(words)[:limit] if limit else list(words)
        text = ", ".join(f"'{w}'" if " " in w else w for w in shown)
        return text + (", ..." if limit and len(words) > limit else "")

    return (
        f"Accepted: colors {join(_COLOR_WORDS)}; shapes ball(s), box(es); any shape: "
        f"object(s), thing(s), item(s), shape(s), {join(_EVERY_WORDS)}; "
        f"'of any color', 'of any shape'; color after a noun: 'that are', 'which are', 'in'; "
        f"joiners {join(_JOINERS)}; articles {join(_DETERMINERS, 8)}; "
        f"verbs {join(_VERBS, 12)}; politeness {join(_POLITENESS, 6)}. "
        f"Example: 'collect the red boxes and the blue balls'."
    )


# --- tokens ----------------------------------------------------------------------------
_TOKEN = re.compile(r"[^\W_]+(?:'[^\W_]+)*|\S")
_APOSTROPHES = str.maketrans({"\u2019": "'", "\u2018": "'", "\u02bc": "'", "`": "'"})


@dataclass(frozen=True)
class _Token:
    category: int
    value: int
    text: str  # the words it was made of, for messages


def _words(text: str) -> tuple[list[str], list[str], list[str]]:
    """Lower-case words (commas kept as ','), how each was written, and unknown symbols."""
    text = unicodedata.normalize("NFKC", text.translate(_APOSTROPHES)).casefold()
    words: list[str] = []
    written: list[str] = []
    unknown: list[str] = []
    for piece in _TOKEN.findall(text):
        if piece[0].isalnum():
            words.append(piece.replace("'", ""))
            written.append(piece)
        elif piece in ",;":
            words.append(",")
            written.append(piece)
        elif piece in "&+":
            words.append("and")
            written.append(piece)
        elif unicodedata.category(piece).startswith("P"):
            continue  # other punctuation: . ! ? - ( ) " ' : ...
        else:
            unknown.append(piece)  # symbols, emoji, control characters
    return words, written, unknown


def _quote(word: str) -> str:
    return repr(word) if word.isprintable() else ascii(word)


def _snippet(text: str, limit: int = 80) -> str:
    return repr(text if len(text) <= limit else text[: limit - 3] + "...")


def _lex(text: str) -> list[_Token]:
    words, written, unknown = _words(text)
    tokens: list[_Token] = []
    i = 0
    while i < len(words):
        for n in range(min(_MAX_PHRASE, len(words) - i), 0, -1):
            phrase = tuple(words[i : i + n])
            hit = _LEXICON.get(phrase)
            if hit is not None:
                tokens.append(_Token(hit[0], hit[1], " ".join(phrase)))
                i += n
                break
        else:
            unknown.append(written[i])
            i += 1
    if unknown:
        names = list(dict.fromkeys(unknown))
        shown = ", ".join(_quote(w) for w in names[:8])
        more = f" and {len(names) - 8} more" if len(names) > 8 else ""
        raise InstructionError(
            f"cannot understand {_snippet(text)}: unknown word(s) {shown}{more}. "
            f"{vocabulary_summary()}"
        )
    return tokens


# --- noun phrases ----------------------------------------------------------------------
@dataclass
class _Phrase:
    """One conjunct: "the red boxes", "balls that are green", "blue", "of any color"."""

    text: str
    has_det: bool = False
    color: int | None = None
    color_pos: str = ""  # "pre" (red balls) or "post" (balls that are red, anything red)
    shape: int | None = None  # None: no noun; ANY for objects/things/everything
    ones: bool = False
    every: bool = False
    any_color: bool = False
    any_shape: bool = False

    @property
    def modifier_only(self) -> bool:
        return (self.any_color or self.any_shape) and self.shape is None and self.color is None

    def target(self) -> Target:
        return Target(ANY if self.color is None else self.color, self.shape)


def _color_name(code: int) -> str:
    return COLOR_NAMES[code]


def _plural(shape: int | None) -> str:
    return {BALL: "balls", BOX: "boxes"}.get(shape, "objects")


def _phrase(tokens: list[_Token], instruction: str) -> _Phrase:
    p = _Phrase(" ".join(t.text for t in tokens))

    def fail(why: str) -> NoReturn:
        raise InstructionError(f"cannot understand {_snippet(instruction)}: {why}")

    after_rel = False
    for tok in tokens:
        c = tok.category
        if c == _DET:
            if p.shape is not None or p.color is not None:
                fail(f"{tok.text!r} must come before the color and the noun in {p.text!r}")
            p.has_det = True
        elif c == _COLOR:
            if p.color is not None:
                fail(
                    f"two colors for one object in {p.text!r}; join them with 'and' "
                    f"(e.g. 'red and blue balls')"
                )
            if p.shape is None:
                p.color, p.color_pos = tok.value, "pre"
            elif after_rel or p.every:
                p.color, p.color_pos = tok.value, "post"
            else:
                name = _color_name(tok.value)
                fail(
                    f"a color after the noun in {p.text!r}: put it first "
                    f"('{name} {_plural(p.shape)}') or say 'that are {name}'"
                )
            after_rel = False
        elif c in (_NOUN, _EVERY, _ONES):
            if p.shape is not None:
                fail(f"two nouns in {p.text!r}; join them with 'and'")
            if after_rel:
                fail(f"{p.text!r}: expected a color after 'that are'/'in'")
            if c == _EVERY and p.color is not None:
                fail(f"{p.text!r}: say 'everything {_color_name(p.color)}' or "
                     f"'{_color_name(p.color)} objects'")  # fmt: skip
            p.shape = tok.value  # ANY for generic nouns; resolved later for "ones"
            p.every = c == _EVERY
            p.ones = c == _ONES
        elif c == _REL:
            if p.shape is None:
                if p.color is not None and tok.text in ("colored", "coloured"):
                    continue  # "red colored balls"
                fail(f"{tok.text!r} must follow a noun, as in 'balls {tok.text} green'")
            if p.color is not None:
                fail(f"{p.text!r} already names a color")
            after_rel = True
        elif c == _ANYCOLOR:
            p.any_color = True
        elif c == _ANYSHAPE:
            p.any_shape = True
    if after_rel:
        fail(f"{p.text!r} ends without the color it announces")
    if p.any_color and p.color is not None:
        fail(f"{p.text!r} names a color and 'any color' at once")
    if p.any_shape and p.shape not in (None, ANY):
        fail(f"{p.text!r} names a shape and 'any shape' at once")
    if p.has_det and p.shape is None and p.color is None and not p.modifier_only:
        fail(f"{p.text!r} names nothing to collect")
    if p.any_shape and p.shape is None and p.color is not None:
        p.shape = ANY  # "red of any shape"
    return p


def _resolve(phrases: list[_Phrase], instruction: str) -> list[Target]:
    """Attach modifiers and ellipses across conjuncts; return the targets in order."""

    def fail(why: str) -> NoReturn:
        raise InstructionError(f"cannot understand {_snippet(instruction)}: {why}")

    # "balls, any color": a modifier on its own belongs to the phrase before it
    merged: list[_Phrase] = []
    for p in phrases:
        if p.modifier_only:
            if not merged:
                fail(f"{p.text!r} comes before any noun it could describe")
            prev = merged[-1]
            if p.any_color and prev.color is not None:
                fail(f"{prev.text!r} names a color and 'any color' at once")
            if p.any_shape and prev.shape not in (None, ANY):
                fail(f"{prev.text!r} names a shape and 'any shape' at once")
            prev.any_color |= p.any_color
            prev.any_shape |= p.any_shape
            if prev.any_shape and prev.shape is None:
                prev.shape = ANY  # "red, of any shape"
        else:
            merged.append(p)
    phrases = merged
    if not phrases:
        fail("it names nothing to collect (no color or shape)")

    # "the red boxes and the blue ones"
    last_shape: int | None = None
    for p in phrases:
        if p.ones:
            if last_shape is None:
                fail(f"'{p.text}' refers back to a noun, but no noun comes before it")
            p.shape = last_shape
        if p.shape is not None:
            last_shape = p.shape

    # colors with no noun of their own: "red and blue balls", "balls that are green or blue"
    i = 0
    while i < len(phrases):
        if phrases[i].shape is not None:
            i += 1
            continue
        j = i
        while j < len(phrases) and phrases[j].shape is None:
            j += 1
        run = phrases[i:j]
        nxt = phrases[j] if j < len(phrases) else None
        prev = phrases[i - 1] if i > 0 else None
        if nxt is not None and nxt.color_pos == "pre" and not nxt.every:
            shape = nxt.shape
        elif prev is not None and prev.color_pos == "post":
            shape = prev.shape
        else:
            name = _color_name(run[0].color) if run[0].color else "?"
            fail(
                f"{run[0].text!r} names a color but no shape; say '{name} objects', "
                f"'{name} balls' or '{name} boxes'"
            )
        for p in run:
            p.shape = shape
        i = j

    # "red balls and boxes": do the boxes have to be red?
    for k, p in enumerate(phrases):
        bare = p.color is None and not p.any_color and not p.has_det and not p.every
        if not bare:
            continue
        prev = phrases[k - 1] if k > 0 else None
        nxt = phrases[k + 1] if k + 1 < len(phrases) else None
        noun = _plural(p.shape)
        if prev is not None and prev.color is not None and prev.color_pos == "pre":
            c = _color_name(prev.color)
            fail(
                f"'{prev.text} and {p.text}' is ambiguous; say '{prev.text} and {c} {noun}' "
                f"or '{prev.text} and all {noun}'"
            )
        if nxt is not None and nxt.color is not None and nxt.color_pos == "post":
            c = _color_name(nxt.color)
            fail(
                f"'{p.text} and {nxt.text}' is ambiguous; say '{c} {noun} and {nxt.text}' "
                f"or 'all {noun} and {nxt.text}'"
            )
    return [p.target() for p in phrases]


@functools.lru_cache(maxsize=4096)
def _parse_targets(text: str) -> tuple[Target, ...]:
    tokens = _lex(text)
    phrases: list[_Phrase] = []
    current: list[_Token] = []
    for tok in [*tokens, _Token(_CONJ, 0, "")]:
        if tok.category == _CONJ:
            if current:
                phrases.append(_phrase(current, text))
            current = []
        elif tok.category != _SKIP:
            current.append(tok)
    return tuple(_resolve(phrases, text))


def parse_instruction(text: str) -> Task:
    """Turn an English instruction into a Task (its targets, and ``text`` as instruction).

    Raises InstructionError for anything it cannot understand: unknown words (named in the
    message), empty or over-long text, a color with no noun, contradictions, ambiguity.
    """
    if isinstance(text, (bytes, bytearray, memoryview)):
        try:
            text = bytes(text).decode("utf-8")
        except UnicodeDecodeError as err:
            raise InstructionError(f"instruction bytes are not valid UTF-8: {err}") from None
    if not isinstance(text, str):
        raise InstructionError(f"an instruction must be a string, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise InstructionError(
            f"instruction is {len(text)} characters long; the limit is {MAX_LENGTH}"
        )
    if not text.strip():
        raise InstructionError(
            "instruction is empty; say what to collect, e.g. 'collect the red balls'"
        )
    try:
        targets = _parse_targets(text)
    except InstructionError:
        raise
    except Exception as err:  # a grammar bug must still surface as InstructionError
        raise InstructionError(f"cannot understand {_snippet(text)}: {err}") from err
    return Task(targets, instruction=text)


def describe_vocabulary() -> str:
    """The full vocabulary, one role per line (for docs and --help texts)."""
    return "\n".join(f"{role}: {', '.join(words)}" for role, words in VOCABULARY.items())


__all__ = [
    "MAX_LENGTH",
    "VOCABULARY",
    "InstructionError",
    "Target",
    "Task",
    "describe_vocabulary",
    "parse_instruction",
    "vocabulary_summary",
]
