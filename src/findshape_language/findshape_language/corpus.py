"""A generated corpus of operator language, tagged word by word, for training the reader.

    python -m findshape_language.corpus --n 5 --seed 0        # print a few examples

Each example is a sentence, its words (``lexicon.words``), a tag per word (``lexicon.TAGS``)
and what it asks for: a set of (colour, shape) kinds, or ``None`` when it must be refused.
The kinds come from the generator's own meaning of what it wrote, not from the composer;
``generate`` checks that composing the gold tags gives the same answer, so the corpus also
tests ``compose.py``.

What it covers: synonyms of the colours and shapes, typos, casing and punctuation noise,
politeness and operator framing, one to six phrases joined in many ways, any-colour and
any-shape phrases, colours after their noun ("every box that is red", "the boxes, they are
red"), "or", exclusion and negation in their common forms, distractor words, and requests
to refuse: chit-chat, motion commands, questions, other actions, other languages,
out-of-world colours and shapes, partly understood requests, and requests that leave
nothing to collect.

Held out (``split="heldout"``): some colour and shape synonyms, verbs and framings that
neither the training split nor the lexicon contains, and every sentence whose kinds include
both a green box and a yellow ball.
"""

from __future__ import annotations

import argparse
import random
from dataclasses import dataclass

from findshape_sim.constants import COLORS, SHAPES

from . import lexicon as lx
from .compose import KINDS, compose

Chunk = tuple[str, str]  # (text, tag of each of its words)

HELDOUT_COLOR_WORDS = {"red": ("vermilion",), "blue": ("cerulean",), "green": ("viridian",),
                       "yellow": ("canary",)}  # fmt: skip
HELDOUT_SHAPE_WORDS = {"ball": ("spheroid", "spheroids"), "box": ("coffer", "coffers")}
HELDOUT_VERBS = ("procure", "get hold of", "pocket", "go pick up")
HELDOUT_FRAMINGS = ("mission objective:", "new orders, robots:", "listen up crew,")
HELDOUT_COMBINATION = {("green", "box"), ("yellow", "ball")}

FRAMINGS = (
    "", "", "", "", "please", "team,", "team, please", "alright fleet,", "hey robots,",
    "i need you to", "i want you to", "can you", "could you please", "would you mind",
    "your task is to", "mission:", "go ahead and", "time to", "let's", "i'd like you to",
    "make sure you", "quickly", "everyone,", "agents,", "ok so", "okay team,", "fleet,",
    "now", "right,", "guys, can you", "task:", "next,", "first,", "you should",
    "i need every agent to", "all agents,", "hey, could you", "please go and",
    "could you all", "can you all", "could you guys", "can you guys", "would you all",
    "everyone, could you", "could everyone", "can everybody", "y'all,", "you guys,",
    "squad,", "yo", "yo team,", "um,", "ok so um,", "so, like,", "everybody,", "folks,",
    "alright squad,", "well,", "uh,", "yes, please", "ok, so", "hey folks, can you",
)  # fmt: skip
# Bare noun phrases after these say what to collect: "Squad, your job is the blue balls."
BARE_FRAMINGS = ("your job is", "your task is", "squad, your job is", "the targets are",
                 "today it's", "priority:", "targets:", "focus:", "mission:", "we want",
                 "your mission is", "the goal is", "i'm after")  # fmt: skip
# What a request may end with that adds nothing: "Nothing else." "That's all."
CLOSERS = ((". ", "nothing else"), (", ", "nothing else"), (". ", "nothing else needed"),
           (". ", "nothing more"), (". ", "only those"), (". ", "that's all"),
           (", ", "that's all"), (". ", "that's it"), (" and ", "that's it"),
           (". ", "just those"), (", ", "nothing else, thanks"))  # fmt: skip
INTERJECTIONS = ("yes", "um", "uh", "like", "ok", "well", "yeah", "oh", "hmm", "erm")
COUNTS = ("two", "three", "four", "five", "six", "seven", "eight", "ten", "twelve", "2", "3",
          "4", "5", "6", "10", "a couple of", "a few", "several", "a dozen", "half of the",
          "three of the", "two of the", "at least two", "exactly three", "only two",
          "no more than three", "one or two", "a pair of", "20")  # fmt: skip
NUMBER_WORDS = ("", "one", "two", "three", "four", "five", "six", "seven", "eight")
LIST_NOUNS = ("things", "items", "things", "objects")
TEXTING = {"the": "da", "that": "dat", "are": "r", "you": "u", "them": "dem",
           "those": "dem", "please": "pls", "your": "ur", "this": "dis", "these": "dese",
           "thanks": "thx", "they": "dey", "okay": "k"}  # fmt: skip
SUFFIXES = (
    "", "", "", "", "", "please", "thanks", "asap", "now", "for me", "thank you!",
    "quickly", "as fast as you can", "on the map", "in the grid", "you can find", "too",
    "only", "please and thank you", ", thanks", "!", "!!!", ".", "?", "right now",
    "when you can", "if you see them", "on the field", "in whatever order", "in any order",
    "one by one", "in any order you like", "when you're ready", ", in whatever order",
)  # fmt: skip
PARTICIPLES = ("collected", "picked up", "gathered", "grabbed", "fetched", "retrieved",
               "brought back", "rounded up", "cleared", "brought in")  # fmt: skip
PRONOUNS = ("it", "them", "those", "all of them", "these", "em")
TRAIN_VERBS = (
    *(v for v in lx.VERB_PHRASES if v not in ("want", "need", "like", "pick")),
    "get me", "bring me", "fetch me", "find me", "grab me", "collect for me", "bring us",
    "i need", "i want", "we need", "i'd like", "focus on", "i need you to get",
)  # fmt: skip
DETERMINERS = (
    "", "", "the", "the", "all the", "all", "every", "each", "any", "some", "all of the",
    "those", "both", "every single", "each of the", "any of the", "them",
)  # fmt: skip
JOINERS = (
    "and", "and", "and", ",", ", and", "or", "plus", "as well as", "&", "along with", ";",
    "and also", "and then", "+", "/", "together with", ", also", "then", "n", ".",
)  # fmt: skip
AND_ONLY = ("and", "and", "or", "&", "and", "or")  # inside an exclusion: no joiner that ends it
PLUS_JOINERS = ("plus", ", plus", "as well as", ", as well as", "and also", ", and also",
                "along with", "together with", ", also")  # fmt: skip


def joiner_tag(joiner: str) -> str:
    """PLUS for joiners the lexicon lists as adding a phrase (they end an exclusion)."""
    return "PLUS" if any(e == "PLUS" for e, _ in lx.hints(lx.words(joiner))) else "AND"


RELATIVES = ("that are", "which are", "that is", "which is", "in", "colored", "coloured",
             "painted", "that look", "with a", "whose colour is", "with the colour",
             "that's", "that are all", ":", ":")  # fmt: skip
THINGS = ("objects", "things", "items", "stuff", "object", "thing", "shapes", "pieces")
ALL_THINGS = ("everything", "anything", "all objects", "all the things", "every object",
              "all items", "all the stuff", "every item")  # fmt: skip
MODIFIERS = (
    "",
    "",
    "",
    "",
    "",
    "",
    "",
    "light",
    "dark",
    "bright",
    "pale",
    "deep",
    "royal",
    "forest",
    "sky",
    "grass",
    "sea",
    "blood",
    "neon",
    "baby",
    "midnight",
    "lemon",
)
EXC_BEFORE = ("except", "except for", "but", "other than", "apart from", "aside from",
              "excluding", "but not", "save for", "minus", "not including", "besides",
              "without", "barring", "excepting", "not counting", "leaving out",
              "with the exception of", "but none of", "leaving aside")  # fmt: skip
REL_NEGATIONS = ("isn't", "aren't", "is not", "are not", "isnt", "arent")
DOUBLE_NEGATIVES = ("don't forget", "don't forget about", "don't miss", "don't skip",
                    "do not forget", "never skip", "don't ignore", "don't overlook",
                    "do not miss", "don't leave out", "make sure not to miss",
                    "do not skip", "dont forget")  # fmt: skip
NEG_IGNORE = ("ignore", "skip", "avoid", "leave", "never mind", "forget", "forget about",
              "stay away from", "do not collect", "don't pick up", "don't grab", "do not take",
              "don't collect", "don't get", "never pick up", "don't bother with", "leave out",
              "pass on", "exclude", "omit", "leave")  # fmt: skip


# Negations after what they negate: "the boxes can stay", "everything else stays put".
POSTPOSED_NEGATIONS = (
    (("can", "O"), ("stay", "NEG")), (("stays", "NEG"),), (("stay", "NEG"),),
    (("can", "O"), ("stay", "NEG"), ("put", "O")), (("stays", "NEG"), ("where it is", "O")),
    (("can", "O"), ("stay", "NEG"), ("where they are", "O")), (("can", "O"), ("wait", "NEG")),
    (("is", "O"), ("not", "NEG"), ("needed", "O")), (("are", "O"), ("not", "NEG"), ("needed", "O")),
    (("aren't", "NEG"), ("needed", "O")), (("are", "O"), ("off limits", "NEG")),
)  # fmt: skip


def neg_chunks(phrase: str) -> list[Chunk]:
    """A negation, its verb tagged as the verb it is: "don't pick up" -> don't/NEG pick up/POS
    (the composer keeps a verb right after a negation negated)."""
    for lead in ("do not", "don't", "never"):
        if phrase.startswith(lead + " "):
            return [(lead, "NEG"), (phrase[len(lead) + 1 :], "POS")]
    return [(phrase, "NEG")]


CHITCHAT = (
    "hello", "hi there", "how are you", "good job", "thanks", "thank you", "well done",
    "good morning", "nice work team", "you are doing great", "hey", "what's up", "bye",
    "make me a sandwich", "play some music", "turn on the lights", "tell me a joke",
    "i am hungry", "the weather is nice", "asdf qwerty", "lorem ipsum dolor", "zzz",
    "...", "???", "!!!", "ok", "yes", "no", "maybe later", "test test", "1 2 3",
    "colorless ideas sleep furiously", "banana", "open the door", "close the window",
    "thanks, that's all", "that's all for now", "that is all", "all done", "all good",
    "all set, thanks", "that will be all", "ok that's it", "we're done here", "good night",
)  # fmt: skip
MOTION = (
    "go left", "turn left", "turn right", "turn around", "move forward", "go forward",
    "move back", "stop", "wait", "wait here", "stay", "come back", "return to base",
    "go north", "head south", "explore the map", "follow me", "shut down", "halt",
    "go home", "spread out", "move two steps forward", "rotate", "go right", "freeze",
    "keep going", "patrol the area", "line up", "hold position", "reset",
)  # fmt: skip
FOREIGN = (
    "recoge las pelotas rojas", "ramasse les balles rouges", "sammle die roten bälle",
    "raccogli le palle blu", "pega as caixas verdes", "集めて赤いボール", "收集红色的球",
    "собери синие коробки", "haal de gele dozen", "zbierz czerwone pudełka",
    "coge las cajas azules", "prends les boîtes vertes", "hol die blauen kisten",
)  # fmt: skip
OTHER_ACTIONS = ("paint", "kick", "push", "throw", "stack", "destroy", "sort", "count",
                 "describe", "hide", "wash", "arrange", "break", "open", "show me",
                 "list", "draw", "rotate", "move", "burn", "swap")  # fmt: skip
UNK_TAILS = ("open the door", "dance", "make me a sandwich", "sing a song", "close the window",
             "turn off the lights", "paint the wall", "call me", "write a report",
             "take a photo", "bake a cake", "charge your batteries")  # fmt: skip
QUESTIONS = (
    ("how many", "are there?"), ("where are", "?"), ("where is", "?"), ("is there", "?"),
    ("are there any", "left?"), ("do you see", "?"), ("what colour is", "?"),
    ("which", "are closest?"), ("can you see", "?"), ("how far are", "?"),
    ("why are there", "?"), ("what about", "?"), ("are the", "heavy?"), ("is the", "far away?"),
    ("are all the", "gone?"), ("did you find the", "?"), ("have you seen the", "?"),
    ("can you tell me where the", "are?"), ("is the", "near the wall?"), ("are", "nearby?"),
    ("do we have any", "?"), ("how big are the", "?"),
)  # fmt: skip


@dataclass(frozen=True)
class Example:
    text: str
    words: tuple[str, ...]
    tags: tuple[str, ...]
    kinds: frozenset[tuple[str, str]] | None  # None: must be refused
    category: str


class _Gen:
    def __init__(self, rng: random.Random, split: str) -> None:
        self.r = rng
        self.held = split == "heldout"
        self.colors = {c: lx.COLOR_WORDS[c] + (HELDOUT_COLOR_WORDS[c] if self.held else ())
                       for c in COLORS}  # fmt: skip
        self.verbs = TRAIN_VERBS + (HELDOUT_VERBS if self.held else ())
        self.framings = FRAMINGS + (HELDOUT_FRAMINGS if self.held else ())
        self.plain = False  # no commas in colour lists (see phrase)
        self.stops = False  # a sentence end may narrow a phrase ("the balls. the red ones.")

    def pick(self, seq):
        return self.r.choice(seq)

    def color_word(self, c: str) -> str:
        ws = self.colors[c]
        if self.held and self.r.random() < 0.3:
            return self.pick(HELDOUT_COLOR_WORDS[c])
        return ws[0] if self.r.random() < 0.6 else self.pick(ws)

    def shape_word(self, s: str, plural: bool) -> str:
        pool = [w for w in lx.SHAPE_WORDS[s] if w != "boxs"]
        if self.held and self.r.random() < 0.3:
            pool = list(HELDOUT_SHAPE_WORDS[s])
        elif self.r.random() < 0.6:
            pool = [s, "boxes" if s == "box" else "balls"]
        cands = [w for w in pool if w.endswith("s") == plural] or pool
        return self.pick(cands)

    def colors_chunks(self, cs: list[str]) -> list[Chunk]:
        out: list[Chunk] = []
        for i, c in enumerate(cs):
            if i:
                joiners = (
                    ("and", "or", "&", "/", "and")
                    if self.plain
                    else ("and", "or", ",", "&", "/", "and")
                )
                out.append((self.pick(joiners), "AND"))
            mod = self.pick(MODIFIERS)
            if mod:
                out.append((mod, "O"))
            out.append((self.color_word(c), c.upper()))
        return out

    # ---------------------------------------------------------------- object phrases
    def phrase(
        self, prev_shape: str | None, prev_colored: bool, last: bool = True, plain: bool = False
    ) -> tuple[list[Chunk], set, str | None, bool]:
        self.plain = plain
        try:
            return self._phrase(prev_shape, prev_colored, last)
        finally:
            self.plain = False

    def _phrase(
        self, prev_shape: str | None, prev_colored: bool, last: bool
    ) -> tuple[list[Chunk], set, str | None, bool]:
        """An object phrase: (chunks, its kinds, its shape or None, has a colour). Colours
        after their noun are one colour unless the phrase is the last of its list ("boxes
        that are red and blue balls" would be ambiguous). With ``self.plain`` (set by
        ``phrase``): no comma inside (an exclusion after it takes from all of it)."""
        r = self.r
        det = [(self.pick(DETERMINERS), "O")]
        ncol = 1 if r.random() < 0.8 else 2 + int(r.random() < 0.25)
        cs = r.sample(COLORS, ncol)
        shape = self.pick(SHAPES) if r.random() < 0.75 else None
        plural = r.random() < 0.75
        if shape:
            noun = (self.shape_word(shape, plural), shape.upper())
        else:
            noun = (self.pick(THINGS), "THING")
        shapes = [shape] if shape else list(SHAPES)
        form = r.random()
        if prev_colored and prev_shape and form < 0.06:  # "... and the blue ones"
            return (
                [("the", "O"), *self.colors_chunks(cs[:1]), ("ones", "ONES")],
                {(cs[0], prev_shape)},
                prev_shape,
                True,
            )
        if last and prev_colored and prev_shape and form < 0.09:  # "red balls and blue"
            return self.colors_chunks(cs[:1]), {(cs[0], prev_shape)}, prev_shape, True
        if form < 0.55 and ncol == 1 and r.random() < 0.08:  # the non-red boxes
            dash = [("-", "O")] if r.random() < 0.6 else []
            chunks = [*det, ("non", "NON"), *dash, (self.color_word(cs[0]), cs[0].upper()), noun]
            return chunks, _product([c for c in COLORS if c != cs[0]], shapes), shape, True
        if form < 0.55:  # the red (and blue) boxes
            return det + self.colors_chunks(cs) + [noun], _product(cs, shapes), shape, True
        post = cs if last else cs[:1]
        if form < 0.68:  # the boxes that are red
            cs = post
            chunks = [*det, noun, (self.pick(RELATIVES), "REL"), *self.colors_chunks(cs)]
            return chunks, _product(cs, shapes), shape, True
        if form < 0.72 and shape and not self.plain:  # the boxes, they are red
            rel = self.pick(("they are", "they're", "those are", "the ones that are"))
            tag = "REL"
            stop = (self.pick((",", ",", ";", *(".",) * self.stops)), "AND")
            chunks = [*det, noun, stop, (rel, tag), *self.colors_chunks(cs[:1])]
            return chunks, _product(cs[:1], shapes), shape, True
        if form < 0.78 and last and not self.plain and r.random() < 0.15:
            return self._disjunction()
        if form < 0.78:  # anything red / everything that is blue / whatever is green
            cs = post
            thing = self.pick(("anything", "everything", "something", "all things", "whatever"))
            mid = [(self.pick(RELATIVES[:4]), "REL")] if r.random() < 0.4 else []
            if thing == "whatever":
                mid = [(self.pick(("is", "is", "'s", "is colored")), "REL")]
            chunks = [(thing, "THING"), *mid, *self.colors_chunks(cs)]
            return chunks, _product(cs, list(SHAPES)), None, True
        if form < 0.80 and shape:  # everything that is a box / the red ones that are boxes
            head = self.pick(("everything", "anything", "every object", "all things",
                              "the ones", "all items"))  # fmt: skip
            lead = [(w, "THING" if w in lx.THING_WORDS else "ONES" if w in lx.ONES_WORDS
                     else "O") for w in head.split()]  # fmt: skip
            mid = [(self.pick(("that is a", "that are", "which are", "which is a",
                               "that are all")), "REL")]  # fmt: skip
            if r.random() < 0.5:  # the red ones that are boxes
                lead = [("the", "O"), *self.colors_chunks(cs[:1]), ("ones", "ONES")]
                return lead + mid + [noun], _product(cs[:1], shapes), shape, True
            return lead + mid + [noun], _product(list(COLORS), shapes), shape, False
        if form < 0.82 and shape and not self.plain:  # the boxes, the green ones
            stop = (self.pick((",", ",", ";", ":", *(".",) * self.stops)), "AND")
            chunks = [*det, noun, stop, ("the", "O"), *self.colors_chunks(cs[:1]),
                      ("ones", "ONES")]  # fmt: skip
            return chunks, _product(cs[:1], shapes), shape, True
        if form < 0.93 and shape:  # every box (of any colour)
            tail = [
                (
                    self.pick(
                        (
                            "of any colour",
                            "of any color",
                            "of every colour",
                            "whatever their colour",
                            "regardless of colour",
                        )
                    ),
                    "O",
                )
            ]
            chunks = det + [noun] + (tail if r.random() < 0.3 else [])
            return chunks, _product(list(COLORS), shapes), shape, False
        if form < 0.97:  # everything
            return [(self.pick(ALL_THINGS), "THING")], set(KINDS), None, False
        if shape and not self.plain and r.random() < 0.5:
            return self._apposition(det, shape, last)
        return det + self.colors_chunks(cs) + [noun], _product(cs, shapes), shape, True

    def _apposition(
        self, det: list[Chunk], shape: str, last: bool
    ) -> tuple[list[Chunk], set, str | None, bool]:
        """ "the balls - red, green, and yellow - and ...": colours set off by dashes."""
        cs = self.r.sample(COLORS, self.pick((2, 3, 3)))
        opening, closing = self.pick((("-", "-"), ("-", "-"), ("(", ")"), ("-", ",")))
        chunks = [*det, (self.shape_word(shape, True), shape.upper()), (opening, "REL")]
        for i, c in enumerate(cs):
            if i:
                final = i == len(cs) - 1
                sep = self.pick((", and", "and", ", or")) if final else ","
                chunks.append((sep, "AND"))
            chunks.append((self.color_word(c), c.upper()))
        if not last or self.r.random() < 0.5:
            chunks.append((closing, "AND"))
        return chunks, _product(cs, [shape]), shape, True

    def _disjunction(self) -> tuple[list[Chunk], set, str | None, bool]:
        """ "anything that's a box or is red": either predicate (a colour or a shape)."""
        head = self.pick(("anything", "everything", "any object", "all things", "whatever"))
        chunks: list[Chunk] = [(head, "THING")]
        kinds: set = set()
        rels = (("that is", "that's", "which is"), ("is", "that is", "that's", "which is"))
        for i in range(2):
            if i:
                chunks.append((self.pick(("or", "or", ", or", "or else")), "AND"))
            chunks.append((self.pick(rels[i]), "REL"))
            if self.r.random() < 0.5:
                c = self.pick(COLORS)
                chunks.append((self.color_word(c), c.upper()))
                kinds |= _product([c], list(SHAPES))
            else:
                shape = self.pick(SHAPES)
                chunks += [("a", "O"), (self.shape_word(shape, False), shape.upper())]
                kinds |= _product(list(COLORS), [shape])
        return chunks, kinds, None, True

    def phrase_list(self, n: int, joiners: tuple[str, ...] = JOINERS) -> tuple[list[Chunk], set]:
        """``n`` phrases joined by ``joiners`` (in a long list, mostly commas)."""
        chunks: list[Chunk] = []
        kinds: set = set()
        prev_shape, prev_colored = None, False
        inner = tuple(j for j in (",", ",", "and", ";", "plus") if j in joiners) or joiners
        for i in range(n):
            if i:
                last = i == n - 1
                j = (
                    self.pick(tuple(j for j in (", and", "and", "and") if j in joiners) or joiners)
                    if last and n > 2 and self.r.random() < 0.5
                    else self.pick(joiners if not (n > 2 and not last) else inner)
                )
                chunks.append((j, joiner_tag(j)))
                if j == ".":  # a new sentence: no ellipsis or "ones" across it
                    prev_shape, prev_colored = None, False
                if joiners is JOINERS and self.r.random() < 0.05:  # "..., and, yes, the"
                    comma = [(",", "AND")] if self.r.random() < 0.6 else []
                    chunks += [*comma, (self.pick(INTERJECTIONS), "O"), *comma]
            c, k, prev_shape, prev_colored = self.phrase(
                prev_shape, prev_colored, i == n - 1, plain=joiners is AND_ONLY
            )
            chunks += c
            kinds |= k
        return chunks, kinds

    def verb(self) -> list[Chunk]:
        v = self.pick(self.verbs)
        return [(v, "POS")]

    def frame(self, body: list[Chunk], verb: bool = True) -> list[Chunk]:
        pre = [(self.pick(self.framings), "O")]
        return pre + (self.verb() if verb else []) + body + [(self.pick(SUFFIXES), "O")]

    # ---------------------------------------------------------------- sentences
    def request(self) -> tuple[list[Chunk], set, str]:
        r = self.r
        n = self.pick((1, 1, 1, 2, 2, 2, 3, 3, 4, 5, 6))
        self.stops = True  # only in requests: in a negation a sentence end ends it
        body, kinds = self.phrase_list(n)
        self.stops = False
        if r.random() < 0.08:
            return self.listed()
        if r.random() < 0.12:  # a bare noun phrase: "RED BALLS!!!", "your job is the red balls"
            pre = [(self.pick(BARE_FRAMINGS), "O")] if r.random() < 0.3 else []
            end = [(self.pick((*SUFFIXES, "only", "only, please", "!!!")), "O")]
            return [*pre, *body, *(self.closer() if r.random() < 0.3 else end)], kinds, "request"
        if r.random() < 0.04:  # "Balls: red and green. Boxes: yellow."
            body, kinds = [], set()
            for i, shape in enumerate(r.sample(SHAPES, self.pick((1, 2, 2)))):
                cs = r.sample(COLORS, self.pick((1, 2, 2, 3)))
                if i:
                    body.append((self.pick((". ", "; ", ", ")), "AND"))
                noun = (self.shape_word(shape, True), shape.upper())
                body += [noun, (":", "REL"), *self.colors_chunks(cs)]
                kinds |= _product(cs, [shape])
            return self.frame(body, verb=r.random() < 0.4), kinds, "request"
        if r.random() < 0.03:  # "anything that is both red and a box"
            c, shape = self.pick(COLORS), self.pick(SHAPES)
            body = [(self.pick(ALL_THINGS[:2]), "THING"), (self.pick(("that is", "that's")), "REL"),
                    ("both", "O"), (self.color_word(c), c.upper()), ("and", "REL"), ("a", "O"),
                    (self.shape_word(shape, False), shape.upper())]  # fmt: skip
            return self.frame(body), {(c, shape)}, "request"
        if r.random() < 0.1:  # "don't forget the blue boxes", "don't leave any ... behind"
            verb = [(self.pick(DOUBLE_NEGATIVES), "POS")]
            if r.random() < 0.3:
                verb = [("don't leave", "POS")]
                body = [*body, ("behind", "O")]
            pre = [(self.pick(self.framings), "O")]
            return [*pre, *verb, *body, (self.pick(SUFFIXES), "O")], kinds, "double_negative"
        if r.random() < 0.05:  # "anything blue, collect it" / "i want the red balls collected"
            pre = [(self.pick(self.framings), "O")]
            if r.random() < 0.5:
                tail = [(self.pick((",", " -", ":", ";")), "AND"), *self.verb(),
                        (self.pick(PRONOUNS), "O")]  # fmt: skip
            else:
                pre = [(self.pick(("i want", "i need", "get", "have", "i'd like", "")), "O")]
                tail = [(self.pick(PARTICIPLES), "POS")]
            return [*pre, *body, *tail, (self.pick(SUFFIXES), "O")], kinds, "request"
        if r.random() < 0.08:  # "collect the red balls, and don't forget the blue boxes"
            more, extra = self.phrase_list(self.pick((1, 1, 2)))
            sep = (self.pick((" and", ", and", ",", ";", ". ", " but")), "AND")
            tail = [sep, (self.pick(DOUBLE_NEGATIVES), "POS"), *more]
            return self.frame(body + tail), kinds | extra, "double_negative"
        if r.random() < 0.1:
            return self.frame(body)[:-1] + self.closer(), kinds, "request"
        return self.frame(body), kinds, "request"

    def closer(self) -> list[Chunk]:
        """What ends a request and adds nothing: ". Nothing else." ", that's all"."""
        sep, words = self.pick(CLOSERS)
        if words.startswith("nothing else"):
            rest = [(words[len("nothing else") :], "O")]
            return [(sep, "AND"), ("nothing", "NEG"), ("else", "OTHER"), *rest]
        return [(sep, "O"), (words, "O")]

    def listed(self) -> tuple[list[Chunk], set, str]:
        """A numbered or bulleted list, maybe announced with its length: "Team: 1. blue
        balls 2. yellow boxes", "Six things: red balls, red boxes, ..."."""
        r = self.r
        n = self.pick((2, 3, 3, 4, 5, 6))
        if r.random() < 0.4:  # "six things: red balls, blue boxes and green balls"
            items = [self._shape_phrase(colour=True) for _ in range(n)]
            kinds = set().union(*(k for _, k, _ in items))
            count = self.pick((NUMBER_WORDS[n], str(n), "these", "the following", "some"))
            noun = self.pick(LIST_NOUNS)
            intro = [(count, "O"), (noun, "THING" if noun in lx.THING_WORDS else "O"),
                     (":", "REL")]  # fmt: skip
            body: list[Chunk] = []
            for i, (chunks, *_) in enumerate(items):
                if i:
                    j = self.pick((",", ", and", "and")) if i == n - 1 else ","
                    body.append((j, "AND"))
                body += chunks
            return self.frame([*intro, *body], verb=r.random() < 0.3), kinds, "list"
        items = [self.phrase(None, False, i == n - 1) for i in range(n)]
        kinds = set().union(*(k for _, k, *_ in items))
        marks = self.pick(((".",), (")",), ("-",), ("*",), ("•",)))
        body = []
        for i, (chunks, *_) in enumerate(items):
            if marks[0] in ".)":
                body += [(str(i + 1), "O"), (marks[0], "AND")]
            else:
                body.append((marks[0], "AND"))
            body += chunks
        intro = (self.pick(("team:", "targets:", "today:", "")), "O")
        verb = [*self.verb(), (":", "O")] if r.random() < 0.3 else []
        return [intro, *verb, *body, (self.pick(SUFFIXES[:5]), "O")], kinds, "list"

    def everything_else(self) -> tuple[list[Chunk], set, str]:
        """ "leave X, take everything else" / "collect X and ignore the rest"."""
        r = self.r
        items, named = self.phrase_list(self.pick((1, 1, 2)), JOINERS[:-1])
        rest = self.pick((("everything", "else"), ("anything", "else"), ("the", "rest"),
                          ("all the", "rest"), ("the", "others"), ("all", "others"),
                          ("whatever is", "left"), ("all the", "remainder")))  # fmt: skip
        other = [(rest[0], "OTHER" if rest[0] in ("everything", "anything") else "O"),
                 (rest[1], "OTHER")]  # fmt: skip
        sep = (self.pick((" and", ",", ";", ". ", " but", " and then")), "AND")
        frame = (self.pick(self.framings), "O")
        if r.random() < 0.5:  # not these: all the others
            verb = self.pick(NEG_IGNORE)
            if r.random() < 0.25:  # "no red, no green - collect the rest"
                items, named = [], set()
                for i in range(self.pick((1, 2, 2, 3))):
                    if i:
                        items.append((self.pick((",", ", and", ";", "and")), "AND"))
                    phrase, kinds, *_ = self.phrase(None, False)
                    no = self.pick(("no", "no", "nothing", "none of the"))
                    items += [(no, "NEG"), *[c for c in phrase if c[0] not in DETERMINERS]]
                    named |= kinds
                lead: list[Chunk] = []
            else:
                lead = neg_chunks(verb)
                if verb == "leave" and r.random() < 0.5:
                    items = [*items, ("alone", "O")]
            sep = (self.pick((" and", ",", ";", ". ", " but", " and then", " -")), "AND")
            verb = self.verb()
            if sep[0] == ". " and r.random() < 0.4:  # "Nothing red. Everything else, yes."
                verb, other = [], [*other, (self.pick((", yes", "", ", please", " is fine")), "O")]
            chunks = [frame, *lead, *items, sep, *verb, *other]
            return [*chunks, (self.pick(SUFFIXES), "O")], set(KINDS) - named, "exclusion"
        chunks = [frame, *self.verb(), *items, sep, *neg_chunks(self.pick(NEG_IGNORE)), *other]
        return [*chunks, (self.pick(SUFFIXES), "O")], named, "exclusion"

    def plain_phrase(self, last: bool = True) -> tuple[list[Chunk], set]:
        """A phrase without a comma in it (an exclusion after it takes from all of it)."""
        chunks, kinds, *_ = self.phrase(None, False, last, plain=True)
        return chunks, kinds

    def excluded(self) -> tuple[list[Chunk], set, bool]:
        """What an exclusion takes away: (chunks from its EXC word on, kinds, relative)."""
        r = self.r
        form = r.random()
        if form < 0.25:  # "... that isn't red", "... which aren't balls", "... that's neither"
            lead = (self.pick(("that", "which", "that", "which")), "REL")
            if r.random() < 0.15:
                cs = r.sample(COLORS, 2)
                lead = (self.pick(("that's", "that is", "which are")), "REL")
                first = [
                    ("neither", "EXC"),
                    (self.color_word(cs[0]), cs[0].upper()),
                    ("nor", "AND"),
                ]
                if r.random() < 0.4:  # "neither red nor a ball"
                    shape = self.pick(SHAPES)
                    chunks = [
                        lead,
                        *first,
                        ("a", "O"),
                        (self.shape_word(shape, False), shape.upper()),
                    ]
                    return (
                        chunks,
                        _product(cs[:1], list(SHAPES)) | _product(list(COLORS), [shape]),
                        True,
                    )
                chunks = [lead, *first, (self.color_word(cs[1]), cs[1].upper())]
                return chunks, _product(cs, list(SHAPES)), True
            neg = (self.pick(REL_NEGATIONS), "EXC")
            if r.random() < 0.6:
                cs = r.sample(COLORS, 1 + int(r.random() < 0.25))
                return [lead, neg, *self.colors_chunks(cs)], _product(cs, list(SHAPES)), True
            shape = self.pick(SHAPES)
            plural = r.random() < 0.5
            noun = (self.shape_word(shape, plural), shape.upper())
            art = [] if plural else [("a", "O")]
            return [lead, neg, *art, noun], _product(list(COLORS), [shape]), True
        word = (self.pick(EXC_BEFORE), "EXC")
        if form < 0.5:  # "... except the green ones": that colour, any shape
            cs = r.sample(COLORS, 1 + int(r.random() < 0.2))
            the = [("the", "O")] if r.random() < 0.7 else []
            one = "one" if len(cs) == 1 and r.random() < 0.3 else "ones"  # "the red one"
            ones = [(one, "ONES")] if the or r.random() < 0.5 else []
            return [word, *the, *self.colors_chunks(cs), *ones], _product(cs, list(SHAPES)), False
        chunks, kinds = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
        return [word, *chunks], kinds, False

    def scoped(self) -> tuple[list[Chunk], set, str]:
        """Exclusions that take from one phrase of a list: "all balls except green and all
        boxes except blue", "the boxes that aren't red, plus the red balls"."""
        r = self.r
        if r.random() < 0.15:  # inside a negation: "ignore all the balls except the red ones"
            phrase, kinds = self.plain_phrase()
            excl, taken, _ = self.excluded()
            while not kinds - taken:
                excl, taken, _ = self.excluded()
            chunks = [(self.pick(self.framings), "O"), *neg_chunks(self.pick(NEG_IGNORE)),
                      *phrase, *excl, (self.pick(SUFFIXES), "O")]  # fmt: skip
            return chunks, set(KINDS) - (kinds - taken), "scoped_exclusion"
        n = self.pick((1, 2, 2, 2, 3))
        with_exclusion = [r.random() < 0.7 for _ in range(n)]
        with_exclusion[-1] = with_exclusion[-1] or not any(with_exclusion)
        body: list[Chunk] = []
        kinds: set = set()
        said: set = set()  # what the phrases so far name, before their exclusions
        added = False  # the last phrase was added after an exclusion: it is still in it
        for i, has_exclusion in enumerate(with_exclusion):
            last = i == n - 1
            phrase, named = self.plain_phrase(last)
            if i:
                prev_exclusion, added = with_exclusion[i - 1] or added, False
                ends = next(t for _, t in reversed(body) if t != "O") in lx.COLOR_TAGS
                starts = _first_tag(phrase) in lx.COLOR_TAGS
                noun = _first_tag(phrase) in (*lx.SHAPE_TAGS, "THING")
                if (prev_exclusion and not has_exclusion and not named & said
                        and (noun or not ends) and r.random() < 0.3):  # fmt: skip
                    # "all the balls except the red one, and the blue boxes": what the
                    # exclusion cannot take from is added
                    body.append((self.pick((", and", ",", ", and", "; and")), "AND"))
                    added = True
                elif prev_exclusion and (not has_exclusion or (ends and starts)):
                    # the joiner must end the exclusion ("except red, plus green balls")
                    j = self.pick((*PLUS_JOINERS, ". ", ", and then", "; then"))
                    body.append((j, joiner_tag(j)))
                    if j in (". ", ", and then", "; then") or r.random() < 0.3:
                        body += self.verb()
                else:  # a comma (or a PLUS) keeps the exclusion after it off this phrase
                    j = self.pick((", and", ",", ";", ", plus", "plus", "as well as", ". "))
                    if prev_exclusion:
                        j = self.pick((j, "and", "and"))
                    while (j == "and" and any(t == "AND" for _, t in phrase)) or (
                        prev_exclusion and ends and _first_tag(phrase) in lx.COLOR_TAGS
                    ):
                        # "... and green & yellow boxes except ...": where the next phrase
                        # starts would be a guess
                        phrase, named = self.plain_phrase(last)
                    body.append((j, joiner_tag(j)))
                    if j == ". ":
                        body += self.verb()
            taken: set = set()
            excl: list[Chunk] = []
            while has_exclusion and not named & taken:  # an exclusion takes something
                excl, taken, _ = self.excluded()
            body += phrase + excl
            kinds |= named - taken
            said |= named
        return self.frame(body, verb=r.random() < 0.85), kinds, "scoped_exclusion"

    def _shape_phrase(self, colour: bool) -> tuple[list[Chunk], set, str]:
        """ "the balls" / "the red boxes": (chunks, kinds, shape)."""
        shape = self.pick(SHAPES)
        cs = [self.pick(COLORS)] if colour else list(COLORS)
        chunks = [(self.pick(("the", "all the", "")), "O")]
        if colour:
            chunks.append((self.color_word(cs[0]), cs[0].upper()))
        chunks.append((self.shape_word(shape, True), shape.upper()))
        return chunks, _product(cs, [shape]), shape

    def negation_more(self) -> tuple[list[Chunk], set, str]:
        """Negations that correct, come after what they negate, or range over one noun:
        "not the red balls, the blue ones", "the rest can stay; just fetch the green boxes",
        "leave the yellow boxes alone and take the other boxes", "no skipping the blue
        boxes", "collect the balls, don't leave out the yellow ones"."""
        r = self.r
        frame = (self.pick(self.framings), "O")
        end = (self.pick(SUFFIXES), "O")
        form = r.random()
        if form < 0.2:  # a correction: "not X, Y"; "it's not X I want, it's Y"
            wanted = unwanted = set(KINDS)
            while wanted & unwanted:  # "not the boxes, the red boxes" says nothing clear
                neg, unwanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
                pos, wanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
            if r.random() < 0.2:  # "skip the balls, it's just boxes today"
                sep = (self.pick((",", ";", " -")), "AND")
                just = (self.pick(("just", "only")), "O")
                when = (self.pick(("today", "this time", "")), "O")
                body = [*neg_chunks(self.pick(NEG_IGNORE)), *neg, sep, ("it's", "POS"), just,
                        *pos, when]  # fmt: skip
            elif r.random() < 0.4:
                want = self.pick(("i want", "we need", "i'm after", "you should get", "i need"))
                body = [("it's", "O"), ("not", "NEG"), *neg, (want, "O"), (",", "AND"),
                        ("it's", "POS"), *pos]  # fmt: skip
            else:
                sep = self.pick((",", " -", ";", ", i mean", ", only", ", just", " - just"))
                lead = self.pick(("not", "not", "none of", "no", "nothing"))
                if lead == "nothing":  # "nothing red, just the blue balls"
                    c = self.pick(COLORS)
                    neg, unwanted = [(self.color_word(c), c.upper())], _product([c], SHAPES)
                    if wanted & unwanted:
                        return self.negation_more()
                body = [(lead, "NEG"), *neg, (sep, "POS"), *pos]
            return [frame, *body, end], wanted, "correction"
        if form < 0.45:  # postposed: "X can stay; just fetch Y", "get Y. everything else stays"
            words = list(self.pick(POSTPOSED_NEGATIONS))
            pos, wanted = self.phrase_list(self.pick((1, 1, 2)))
            if r.random() < 0.45:
                neg = [(self.pick(("everything", "anything")), "THING"), ("else", "OTHER")]
                if r.random() < 0.5:
                    neg = [(self.pick(("the", "all the")), "O"), ("rest", "OTHER")]
                    if r.random() < 0.5:
                        neg += [("of the", "O"), (self.pick(THINGS[:3]), "THING")]
                unwanted: set = set(KINDS) - wanted
                first = False
            else:
                neg, unwanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
                first = r.random() < 0.5
            sep = self.pick((". ", "; ", ", ", " - "))
            if first:  # "X can stay; just fetch Y"
                body = [*neg, *words, (sep, "AND"), (self.pick(("just", "only", "")), "O"),
                        *self.verb(), *pos]  # fmt: skip
            else:  # "get Y. everything else stays"
                body = [*self.verb(), *pos, (sep, "AND"), *neg, *words]
            kinds = wanted - unwanted if first or unwanted != set(KINDS) - wanted else wanted
            return [frame, *body, end], kinds, "postposed_negation"
        if form < 0.65:  # "leave the yellow boxes alone and take all the other boxes"
            neg, unwanted, shape = self._shape_phrase(colour=True)
            plural = r.random() < 0.7  # "all the other boxes", "every other box"
            det = self.pick(("all the", "the", "", "any") if plural else ("every", "each"))
            other = [(det, "O"), ("other", "OTHER"),
                     (self.shape_word(shape, plural), shape.upper())]  # fmt: skip
            if r.random() < 0.3:
                noun = (self.shape_word(shape, True), shape.upper())
                other = [(self.pick(("the", "all the")), "O"), ("rest", "OTHER"), ("of the", "O"),
                         noun]  # fmt: skip
            sep = (self.pick((" and", ",", ";", ". ", " but")), "AND")
            scope = _product(list(COLORS), [shape])
            if r.random() < 0.5:
                alone = [("alone", "O")] if r.random() < 0.4 else []
                body = [*neg_chunks(self.pick(NEG_IGNORE)), *neg, *alone, sep, *self.verb(),
                        *other]  # fmt: skip
                return [frame, *body, end], scope - unwanted, "exclusion"
            body = [*self.verb(), *neg, sep, *neg_chunks(self.pick(NEG_IGNORE)), *other]
            return [frame, *body, end], unwanted, "exclusion"
        if form < 0.85:  # double negatives: "no skipping X", "leave nothing red behind"
            pos, wanted = self.phrase_list(self.pick((1, 1, 2)))
            if r.random() < 0.35:
                c = self.pick(COLORS)
                body = [
                    (self.pick(("leave nothing", "leave none of the")), "POS"),
                    (self.color_word(c), c.upper()),
                    (self.pick(("behind", "")), "O"),
                ]
                if body[0][0] == "leave none of the":
                    body.insert(2, (self.pick(("objects", "things", "stuff")), "THING"))
                wanted = _product([c], list(SHAPES))
            else:
                lead = self.pick(("no skipping", "you can't skip", "can't skip", "cannot skip",
                                  "you cannot skip", "no leaving out", "don't you dare skip",
                                  "make sure you don't miss", "don't leave out"))  # fmt: skip
                body = [(lead, "POS"), *pos]
            if r.random() < 0.3:
                nothing_else = [
                    ("don't", "NEG"),
                    (self.pick(("pick up", "take", "grab")), "POS"),
                    (self.pick(("anything", "everything")), "THING"),
                    ("else", "OTHER"),
                ]
                body += [(self.pick((", and", ";", ".")), "AND"), *nothing_else]  # fmt: skip
            return [frame, *body, end], wanted, "double_negative"
        # "ones" across parts: "collect the balls, don't leave out the yellow ones"
        first, kinds, shape = self._shape_phrase(colour=r.random() < 0.5)
        c = self.pick(COLORS)
        lead = self.pick((", and", ",", ";", ". ", " and"))
        double = [(self.pick(DOUBLE_NEGATIVES), "POS")]
        if r.random() < 0.3:
            double = [("when you", "O"), *self.verb()]
            body = [*double, *first, (",", "AND"), (self.pick(DOUBLE_NEGATIVES), "POS"),
                    ("the", "O"), (self.color_word(c), c.upper()), ("ones", "ONES")]  # fmt: skip
        else:
            body = [*self.verb(), *first, (lead, "AND"), *double, ("the", "O"),
                    (self.color_word(c), c.upper()), ("ones", "ONES")]  # fmt: skip
        return [frame, *body, end], kinds | {(c, shape)}, "double_negative"

    def exclusion(self) -> tuple[list[Chunk], set, str]:
        r = self.r
        if r.random() < 0.25:
            return self.negation_more()
        if r.random() < 0.15:
            return self.everything_else()
        if r.random() < 0.35:
            return self.scoped()
        form = r.random()
        neg, unwanted = self.phrase_list(self.pick((1, 1, 2, 2, 3)), JOINERS[:-1])
        if form < 0.35:  # everything except X
            base = [(self.pick(ALL_THINGS), "THING")]
            wanted = set(KINDS)
            if r.random() < 0.4:
                base, wanted = self.plain_phrase()
            neg, unwanted = self.phrase_list(self.pick((1, 1, 2, 2, 3)), AND_ONLY)
            body = [*base, (self.pick(EXC_BEFORE), "EXC"), *neg]
            chunks = self.frame(body, verb=r.random() < 0.7)
        elif form < 0.6:  # ignore X and collect Y
            pos, wanted = self.phrase_list(self.pick((1, 1, 2)))
            sep = self.pick((" and", ",", ";", ". ", " and then", " but", " - just"))
            lead = neg_chunks(self.pick(NEG_IGNORE))
            if r.random() < 0.15:  # "None of the yellow stuff. Just the blue boxes."
                lead = [(self.pick(("none of", "none of the", "no", "nothing")), "NEG")]
            verb = self.verb()
            if sep == ". " and r.random() < 0.4:
                verb = [(self.pick(("just", "only", "")), "O")]
            chunks = [
                (self.pick(self.framings), "O"),
                *lead,
                *neg,
                (sep, "AND"),
                *verb,
                *pos,
                (self.pick(SUFFIXES), "O"),
            ]
            if r.random() < 0.3:  # collect Y, ignore X
                chunks = [
                    (self.pick(self.framings), "O"),
                    *self.verb(),
                    *pos,
                    (sep, "AND"),
                    *neg_chunks(self.pick(NEG_IGNORE)),
                    *neg,
                ]
        elif form < 0.75:  # collect Y but not X
            pos, wanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
            neg, unwanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
            mid = self.pick(("but not", ", not", "and not", "but no", ", but not", "not"))
            if mid == "and not":
                words = [("and", "AND"), ("not", "NEG")]
            elif mid.startswith(","):
                words = [(",", "AND"), (mid[2:], "EXC")]
            else:
                words = [(mid, "EXC")]
            chunks = self.frame([*pos, *words, *neg])
        elif form < 0.87:  # not X (alone): everything else
            lead = self.pick(
                (
                    "not",
                    "anything but",
                    "everything but",
                    "all but",
                    "no",
                    "everything except",
                    "anything except",
                    "all except",
                )
            )
            tag = "NEG" if lead in ("not", "no") else None
            if tag:  # no comma: "not the red balls, the blue ones" is a correction
                neg, unwanted = self.phrase_list(self.pick((1, 1, 2, 2, 3)), AND_ONLY)
                chunks = [(self.pick(self.framings), "O"), (lead, "NEG"), *neg]
            else:
                first, rest = lead.split(" ", 1)
                neg, unwanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
                chunks = [
                    (self.pick(self.framings), "O"),
                    *(self.verb() if r.random() < 0.5 else []),
                    (first, "THING"),
                    (rest, "EXC"),
                    *neg,
                ]
            wanted = set(KINDS)
        else:  # not X but Y / Y, not X / everything that is not X
            pos, wanted = self.phrase_list(1)
            if r.random() < 0.5:
                chunks = self.frame(
                    [("not", "NEG"), *neg, (self.pick((", but", "but", "- instead")), "POS"), *pos]
                )
            else:
                thing = self.pick(("everything", "anything", "all objects", "the things"))
                lead, negation = self.pick(
                    (
                        ("that", "is not"),
                        ("that", "isn't"),
                        ("which", "is not"),
                        ("that", "aren't"),
                        ("which", "aren't"),
                        ("that", "are not"),
                    )
                )
                cs = r.sample(COLORS, 1 + int(r.random() < 0.3))
                chunks = self.frame(
                    [(thing, "THING"), (lead, "REL"), (negation, "EXC"), *self.colors_chunks(cs)]
                )
                unwanted = _product(cs, list(SHAPES))
                wanted = set(KINDS)
        kinds = wanted - unwanted
        return chunks, kinds, "exclusion"

    def refusal(self) -> tuple[list[Chunk], str]:
        r = self.r
        form = r.random()
        if form < 0.14:
            return [(self.pick(CHITCHAT), "O")], "chitchat"
        if form < 0.26:
            return [
                (self.pick(self.framings), "O"),
                (self.pick(MOTION), "O"),
                (self.pick(SUFFIXES), "O"),
            ], "motion"
        if form < 0.38:
            q, tail = self.pick(QUESTIONS)
            body, _ = self.phrase_list(self.pick((1, 1, 2)))
            return [(q, "Q"), *body, (tail, "O")], "question"
        if form < 0.46:
            return [(self.pick(FOREIGN), "UNK")], "foreign"
        if form < 0.62:  # an out-of-world colour or shape in an otherwise good request
            chunks, _, _ = self.request()
            spots = [i for i, (_, t) in enumerate(chunks) if t in lx.COLOR_TAGS + lx.SHAPE_TAGS]
            if not spots:
                return [
                    (self.pick(("collect the", "grab the")), "POS"),
                    (self.pick(lx.UNKNOWN_SHAPES), "UNK_SHAPE"),
                ], "unknown_shape"
            i = self.pick(spots)
            if chunks[i][1] in lx.COLOR_TAGS:
                chunks[i] = (self.pick(lx.UNKNOWN_COLORS), "UNK_COLOR")
                return chunks, "unknown_color"
            chunks[i] = (self.pick(lx.UNKNOWN_SHAPES), "UNK_SHAPE")
            return chunks, "unknown_shape"
        if form < 0.66:  # a count: "pick up three red balls" (this world collects kinds)
            shape = self.pick(SHAPES)
            body = [(self.pick(COUNTS), "UNK"), (self.pick(("", "", "of the", "of those")), "O"),
                    *self.colors_chunks(r.sample(COLORS, self.pick((1, 1, 2)))),
                    (self.shape_word(shape, True), shape.upper())]  # fmt: skip
            return [(self.pick(self.framings), "O"), *self.verb(), *body,
                    (self.pick(SUFFIXES), "O")], "count"  # fmt: skip
        if form < 0.74:  # another action on objects
            body, _ = self.phrase_list(self.pick((1, 1, 2)))
            return [
                (self.pick(self.framings), "O"),
                (self.pick(OTHER_ACTIONS), "UNK"),
                *body,
                (self.pick(SUFFIXES), "O"),
            ], "other_action"
        if form < 0.88:  # partly understood: a good request and something else
            chunks, _, _ = self.request()
            tail = self.pick(UNK_TAILS).split(" ")
            words = [
                (w, "UNK" if w not in ("the", "a", "me", "your", "off", "on") else "O")
                for w in tail
            ]
            return [*chunks, (self.pick(("and", ", then", "and then")), "AND"), *words], "partial"
        # nothing left to collect
        lead = self.pick(("don't pick up", "do not collect", "ignore", "don't collect", "skip"))
        obj = self.pick(("anything", "everything", "any of them", "all objects"))
        tag = "O" if obj == "any of them" else "THING"
        if obj == "any of them":
            return [*neg_chunks(lead), ("any of", "O"), ("them", "O")], "nothing_left"
        return [(self.pick(self.framings), "O"), *neg_chunks(lead), (obj, tag)], "nothing_left"


def _first_tag(chunks: list[Chunk]) -> str:
    return next((t for text, t in chunks if t != "O" and lx.words(text)), "")


def _product(cs, shapes) -> set[tuple[str, str]]:
    return {(c, s) for c in cs for s in shapes}


# ---------------------------------------------------------------- noise
_TYPO_TAGS = (*lx.COLOR_TAGS, *lx.SHAPE_TAGS, "THING", "NEG", "EXC", "POS")


def _typo(word: str, r: random.Random) -> str:
    if len(word) < 4 or not word.isalpha():
        return word
    i = r.randrange(1, len(word) - 1)
    op = r.random()
    if op < 0.3:
        return word[:i] + word[i + 1 :]
    if op < 0.55:
        return word[:i] + word[i + 1] + word[i] + word[i + 2 :]
    if op < 0.8:
        return word[:i] + r.choice("abcdefghijklmnopqrstuvwxyz") + word[i + 1 :]
    return word[:i] + word[i] + word[i:]


def _render(chunks: list[Chunk], r: random.Random) -> tuple[str, list[str], list[str]]:
    """Chunks -> (text, words, tags) with casing, punctuation and typo noise."""
    typo_rate = r.choice((0.0, 0.0, 0.05, 0.1, 0.25))
    hyphen = r.random() < 0.08
    texting = r.random() < 0.03  # "pick up da boxs dat r navy"
    pauses = r.random() < 0.02  # "collect...the...blue...boxes..."
    pieces: list[str] = []
    ws: list[str] = []
    tags: list[str] = []
    for text, tag in chunks:
        chunk_words = lx.words(text)
        for k, w in enumerate(chunk_words):
            if tag in _TYPO_TAGS and r.random() < typo_rate:
                typo = _typo(w, r)
                if tag == "POS" or lx.typo_class(typo) == tag:
                    w = typo
            elif tag == "O" and r.random() < typo_rate / 2 and len(w) >= 3:
                typo = _typo(w, r) if len(w) > 3 else w[1] + w[0] + w[2:]  # "teh"
                if lx.typo_class(typo) == "FILLER":
                    w = typo
            if ws and hyphen and tag in lx.SHAPE_TAGS and tags[-1] in lx.COLOR_TAGS:
                pieces.append("-")
                ws.append("-")
                tags.append("O")
            w = TEXTING.get(w, w) if texting else w
            if pieces and pieces[-1] == "..." and not w[0].isalnum():
                del pieces[-1], ws[-1], tags[-1]  # a pause before a mark: one of them
            pieces.append(w)
            ws.append(w)
            tags.append(tag)
            if pauses and k == len(chunk_words) - 1 and w[0].isalnum() and r.random() < 0.7:
                pieces.append("...")
                ws.append("\u2026")
                tags.append("O")
    text = ""
    for p in pieces:
        if not text or p == "-" or text.endswith("-") or (not p[0].isalnum() and p not in "&+/("):
            text += p
        else:
            text += " " + p
    case = r.random()
    if case < 0.12:
        text = text.upper()
    elif case < 0.5:
        text = text[:1].upper() + text[1:]
    if r.random() < 0.1:
        text = text.replace(", ", ",")
    return text, ws, tags


def generate(
    n: int, seed: int = 0, split: str = "train", refuse_share: float = 0.25
) -> list[Example]:
    """``n`` examples of ``split`` ("train" or "heldout"); deterministic per seed."""
    if split not in ("train", "heldout"):
        raise ValueError(f"split must be 'train' or 'heldout', got {split!r}")
    r = random.Random(f"{split}-{seed}")
    g = _Gen(r, split)
    out: list[Example] = []
    seen: set[str] = set()
    tries = 0
    while len(out) < n:
        tries += 1
        if tries > 50 * n:
            raise RuntimeError("the corpus generator cannot find enough distinct sentences")
        u = r.random()
        if u < refuse_share:
            chunks, category = g.refusal()
            kinds = None
        else:
            chunks, kinds, category = g.exclusion() if u < refuse_share + 0.25 else g.request()
            if not kinds:
                kinds, category = None, "nothing_left"
        text, ws, tags = _render(chunks, r)
        if not ws or text in seen:
            continue
        if kinds is not None and split == "train" and set(kinds) >= HELDOUT_COMBINATION:
            continue
        got = compose(ws, tags)
        want_refused = kinds is None
        if got.refused != want_refused or (not want_refused and got.kinds != kinds):
            raise AssertionError(
                f"corpus and composer disagree on {text!r}: {ws} {tags} -> "
                f"{got}, generated {sorted(kinds or [])} ({category}) from {chunks}"
            )
        seen.add(text)
        out.append(
            Example(
                text, tuple(ws), tuple(tags), None if kinds is None else frozenset(kinds), category
            )
        )
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--split", default="train", choices=("train", "heldout"))
    a = ap.parse_args(argv)
    for ex in generate(a.n, a.seed, a.split):
        want = "REFUSE" if ex.kinds is None else sorted(ex.kinds)
        print(f"{ex.category:13s} {ex.text!r} -> {want}")
        print(
            "              " + " ".join(f"{w}/{t}" for w, t in zip(ex.words, ex.tags, strict=True))
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
