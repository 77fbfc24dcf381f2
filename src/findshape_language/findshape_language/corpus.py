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
from .compose import KINDS, SHARING_JOINERS, compose

Chunk = tuple[str, str]  # (text, tag of each of its words)

HELDOUT_COLOR_WORDS = {"red": ("carmine",), "blue": ("ultramarine",), "green": ("viridian",),
                       "yellow": ("saffron",)}  # fmt: skip
HELDOUT_SHAPE_WORDS = {"ball": ("spheroid", "spheroids"), "box": ("coffer", "coffers")}
HELDOUT_VERBS = ("procure", "get hold of", "pocket", "go pick up")
HELDOUT_FRAMINGS = ("mission objective:", "new orders, robots:", "listen up crew,")
HELDOUT_COMBINATION = {("green", "box"), ("yellow", "ball")}
COLOUR_COMPOUNDS = {  # what comes before a colour and a hyphen: "lime-green"
    "red": ("blood", "cherry", "bright", "ruby", "fire-engine"),
    "blue": ("sky", "navy", "baby", "royal", "ocean"),
    "green": ("lime", "forest", "emerald", "grass", "olive"),
    "yellow": ("lemon", "golden", "sunshine", "mustard", "canary"),
}  # fmt: skip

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
    "have the fleet", "get the robots to", "tell the team to", "let the agents",
    # questions that are requests: "Can someone grab the green boxes?"
    "can someone", "could someone", "can somebody", "could somebody", "can anyone",
    "could anyone", "would someone", "someone please", "somebody, please",
    "is it possible to", "would it be possible to", "any chance you could",
    "do you think you could", "sorry to bother you, but could someone", "will someone",
    "could one of you", "can one of you", "would you be able to", "are you able to",
    "everyone, start", "can we", "could we", "we should",
    # asides and non-native forms: "you know what, just get ...", "please you take ..."
    "you know what,", "you know what, just", "look,", "listen,", "honestly,", "ugh,",
    "please you", "you please", "you must",
    "let's have someone", "have someone", "can we have someone", "could we have the fleet",
    "is it possible to have the fleet", "i'd like to have someone", "let's have the fleet",
    "do me a favour and", "do me a favor and", "be a dear and", "all bots,", "hey bots,",
    "delegating to all bots:", "attention all bots:", "bots,", "sweep the area and",
    "search the area and", "patrol the zone and", "scour the place and",
)  # fmt: skip
# Bare noun phrases after these say what to collect: "Squad, your job is the blue balls."
BARE_FRAMINGS = ("your job is", "your task is", "squad, your job is", "the targets are",
                 "today it's", "priority:", "targets:", "focus:", "mission:", "we want",
                 "your mission is", "the goal is", "i'm after", "today's pickups are",
                 "the pickups are", "we need these picked up:", "i said", "like i said,",
                 "as i said,", "i told you,", "i said it before:")  # fmt: skip
# What a request may end with that adds nothing: "Nothing else." "That's all."
CLOSERS = ((". ", "nothing else"), (", ", "nothing else"), (". ", "nothing else needed"),
           (". ", "nothing more"), (". ", "only those"), (". ", "that's all"),
           (", ", "that's all"), (". ", "that's it"), (" and ", "that's it"),
           (". ", "just those"), (", ", "nothing else, thanks"), (", ", "that's the whole job"),
           (". ", "that's the whole list"), ("\n", "that's the whole list i think"),
           (". ", "that's the lot"), (", ", "that's everything"),
           (", that's it, ", "that's the whole job tonight"), (", ", "nothing fancy"),
           (". ", "nothing fancy"), (", ", "nothing special"),
           (", ", "nothing else fancy"))  # fmt: skip
INTERJECTIONS = ("yes", "um", "uh", "like", "ok", "well", "yeah", "oh", "hmm", "erm")
# What people say while they remember the next item: "..., and, um, what else, oh right, the"
LISTING_ASIDES = ("what else", "what else, oh right", "um, what else", "let me think",
                  "let me see", "oh right", "i think", "i guess", "if i remember right",
                  "and, oh yes", "what was it, oh yeah")  # fmt: skip
COUNTS = ("two", "three", "four", "five", "six", "seven", "eight", "ten", "twelve", "2", "3",
          "4", "5", "6", "10", "a couple of", "a few", "several", "a dozen", "half of the",
          "three of the", "two of the", "at least two", "exactly three", "only two",
          "no more than three", "one or two", "a pair of", "20", "some of the", "some of those",
          "most of the", "a handful of", "a few of the")  # fmt: skip
NUMBER_WORDS = ("", "one", "two", "three", "four", "five", "six", "seven", "eight")
LIST_NOUNS = ("things", "items", "things", "objects")
LIST_NUMBERS = ("1", "2", "3", "4", "5", "6")
LIST_LETTERS = ("a", "b", "c", "d", "e", "f")
LIST_ROMAN = ("i", "ii", "iii", "iv", "v", "vi")
TEXTING = {"the": "da", "that": "dat", "are": "r", "you": "u", "them": "dem",
           "those": "dem", "please": "pls", "your": "ur", "this": "dis", "these": "dese",
           "thanks": "thx", "they": "dey", "okay": "k", "and": "n", "can": "cn",
           "could": "cud", "grab": "grb", "red": "rd", "box": "bx", "boxes": "bxs",
           "green": "grn", "balls": "blls"}  # fmt: skip
SUFFIXES = (
    "", "", "", "", "", "please", "thanks", "asap", "now", "for me", "thank you!",
    ", no exceptions", ", without exception", ". no exceptions.",
    "quickly", "as fast as you can", "on the map", "in the grid", "you can find", "too",
    "only", "please and thank you", ", thanks", "!", "!!!", ".", "?", "right now",
    "when you can", "if you see them", "on the field", "in whatever order", "in any order",
    "one by one", "in any order you like", "when you're ready", ", in whatever order",
    "off the floor", "off the ground", "from the floor", "lying around", "all over the place",
    ", every last one of them", ", every single one", "i guess", ", i guess",
)  # fmt: skip
PARTICIPLES = ("collected", "picked up", "gathered", "grabbed", "fetched", "retrieved",
               "brought back", "rounded up", "cleared", "brought in", "loaded", "loaded up",
               "hauled in", "cleared away", "taken care of")  # fmt: skip
PRONOUNS = ("it", "them", "those", "all of them", "these", "em")
TRAIN_VERBS = (
    *(v for v in lx.VERB_PHRASES if v not in ("want", "need", "like", "pick")),
    "get me", "bring me", "fetch me", "find me", "grab me", "collect for me", "bring us",
    "i need", "i want", "we need", "i'd like", "focus on", "i need you to get",
    "do collect", "do pick up", "do grab", "do get", "let's do", "then do", "now do",
)  # fmt: skip
DETERMINERS = (
    "", "", "the", "the", "all the", "all", "every", "each", "any", "some", "all of the",
    "those", "both", "every single", "each of the", "any of the", "them",
    "every kind of", "all kinds of", "both kinds of", "each kind of", "every type of",
    "both types of", "all types of", "every sort of", "all sorts of",
)  # fmt: skip
JOINERS = (
    "and", "and", "and", ",", ", and", "or", "plus", "as well as", "&", "along with", ";",
    "and also", "and then", "+", "/", "together with", ", also", "then", "n", ".",
)  # fmt: skip
AND_ONLY = ("and", "and", "or", "&", "and", "or")  # inside an exclusion: no joiner that ends it
PLUS_JOINERS = ("plus", ", plus", "as well as", ", as well as", "and also", ", and also",
                "along with", "together with", ", also", ", on top of that,",
                "and, on top of that,")  # fmt: skip

# What operators say around a request that changes nothing: when, where, why, how politely.
CONTEXT_LEADS = (
    "before end of shift,", "when you've got a minute,", "when you get a chance,",
    "by the end of the day,", "before lunch,", "first thing this morning,", "for this run,",
    "on this run,", "this afternoon,", "for today's run,", "over at the depot,",
    "down in the warehouse,", "out on the floor,", "while you're out there,", "if possible,",
    "when you're free,", "as soon as you can,", "no rush, but", "when you have a sec,",
    "for the next round,", "at the loading dock,", "on your way back,", "for the customer,",
    "for inventory,", "for the audit,", "once you're charged,", "in this session,",
    "whatever else happens,", "before we wrap up,", "before we wrap up for the day,",
    "no matter what,", "first and foremost,", "i'm new here, my supervisor said you pick stuff up.",
    "they told me you pick things up.", "i hear you collect stuff,", "i'm told you can help,",
    "the client's coming at five, so", "we've got a truck coming at five so",
    "okay, end of day.", "right, last job of the day:", "one more thing before you go:",
    "status is green, proceed:", "status green.", "green light, go:", "we have a green light,",
    "code red:", "all clear,", "code yellow, people:", "status is green.",
)  # fmt: skip
CONTEXT_TAILS = (
    "before end of shift", "before the end of the shift", "by noon", "before lunch",
    "for this run", "for the next delivery", "at the depot", "for the warehouse",
    "for inventory", "when you've got a minute", "when you get a chance", "today",
    "this morning", "in this round", "by tonight", "before we close", "for the client",
    "for the order", "on this shift", "as soon as possible", "whenever you're free",
    "while you're out there", "if that's ok", "if you don't mind", "if you can",
    "before then", "by then", "before that", "before we wrap up", "before we call it a day",
    "and then we call it a night", "then we call it a night", "and then we're done for the day",
    "into the bins", "for the bins", "for the truck", "for the shelves", "for the bay",
    "when you're done charging", "after you've charged", "once you've recharged",
    "when you finish charging", "once you're back from charging",
)  # fmt: skip
# Politeness with a "not" in it that negates nothing asked for (never first: a sentence
# that starts with "not" negates, "not the boxes").
NOT_POLITE = ("if it's not too much trouble, i'd appreciate it if you could",
              "if it isn't too much bother, could you", "if it's not a problem, please",
              "if it's not too much to ask, could you")  # fmt: skip
POLITE_ENDS = (
    "that'd be great", "that would be great", "that would be awesome", "much appreciated",
    "cheers", "you're a star", "thanks a lot", "thanks in advance", "that'd be lovely",
    "appreciate it", "nice one", "good luck", "over", "over and out", "copy?", "roger",
    "chop chop", "pronto", "on the double", "hurry up",
)  # fmt: skip
REASONS = (
    "customer's waiting on them", "the client needs them", "we're running low",
    "they're needed for the inventory", "the truck leaves at five", "we're behind schedule",
    "the boss wants them", "they're for the next order", "we need them for the audit",
    "the shelves are empty", "it's for a delivery", "someone's waiting",
    "can you handle that?", "can you do that?", "can you manage that?", "is that ok?",
    "got it?", "does that work?", "thanks all", "thanks everyone", "cheers all",
    "forgot to mention it earlier", "sorry, forgot to mention it", "sorry for the short notice",
    "it's been sitting there all morning", "they've been sitting there all day",
    "it's driving me nuts", "they're in the way", "they've been there since monday",
    "before the shift ends", "before the day ends", "we close soon", "that's the priority",
    # a negation that negates nothing asked for: "I can't deal with them being out there"
    "i can't deal with them being out there", "i can't stand them lying around",
    "i don't want them lying around", "they can't stay out there", "no one has touched them",
    "nobody has picked them up yet", "don't take too long", "not urgent though",
    "no pressure", "don't let me down", "is for the cleaning", "is for the inventory",
    "is very important", "no rush",
)  # fmt: skip
# Why, built from open pools like the context below: "we're restocking the shelves", "QA
# flagged them" (a fixed list taught the tagger only its own sentences).
REASON_DOERS = ("we're", "we are", "they're", "the crew is", "ops is", "the team's", "i'm",
                "we're busy", "everyone's")  # fmt: skip
REASON_DOINGS = (
    "restocking", "reorganising", "inspecting", "cleaning out", "refitting", "relabelling",
    "clearing out", "emptying", "auditing", "renovating", "resetting", "prepping", "shipping",
    "tidying", "rearranging", "surveying", "mopping", "repairing", "sealing", "vacuuming",
)  # fmt: skip
REASON_OBJECTS = ("the shelves", "the warehouse", "the racks", "the bay", "the stockroom",
                  "the yard", "the trailer", "the van", "the order", "the floor",
                  "the lockers", "the site")  # fmt: skip
REASON_JUDGES = ("qa", "quality", "the inspector", "the client", "ops", "the scanner",
                 "audit", "the boss", "security", "the system", "legal", "the foreman")  # fmt: skip
REASON_VERDICTS = ("flagged them", "marked them", "rejected them", "asked for them",
                   "ordered them", "approved them", "tagged them", "wants them",
                   "requested them", "booked them", "signed off on them", "cleared them",
                   "reported them", "logged them", "spotted them", "recalled them")  # fmt: skip
REASON_EVENTS = ("shipment's leaving", "the truck's here", "the shipment leaves soon",
                 "the van is waiting", "the order ships today", "pickup is in ten",
                 "the driver's waiting", "the courier's here", "the plane leaves at six",
                 "the lorry's outside", "the freight's due", "the dock closes soon")  # fmt: skip
# After what to leave, words that say it stays: "except the red box. That one stays."
STAYS = (". that one stays", ", leave that one", ". those stay", ", leave those",
         ". that one stays put", ", those can stay", ". leave them be", " - that one stays",
         ", leave it", ". they stay")  # fmt: skip
SHORT_ON = ("we're short on", "we're low on", "we've run out of", "we need more", "running low on")
# Context built from open word pools, so the tagger learns that a word it has never seen
# in "before the ___", "the ___ says ..." is context, not an object or a request: a fixed
# list of context phrases taught it only those phrases (operators said "before the
# inspection at ten", "the client only cares about", "all units"). Every fourth word of
# each pool is held out (``_pool``).
CONTEXT_PEOPLE = (
    "client", "customer", "boss", "manager", "supervisor", "foreman", "safety team",
    "late crew", "day shift", "inspector", "auditor", "team lead", "operations", "dispatch",
    "logistics", "planner", "site lead", "engineer", "owner", "warehouse manager", "ops",
    "control room", "main office", "shift lead", "quality team", "maintenance",
    "facilities", "crew chief", "coordinator", "security", "my manager",
)  # fmt: skip
CONTEXT_EVENTS = (
    "inspection", "audit", "meeting", "delivery", "shift change", "stocktake", "visit",
    "demo", "review", "deadline", "handover", "tour", "cleanup", "maintenance",
    "reboot", "briefing", "rush", "party", "presentation", "walkthrough", "site visit",
    "safety check", "dry run", "stock check", "photo shoot", "recount", "pickup", "closing",
    "restart", "evaluation", "checkup", "lunch rush",
)  # fmt: skip
CONTEXT_PLACES = (
    "floor", "depot", "yard", "bay", "hangar", "workshop", "storage room",
    "east side", "north side", "aisle", "loading bay", "zone", "sector", "corridor",
    "office", "plant", "site", "garage", "basement", "courtyard", "hall", "annex",
    "back room", "shop floor", "arena", "room", "perimeter", "field station",
)  # fmt: skip
CONTEXT_TIMES = (
    "at ten", "at 4 pm", "by three", "within ten minutes", "tonight", "tomorrow morning",
    "before noon", "within the hour", "at 9", "by 5:30", "this evening", "within an hour",
    "at half past two", "before 11", "on monday", "by friday", "at midday", "right away",
    "at 3am", "3am", "at midnight", "at 6pm", "2 am", "at noon", "by 10pm",
)  # fmt: skip
CONTEXT_STATES = (
    "is a mess", "is cluttered", "looks awful", "is full", "is blocked", "is chaos",
    "got messy", "is overflowing", "is a disaster", "looks terrible",
)  # fmt: skip
HELDOUT_CONTEXT = ("ahead of the inspection", "before the night crew arrives",
                   "for the quarterly count")  # fmt: skip
LIST_HEADERS = (
    "collection list:", "shopping list:", "shopping list for today:", "pick list:",
    "to-do:", "todo list:", "checklist:", "today's list:", "the list:", "list for this run:",
    "manifest:", "orders for today:", "here's the list:", "targets for today:", "your list:",
    "pickup list:", "the order is:", "wish list:", "items to collect:", "on the list:",
    "things to collect:", "things to pick up:", "stuff to grab:", "things we need:",
    "objects to collect:", "to collect:", "to pick up:", "stuff to collect:",
)  # fmt: skip
# What a verb may have before its list: "Collect these kinds: red box, green box."
LIST_AFTER_VERB = ("the following:", "the following items:", "the following items,",
                   "these kinds:", "these items:", "these things:", "the following kinds:",
                   "the following objects -", "these:", "the following things,",
                   "these objects:")  # fmt: skip
# Self-corrections: what follows takes the place of what came before.
UNDO_SAYINGS = (
    "no wait", "wait, no", "scratch that", "actually scratch that", "strike that",
    "actually no", "actually, make that", "make that", "no, i meant", "sorry, i meant",
    "i mean", "correction:", "change that to", "on second thought", "wait, actually",
    "hang on, make that", "no sorry,", "oops, i meant", "my bad,", "let me rephrase:",
    "change of plan:", "new plan:", "cancel that,", "forget that,", "no actually",
    "no,", "no, no,", "er, i mean", "uh, i mean", "um, i mean,", "er, no,", "actually,",
    "wait,", "oh wait,", "er, sorry,", "scratch that, make it", "actually, make it",
    "no, make it",
)  # fmt: skip
HELDOUT_UNDO = ("belay that", "disregard that,", "i misspoke,")
# Radio procedure around a request: "Base to fleet: ... Over.", "Unit 4, this is Tower."
# (every fourth call sign is held out, ``_pool``).
CALL_SIGNS = (
    "base", "control", "tower", "dispatch", "command", "ops", "hq", "alpha", "bravo",
    "charlie", "echo", "unit one", "unit 2", "unit two", "unit 4", "unit seven", "all units",
    "fleet", "team", "rover one", "all stations", "unit 3", "delta", "ground", "rover 2",
    "unit five", "overwatch", "station", "fox", "unit 9", "papa bear", "home base",
    "bravo six", "alpha one", "charlie two", "delta four", "echo three", "sierra nine",
    "operator 7", "operator two", "team alpha", "echo team", "driver 4", "squad 2",
    "crew five", "spotter one", "team 3", "mike two", "operator 12", "bravo team",
)  # fmt: skip
RADIO_TAILS = (
    "over", "over.", ". out.", ", out", ", acknowledge", ". acknowledge.", ", confirm",
    ". standby for further.", ". standby.", ", how copy?", ". acknowledge receipt.",
    ". over and out.", ". confirm when done.", ", copy?", ". copy that?", ", over",
    ". roger?", ", wilco?", ". stand by for more.", ". acknowledge and proceed.",
)  # fmt: skip
# What leaves a choice between two requests open: "..., not sure which yet".
UNDECIDED_TAILS = (
    ", not sure which yet", ", i can't decide", ", you choose", ", you pick", ", your call",
    ", whichever you prefer", ", one or the other", ", i haven't decided", ", not sure which",
    "? not sure which", ", whichever", " - up to you which", ", i'll let you decide",
    ", dunno which", ", one of those", ", i can't make up my mind", ", pick one",
    ", whichever is closer", ", your choice", ", decide for yourself", ", either one",
    ", up to you", " - up to you", ", either is fine", ", either will do", ", dealer's choice",
    ", whichever you like", ", i don't mind which", ", up to you which", ", you decide",
)  # fmt: skip
# A request taken back with nothing in its place: refused.
CANCELLED_LEADS = ("i was going to ask for", "i was about to say", "i was gonna say",
                   "i was going to say", "i wanted to ask for", "i thought about asking for",
                   "maybe", "i was going to have you collect", "we could grab",
                   "i was thinking")  # fmt: skip
CANCELLINGS = ("never mind", "forget it", "never mind, forget it", "actually, forget it",
               "scratch that, never mind", "actually never mind", "no, forget it",
               "on second thought, never mind", "forget all that", "cancel that",
               "never mind all that", "scrap that", "forget it, never mind",
               "oh never mind")  # fmt: skip
POINTING = ("you know those", "you know the", "see those", "you see those", "remember those",
            "there are some", "there's a bunch of", "notice those", "you know all those",
            "you know how there are", "those")  # fmt: skip
# Choices a task cannot express (a task is every object of some kinds): refused.
SIZES = ("small", "smaller", "smallest", "big", "bigger", "biggest", "large", "largest",
         "tiny", "huge", "little", "heaviest", "lightest", "giant", "massive", "mini")  # fmt: skip
PLACES = (
    (("in the", "O"), ("top", "UNK"), ("-", "O"), ("left", "UNK"), ("corner", "UNK")),
    (("in the", "O"), ("bottom", "UNK"), ("right", "UNK"), ("corner", "UNK")),
    (("in the", "O"), ("corner", "UNK")), (("in the", "O"), ("middle", "UNK")),
    (("at the", "O"), ("top", "UNK")), (("at the", "O"), ("bottom", "UNK")),
    (("on the", "O"), ("left", "UNK")), (("on the", "O"), ("right", "UNK"), ("side", "UNK")),
    (("near the", "O"), ("centre", "UNK")), (("along the", "O"), ("edge", "UNK")),
    (("closest to", "UNK"), ("you", "O")),
    (("nearest to", "UNK"), ("agent", "O"), ("2", "UNK")),
    (("closest to", "UNK"), ("agent", "O"), ("one", "UNK")),
    (("farthest from", "UNK"), ("you", "O")),
    (("next to", "UNK"), ("agent", "O"), ("3", "UNK")),
    (("on the", "O"), ("far", "UNK"), ("left", "UNK")),
    (("in the", "O"), ("north", "UNK"), ("corner", "UNK")), (("to your", "O"), ("left", "UNK")),
)  # fmt: skip
RANKS = ("first", "last", "second", "third", "closest", "nearest", "next")
RANK_TAILS = ("you see", "you find", "you come across", "in view", "", "", "on the left")


def joiner_tag(joiner: str) -> str:
    """PLUS for joiners the lexicon lists as adding a phrase (they end an exclusion)."""
    return "PLUS" if any(e == "PLUS" for e, _ in lx.hints(lx.words(joiner))) else "AND"


RELATIVES = ("that are", "which are", "that is", "which is", "in", "colored", "coloured",
             "painted", "that look", "with a", "whose colour is", "with the colour",
             "that's", "that are all", ":", ":", "that happen to be", "that happens to be",
             "which happen to be")  # fmt: skip
THINGS = ("objects", "things", "items", "stuff", "object", "thing", "shapes", "pieces")
SHAPE_ADJECTIVES = {"ball": ("round", "round", "spherical"), "box": ("boxy", "cubic")}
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
              "with the exception of", "but none of", "leaving aside", "bar", "unless it's",
              "unless it is", "unless they're", "unless they are", "ignoring",
              "skipping", "leaving", "without touching", "not touching", "but leaving")  # fmt: skip
REL_NEGATIONS = ("isn't", "aren't", "is not", "are not", "isnt", "arent")
DOUBLE_NEGATIVES = ("don't forget", "don't forget about", "don't miss", "don't skip",
                    "do not forget", "never skip", "don't ignore", "don't overlook",
                    "do not miss", "don't leave out", "make sure not to miss",
                    "do not skip", "dont forget")  # fmt: skip
NEG_IGNORE = ("ignore", "skip", "avoid", "leave", "never mind", "forget", "forget about",
              "stay away from", "do not collect", "don't pick up", "don't grab", "do not take",
              "don't collect", "don't get", "never pick up", "don't bother with", "leave out",
              "pass on", "exclude", "omit", "leave", "hold off on", "don't touch",
              "do not touch", "never touch", "hands off", "keep away from", "i don't want",
              "we don't want", "i don't need", "i do not want")  # fmt: skip
# Non-native negations, "no take the blue balls": not after "but" ("but no", "but not" are
# exclusions: "all but the red boxes").
NO_VERB = ("no take", "no collect", "no pick up", "no grab", "no get")
WHOLE_NEGATIONS = ("don't touch", "do not touch", "never touch")  # one NEG: "touch" is no verb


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
    who, _, rest = phrase.partition(" ")
    if who in ("i", "we") and rest:  # "i don't want the balls": i/O don't/NEG want/POS
        return [(who, "O"), *neg_chunks(rest)]
    for lead in ("do not", "don't", "never", "no"):
        if phrase.startswith(lead + " ") and phrase not in WHOLE_NEGATIONS:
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
    "do your thing", "do your thing.", "just do your thing", "go do your thing", "do the thing",
    "do your stuff", "you know what to do", "carry on", "keep doing your thing", "do whatever",
    "do something", "do what you do best", "your turn", "go for it", "work your magic",
    "off you go", "same as before", "as you were", "do your job", "whatever you think",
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
                 "list", "draw", "rotate", "move", "burn", "swap", "put down", "put away",
                 "set down", "return", "put", "drop", "drop off", "unload")  # fmt: skip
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
        self.context_tails = CONTEXT_TAILS + (HELDOUT_CONTEXT if self.held else ())
        self.undo = UNDO_SAYINGS + (HELDOUT_UNDO if self.held else ())
        self.plain = False  # no commas in colour lists (see phrase)
        self.stops = False  # a sentence end may narrow a phrase ("the balls. the red ones.")

    def pick(self, seq):
        return self.r.choice(seq)

    def _pool(self, words: tuple[str, ...]) -> str:
        held = words[3::4]
        if self.held and self.r.random() < 0.5:
            return self.pick(held)
        return self.pick([w for i, w in enumerate(words) if i % 4 != 3])

    def context(self, lead: bool) -> str:
        """A when / where / who-wants-it phrase, from the open pools or the fixed lists."""
        r = self.r
        if r.random() < 0.4:
            return self.pick(CONTEXT_LEADS) if lead else self.pick(self.context_tails)
        person, event = self._pool(CONTEXT_PEOPLE), self._pool(CONTEXT_EVENTS)
        place, time = self._pool(CONTEXT_PLACES), self.pick(CONTEXT_TIMES)
        if r.random() < 0.25:  # a clock time: "before 1400", "by 0930 hours"
            clock = f"{r.randrange(24):02d}{self.pick(('00', '30', '15', '45'))}"
            when = self.pick(("before", "by", "at", "until", "no later than"))
            time = f"{when} {clock}{self.pick(('', '', ' hours', 'h'))}"
        spot = f"{place} {r.randint(1, 12)}"  # "in sector 4", "at bay 2"
        forms = [
            f"before the {event}",
            f"ahead of the {event}",
            f"before the {event} {time}",
            f"for the {person}",
            f"for the {event}",
            f"in the {place}",
            f"on the {place}",
            f"{time}",
            f"after the {event}",
            f"before the {person} arrives",
            f"so the {person} is happy",
            f"for the {event} {time}",
            f"in {spot}",
            f"at {spot}",
            f"over in {spot}",
        ]
        if lead:
            forms += [
                f"the {person} says the {place} {self.pick(CONTEXT_STATES)}.",
                f"{self.pick(('right', 'okay', 'so'))}, {time} i need this:",
                f"the {person} asked for this.",
                f"heads up, the {event} is {time}.",
                f"{person} here.",
                f"message from the {person}:",
                f"the {place} {self.pick(CONTEXT_STATES)}, so",
            ]
        out = self.pick(forms)
        return out + ("," if lead and out[-1].isalnum() else "")

    def reason(self) -> str:
        """Why it is wanted: a fixed saying, or one built from the open pools."""
        u = self.r.random()
        if u < 0.4:
            return self.pick(REASONS)
        if u < 0.65:
            doing, what = self._pool(REASON_DOINGS), self._pool(REASON_OBJECTS)
            return f"{self.pick(REASON_DOERS)} {doing} {what}"
        if u < 0.85:
            return f"{self._pool(REASON_JUDGES)} {self._pool(REASON_VERDICTS)}"
        return self._pool(REASON_EVENTS)

    def color_word(self, c: str) -> str:
        ws = self.colors[c]
        if self.held and self.r.random() < 0.3:
            return self.pick(HELDOUT_COLOR_WORDS[c])
        return ws[0] if self.r.random() < 0.6 else self.pick(ws)

    def shape_word(self, s: str, plural: bool) -> str:
        if self.r.random() < 0.03:  # "round things", "the square ones"
            return self.pick(
                [w for w in lx.SHAPE_PHRASES[s] if w.endswith(("s", "stuff")) == plural]
            )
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
            if self.r.random() < 0.03:  # "lemon-yellow" (a colour word too), "sky-blue"
                lead = self.pick(COLOUR_COMPOUNDS[c])
                tag = c.upper() if lead in lx.COLOR_WORDS[c] else "O"
                out += [(lead, tag), ("-", "O"), (c, c.upper())]
                continue
            if mod:
                out.append((mod, "O"))
            out.append((self.color_word(c), c.upper()))
            if self.r.random() < 0.03:  # "lemon-coloured spheres", "red coloured balls"
                out.append((self.pick(("-coloured", "-colored", "coloured", "colored")), "O"))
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
        if form < 0.55 and shape and plural and r.random() < 0.03:  # the round red things
            adj = (self.pick(SHAPE_ADJECTIVES[shape]), shape.upper())
            thing = self.pick((("things", "THING"), ("objects", "THING"), ("ones", "ONES"),
                               ("items", "THING")))  # fmt: skip
            return [*det, adj, *self.colors_chunks(cs), thing], _product(cs, shapes), shape, True
        if form < 0.55 and ncol == 1 and shape and r.random() < 0.03:  # non-box objects
            dash = [("-", "O")] if r.random() < 0.6 else []
            other = [x for x in SHAPES if x != shape]
            col = self.colors_chunks(cs) if r.random() < 0.3 else []
            chunks = [*det, *col, ("non", "NON"), *dash,
                      (self.pick([w for w in lx.SHAPE_WORDS[shape] if not w.endswith("s")]),
                       shape.upper()), (self.pick(THINGS), "THING")]  # fmt: skip
            return chunks, _product(cs if col else COLORS, other), other[0], bool(col)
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
            thing = self.pick(("anything", "everything", "whatever's", "all things", "whatever"))
            mid = [(self.pick(RELATIVES[:4]), "REL")] if r.random() < 0.4 else []
            if thing == "whatever":
                mid = [(self.pick(("is", "is", "is colored")), "REL")]
            elif thing == "whatever's":  # one word, as lx.words reads it
                mid = []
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
                            "(all colours)",
                            "(any colour)",
                            "(every color)",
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
        prev_shape, prev_colored, prev_kinds = None, False, set()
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
                    said = self.pick(INTERJECTIONS) if self.r.random() < 0.7 else self.pick(
                        LISTING_ASIDES)  # fmt: skip
                    chunks += [*comma, (said, "O"), *comma]
            c, k, shape, colored = self.phrase(
                prev_shape, prev_colored, i == n - 1, plain=joiners is AND_ONLY
            )
            if i:
                c, k = self._shared_colours(chunks, c, k, prev_kinds)
            chunks += c
            kinds |= k
            prev_shape, prev_colored, prev_kinds = shape, colored, k
        return chunks, kinds

    def _shared_colours(
        self, before: list[Chunk], c: list[Chunk], k: set, prev_kinds: set
    ) -> tuple[list[Chunk], set]:
        """A bare shape right after "and" after one coloured shape ("yellow balls and
        boxes"), or after a comma after a coloured any-shape noun ("the blue stuff, both
        balls and boxes"), has that colour: say so (the noun alone), or put "the" before
        it (then it is every colour)."""
        if len(before) < 3:
            return c, k
        joiner, noun, colour = before[-1], before[-2], before[-3]
        j = lx.words(joiner[0])
        said = [ch for ch in c if lx.words(ch[0])]
        if said[:1] == [("both", "O")] and j in ([","], ["-"]):
            said = said[1:]
        if not said or said[0][1] not in lx.SHAPE_TAGS or not _shares_colour(colour, noun, joiner):
            return c, k
        colours = {col for col, _ in prev_kinds}
        shape = said[0][1].lower()
        same = noun[1] == said[0][1]
        if len(colours) != 1 or same or self.r.random() < 0.5:
            return [("the", "O"), *c], k
        return [SHARED, said[0]], _product(colours, [shape])

    def verb(self) -> list[Chunk]:
        v = self.pick(self.verbs)
        return [(v, "POS")]

    def frame(self, body: list[Chunk], verb: bool = True) -> list[Chunk]:
        pre = [(self.pick(self.framings), "O")]
        post = [(self.pick(SUFFIXES), "O")]
        u = self.r.random()
        if u < 0.08:
            pre = [(self.context(lead=True), "O"), *pre]
        elif u < 0.14:
            post = [(self.context(lead=False), "O"), *post]
        elif u < 0.2:
            pre, post = self.radio(pre, post)
        return pre + (self.verb() if verb else []) + body + post

    def radio(self, pre: list[Chunk], post: list[Chunk]) -> tuple[list[Chunk], list[Chunk]]:
        """Radio procedure around a request: "Base to fleet: ...", "Unit 4, this is Tower.
        ... Over." (a call sign, "over", "acknowledge" ask for nothing)."""
        r = self.r
        a, b = self._pool(CALL_SIGNS), self._pool(CALL_SIGNS)
        if r.random() < 0.8:
            lead = self.pick((f"{a} to {b}:", f"{a} to {b},", f"{b}, this is {a}.", f"{b}, {a}.",
                              f"{a} calling {b}.", f"roger, {a}.", f"copy that, {a}.",
                              f"{b}, come in.", f"this is {a}.", f"{a} here.", f"{b},",
                              f"{b}, {a}. next sweep:", f"roger {a}. next sweep:",
                              f"{a} to {b}, next sweep:", f"{b}, this is {a}, over."))  # fmt: skip
            pre = [(lead, "O"), *(pre if r.random() < 0.3 else [])]
        if r.random() < 0.7:
            post = [(self.pick(RADIO_TAILS), "O")]
        return pre, post

    # ---------------------------------------------------------------- sentences
    def request(self) -> tuple[list[Chunk], set, str]:
        r = self.r
        n = self.pick((1, 1, 1, 2, 2, 2, 3, 3, 4, 5, 6))
        self.stops = True  # only in requests: in a negation a sentence end ends it
        body, kinds = self.phrase_list(n)
        self.stops = False
        if r.random() < 0.08:
            return self.listed()
        if r.random() < 0.14:
            return self.spoken()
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
                if r.random() < 0.4:  # "..., and skip everything else"
                    rest = self.pick(((("everything", "THING"), ("else", "OTHER")),
                                      (("anything", "THING"), ("else", "OTHER")),
                                      (("the", "O"), ("rest", "OTHER"))))  # fmt: skip
                    sep = (self.pick((", and", " and", ",", ";", ". ", " but")), "AND")
                    neg = neg_chunks(self.pick(("skip", "ignore", "leave", "forget about",
                                                "don't bother with", "don't touch")))  # fmt: skip
                    body = [*body, sep, *neg, *rest]
            pre = [(self.pick(self.framings), "O")]
            return [*pre, *verb, *body, (self.pick(SUFFIXES), "O")], kinds, "double_negative"
        if r.random() < 0.05:  # "anything blue, collect it" / "i want the red balls collected"
            pre = [(self.pick(self.framings), "O")]
            if r.random() < 0.5:
                verb = self.verb()
                them = (self.pick(PRONOUNS), "O")
                if r.random() < 0.3:  # "everything on the board, pick it all up"
                    verb = [(self.pick(("pick", "pick", "scoop", "round", "gather")), "POS")]
                    them = (self.pick(("it all up", "them all up", "them up", "it up",
                                       "all of it up", "'em up")), "O")  # fmt: skip
                    pre = [*pre, *([(self.pick(("on the board", "on the map", "out there",
                                                "on the grid", "in sight")), "O")]
                                   if r.random() < 0.5 else [])]  # fmt: skip
                    sep = (self.pick((",", " -", ".")), "AND")
                    chunks = [*pre[:1], *body, *pre[1:], sep, *verb, them,
                              (self.pick(SUFFIXES), "O")]  # fmt: skip
                    return chunks, kinds, "request"
                tail = [(self.pick((",", " -", ":", ";")), "AND"), *verb, them]
            else:
                pre = [(self.pick(("i want", "i need", "get", "have", "i'd like", "",
                                   "let's have", "can we have", "i'd like to have",
                                   "we need")), "O")]  # fmt: skip
                tail = [(self.pick(PARTICIPLES), "POS")]
            return [*pre, *body, *tail, (self.pick(SUFFIXES), "O")], kinds, "request"
        if r.random() < 0.03:  # "pick everything up", "round the red balls up"
            body, kinds = self.phrase_list(self.pick((1, 1, 2)))
            verb = (self.pick(("pick", "pick", "round", "scoop", "gather")), "POS")
            return [(self.pick(self.framings), "O"), verb, *body, ("up", "O"),
                    (self.pick(SUFFIXES), "O")], kinds, "request"  # fmt: skip
        if r.random() < 0.08:  # "collect the red balls, and don't forget the blue boxes"
            more, extra = self.phrase_list(self.pick((1, 1, 2)))
            sep = (self.pick((" and", ", and", ",", ";", ". ", " but")), "AND")
            tail = [sep, (self.pick(DOUBLE_NEGATIVES), "POS"), *more]
            return self.frame(body + tail), kinds | extra, "double_negative"
        if r.random() < 0.1:
            return self.frame(body)[:-1] + self.closer(), kinds, "request"
        if r.random() < 0.08:
            return self.then_instead()
        return self.frame(body), kinds, "request"

    def then_instead(self) -> tuple[list[Chunk], set, str]:
        """What not to collect, then what to: "not the red balls, the blue balls", "skip the
        balls, it's just boxes today", "I don't want any boxes, just the yellow balls"."""
        neg, unwanted = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
        body, kinds = self.phrase_list(self.pick((1, 1, 2)))
        if not kinds - unwanted:
            return self.request()
        lead = neg_chunks(self.pick(("not", "not", "no", "skip", "forget", "never mind",
                                     "i don't want", "don't bother with", "ignore",
                                     "leave", self.pick(NO_VERB))))  # fmt: skip
        sep = self.pick((",", ",", ",", ";", " -", ". ", " —", " —"))
        turn = self.pick(("", "", "", "just", "only", "it's just", "it's only", "just get",
                          "only the", "but", "instead", "i want"))  # fmt: skip
        if turn in ("", "instead"):  # the mark itself turns it: "not the red balls, the blue"
            chunks: list[Chunk] = [(sep, "AND"), *self.verb()] if sep == ". " else [(sep, "POS")]
        else:
            chunks = [(sep, "AND"), ("only" if turn == "only the" else turn, "POS")]
        again: list[Chunk] = []
        plain = all(t in (*lx.COLOR_TAGS, *lx.SHAPE_TAGS, "O", "AND") for _, t in body)
        if plain and self.r.random() < 0.25:
            again = [(self.pick((". all of the", ". all the", ". just the", ". only", ". yes,",
                                 ", i mean", ". every one of the")), "O"),
                     *[c for c in body if c[0] not in DETERMINERS]]  # fmt: skip
        frame = (self.pick(("", "", *self.framings[:12])), "O")
        end = (self.pick(("", "", "today", "instead", "please", "this time")), "O")
        out = [frame, *lead, *neg, *chunks, *body, *again, end]
        return out, kinds - unwanted, "then_instead"

    def spoken(self) -> tuple[list[Chunk], set, str]:
        """Requests as operators say them around the words that matter: when, where and why
        ("before end of shift", "at the depot", "customer's waiting on them"), politeness
        ("if you could ..., that'd be great"), self-corrections ("red balls - no wait, the
        blue ones"), list headers and "(1) ... (2) ...", "no green ball gets left behind",
        and a colour's things named after it ("all the blue stuff, both balls and boxes")."""
        r = self.r
        body, kinds = self.phrase_list(self.pick((1, 1, 2, 2, 3)))
        frame = (self.pick(self.framings), "O")
        form = r.random()
        if r.random() < 0.05:
            return self.pointed()
        if r.random() < 0.06:
            return self.recalled()
        if r.random() < 0.06:
            return self.any_shape_or_colour()
        if r.random() < 0.03:
            return self.by_shape()
        if form < 0.1:  # terse: "Red box. Green ball. Blue ball." / "- green box - red ball"
            n = self.pick((2, 2, 3, 4))
            sep = self.pick((",", ".", ";", "\n-", " -", "\n", " /", "!"))
            out: list[Chunk] = [("-", "AND")] if sep in ("\n-", " -") and r.random() < 0.6 else []
            kinds = set()
            for i in range(n):
                c, shape = self.pick(COLORS), self.pick(SHAPES)
                if i:
                    out.append((sep, "AND"))
                out += [(self.color_word(c), c.upper()),
                        (self.shape_word(shape, r.random() < 0.5), shape.upper())]  # fmt: skip
                kinds.add((c, shape))
            verb = [*self.verb(), (self.pick((":", "", "")), "O")] if r.random() < 0.3 else []
            return (
                [*verb, *out, (self.pick(("", ".", "!", " please", ", thanks")), "O")],
                kinds,
                "terse_list",
            )
        if form < 0.35:  # self-correction: only what follows the last one counts
            first, _ = self.phrase_list(self.pick((1, 1, 2)))
            sep = (self.pick((" -", ",", ".", "…", "... ", ";", "")), "O")
            verb = self.verb() if r.random() < 0.85 else []
            again = self.verb() if r.random() < 0.3 else []
            instead = [(self.pick(("instead", "instead", "please", "")), "O")]
            shapes = {t for _, t in first if t in lx.SHAPE_TAGS}
            if len(shapes) == 1 and all(t != "THING" for _, t in first) and r.random() < 0.3:
                # "every yellow crate, scratch that, the green ones": boxes, taken back
                c, shape = self.pick(COLORS), next(iter(shapes)).lower()
                body, kinds = (
                    [("the", "O"), *self.colors_chunks([c]), ("ones", "ONES")],
                    {(c, shape)},
                )
            elif r.random() < 0.3:  # "no wait, not the red balls, the blue ones"
                neg, unwanted = self.phrase_list(1, AND_ONLY)
                if unwanted & kinds:
                    return self.spoken()
                turn = (self.pick((",", ",", " -", ";", ", but")), "POS")
                body = [("not", "NEG"), *neg, turn, *body]
                if r.random() < 0.3:  # "not the red balls, the BLUE balls": no undo before it
                    return [frame, *body, *instead], kinds, "self_correction"
            repeat: list[Chunk] = []
            plain = all(t in (*lx.COLOR_TAGS, *lx.SHAPE_TAGS, "O", "AND") for _, t in body)
            if plain and r.random() < 0.2:  # "... no wait, blue balls. Sorry, blue balls."
                said = (self.pick((". sorry,", ", sorry,", ". yes,", "... yeah,", ". yep,",
                                   ". sorry, yes,", ". just", ". only", ". just the",
                                   ". yes, just")), "O")  # fmt: skip
                repeat = [said, *body]
            chunks = [frame, *verb, *first, sep, (self.pick(self.undo), "UNDO"), *again, *body,
                      *repeat, *instead]  # fmt: skip
            return chunks, kinds, "self_correction"
        if form < 0.53:  # when / where, before or after
            if r.random() < 0.5:
                return [(self.context(lead=True), "O"), *self.verb(), *body,
                        (self.pick(SUFFIXES), "O")], kinds, "context"  # fmt: skip
            return [frame, *self.verb(), *body, (self.context(lead=False), "O"),
                    (self.pick(SUFFIXES), "O")], kinds, "context"  # fmt: skip
        if form < 0.62:  # why, as a sentence of its own or a "we're short on X, so ..."
            if r.random() < 0.5:
                sep = (self.pick((". ", "? ", "! ", " - ", ", ")), "O")
                return [frame, *self.verb(), *body, sep, (self.reason(), "O"),
                        (self.pick(("", ".", "!")), "O")], kinds, "reason"  # fmt: skip
            so = (self.pick((", so please", ", so", ", could you", ". please", "- please")), "O")
            back = (self.pick(("those", "them", "them all", "those up", "em")), "O")
            return [(self.pick(SHORT_ON), "O"), *body, so, *self.verb(), back,
                    (self.pick(SUFFIXES), "O")], kinds, "reason"  # fmt: skip
        if form < 0.74:  # politeness around it
            if r.random() < 0.5:
                lead = (
                    self.pick(
                        ("if you could", "if you can", "if you'd", "if you guys could", *NOT_POLITE)
                    ),
                    "O",
                )
                return [lead, *self.verb(), *body, (self.pick(POLITE_ENDS), "O"),
                        (self.pick(("", ".", "!")), "O")], kinds, "polite"  # fmt: skip
            sep = (self.pick((", ", ". ", " - ", "! ")), "O")
            return [frame, *self.verb(), *body, sep, (self.pick(POLITE_ENDS), "O")], kinds, "polite"
        if form < 0.86:  # a list header, bullets or "(1) ..."
            n = self.pick((2, 3, 3, 4))
            items = [self.phrase(None, False, i == n - 1) for i in range(n)]
            kinds = set().union(*(k for _, k, *_ in items))
            numbered = r.random() < 0.5
            labels = self.pick((LIST_NUMBERS, LIST_NUMBERS, LIST_LETTERS, LIST_ROMAN))
            marks = ("({})", "{})", "{}.", "{}:") + (("#{}",) if labels is LIST_NUMBERS else ())
            style, mixed = self.pick(marks), r.random() < 0.25  # "1) ..., 2. ..."
            out: list[Chunk] = [(self.pick(LIST_HEADERS), "O")]
            if r.random() < 0.3:
                out = [*self.verb()]
                if r.random() < 0.5:
                    out.append((self.pick(LIST_AFTER_VERB), "O"))
            for i, (chunks, *_) in enumerate(items):
                if numbered:  # the numbers separate the items as commas would
                    mark = self.pick(marks) if mixed else style
                    lead = self.pick((", ", "", "; ")) if i else ""
                    out.append((lead + mark.format(labels[i]), "AND"))
                else:
                    out.append((self.pick(("\n-", "\n*", "\n•", "-", ",")) if i or r.random() < 0.6
                                else "", "AND"))  # fmt: skip
                out += chunks
            return [*out, *self.collect_those(), (self.pick(SUFFIXES[:6]), "O")], kinds, "list"
        if form < 0.93:  # "make sure no green ball gets left behind"
            c, shape = self.pick(COLORS), self.pick(SHAPES)
            lead = [(self.pick(("make sure", "see that", "", "please make sure")), "O"),
                    ("no", "POS")]  # fmt: skip
            tail = (self.pick(("gets left behind", "is left behind", "left behind",
                               "gets missed", "is missed", "gets overlooked")), "O")  # fmt: skip
            return [*lead, (self.color_word(c), c.upper()),
                    (self.shape_word(shape, False), shape.upper()), tail,
                    (self.pick(SUFFIXES), "O")], {(c, shape)}, "double_negative"  # fmt: skip
        # "all the blue stuff, both balls and boxes"
        cs = r.sample(COLORS, self.pick((1, 1, 2)))
        thing = (self.pick(THINGS), "THING")
        shapes = list(SHAPES) if r.random() < 0.5 else list(reversed(SHAPES))
        names = [(self.shape_word(x, True), x.upper()) for x in shapes]
        both = [("both", "O")] if r.random() < 0.5 else []
        sep = (self.pick((",", "-", ",", "(")), "AND")
        joiner = (self.pick(("and", "or", "&")), "AND")
        det = (self.pick(("all the", "the", "every", "")), "O")
        alike = (self.pick(("", "", "alike", "both")) if both == [] else "", "O")
        colours = self.colors_chunks(cs)
        if r.random() < 0.3:  # "the green ones, balls and boxes alike": what the ones are
            thing, det = ("ones", "ONES"), (self.pick(("all the", "the", "any")), "O")
            self.plain = True  # no comma in the colour list
            colours = self.colors_chunks(cs)
            self.plain = False
            if r.random() < 0.25:  # "the green ones, balls": only those
                the = (self.pick(("", "the")) if sep[0] != "(" else "", "O")
                end = self.pick(("", "only", "i mean", ", i mean")) if sep[0] != "(" else ")"
                chunks = [frame, *self.verb(), det, *colours, thing, sep, the, SHARED, names[0],
                          (end, "O")]  # fmt: skip
                return chunks, _product(cs, [shapes[0]]), "apposition"
        if sep[0] == "(":
            alike = (self.pick((")", ") ", "),", " alike)")), "O")
        when: list[Chunk] = []
        if r.random() < 0.2:  # "all the red ones before then, balls and boxes"
            when = [(self.context(lead=False), "O")]
        chunks = [frame, *self.verb(), det, *colours, thing, *when, sep, *both, SHARED, names[0],
                  joiner, SHARED, names[1], alike, (self.pick(SUFFIXES), "O")]  # fmt: skip
        return chunks, _product(cs, list(SHAPES)), "apposition"

    def recalled(self) -> tuple[list[Chunk], set, str]:
        """ "i think it was the green balls they wanted? yeah. green balls. pick those up":
        what to collect remembered aloud, maybe said again, then the request."""
        r = self.r
        body, kinds = self.phrase_list(self.pick((1, 1, 2)))
        lead = (self.pick(("i think it was", "pretty sure it was", "i believe it's", "it was",
                           "if i remember right it was", "i think it's", "pretty sure it's",
                           "so i think it was", "i'm fairly sure it was")), "O")  # fmt: skip
        wanted = (self.pick(("they wanted", "they asked for", "on the list", "", "",
                             "the boss wanted", "we need")), "O")  # fmt: skip
        mark = (self.pick(("? yeah.", "? yes.", ". yeah,", "... yeah.", "? right.", ".", "?")), "O")
        again: list[Chunk] = []
        plain = all(t in (*lx.COLOR_TAGS, *lx.SHAPE_TAGS, "O", "AND") for _, t in body)
        if plain and r.random() < 0.5:
            again = [*body, (self.pick((".", ",", "!")), "O")]
        verb = self.verb()
        if r.random() < 0.4:  # "can you pick those up?"
            verb = [(self.pick(("can you", "could you", "please", "so")), "O"), *verb]
        them = (self.pick(("those up", "them", "those", "them up", "'em", "all of those")), "O")
        chunks = [lead, *body, wanted, mark, *again, *verb, them, (self.pick(SUFFIXES), "O")]
        return chunks, kinds, "recalled"

    def by_shape(self) -> tuple[list[Chunk], set, str]:
        """Colours listed under their shape: "Boxes - red. Balls - blue and green.",
        "balls: red, yellow; boxes: all"."""
        r = self.r
        out: list[Chunk] = []
        kinds: set[tuple[str, str]] = set()
        mark = self.pick((" -", ":", " -", ": ", " =", " ->"))
        between = self.pick((". ", "; ", ", ", "\n", " / ", ". "))
        for i, shape in enumerate(r.sample(SHAPES, self.pick((1, 2, 2)))):
            if i:
                out.append((between, "AND"))
            out += [(self.shape_word(shape, r.random() < 0.8), shape.upper()), (mark, "REL")]
            if r.random() < 0.1:  # "boxes: all", "balls - any colour"
                out.append((self.pick(("all", "any colour", "every colour", "all of them")), "O"))
                kinds |= {(c, shape) for c in COLORS}
                continue
            cs = r.sample(COLORS, self.pick((1, 1, 2, 2, 3)))
            out += self.colors_chunks(cs)
            kinds |= {(c, shape) for c in cs}
        verb = [*self.verb(), (self.pick((":", "", " -")), "O")] if r.random() < 0.35 else []
        return (
            [*verb, *out, (self.pick(("", ".", "!", ", thanks", ". that's all")), "O")],
            kinds,
            "list",
        )

    def any_shape_or_colour(self) -> tuple[list[Chunk], set, str]:
        """A colour said to mean every shape, or a shape every colour, out loud: "collect
        blue. Both shapes.", "grab the yellow stuff, whatever shape", "the balls, any
        colour", "if it's red and it's a box, pick it up"."""
        r = self.r
        frame = (self.pick(self.framings), "O")
        u = r.random()
        if u < 0.2:  # a condition: "if it's red and it's a box, pick it up"
            c, shape = self.pick(COLORS), self.pick(SHAPES)
            col = [("it's", "THING"), (self.color_word(c), c.upper())]
            noun = [(self.pick(("and it's a", "and it's a", "and is a", "and a")), "REL"),
                    (self.shape_word(shape, False), shape.upper())]  # fmt: skip
            sep = (self.pick((",", ",", " -", "")), "AND")
            them = (self.pick(("it", "it up", "it please", "that")), "O")
            return ([(self.pick(("if", "if", "whenever", "when")), "O"), *col, *noun, sep,
                     *self.verb(), them, (self.pick(SUFFIXES), "O")],
                    {(c, shape)}, "condition")  # fmt: skip
        if u < 0.6:  # a colour, every shape
            cs = r.sample(COLORS, self.pick((1, 1, 2)))
            noun = self.pick(([], [], [(self.pick(THINGS), "THING")], [("ones", "ONES")]))
            tail = self.pick((", whatever shape", ", any shape", ". both shapes.",
                              ". both shapes", ", either shape", ", regardless of shape",
                              ", doesn't matter which shape", ", shape doesn't matter",
                              ", all shapes", " - any shape", ", no matter the shape",
                              " of any shape", ". any shape.", ", whichever shape",
                              ", irrespective of shape", " (any shape)", " (both shapes)",
                              " (all shapes)"))  # fmt: skip
            tail = [(tail, "O")]
            if r.random() < 0.25:  # "anything green, balls or crates(, doesn't matter)"
                tail = [(",", "AND"), (self.shape_word("ball", True), "BALL"),
                        (self.pick(("or", "or", "and", "/")), "AND"),
                        (self.shape_word("box", True), "BOX"),
                        (self.pick(("", "", ", doesn't matter", ", whichever", " both",
                                    ", either", ", no matter which",
                                    ", doesn't matter which")), "O")]  # fmt: skip
            body = [(self.pick(("the", "all the", "", "every", "")), "O"),
                    *self.colors_chunks(cs), *noun, *tail]  # fmt: skip
            return [frame, *self.verb(), *body, (self.pick(SUFFIXES), "O")], _product(
                cs, list(SHAPES)), "any_shape"  # fmt: skip
        shape = self.pick(SHAPES)
        tail = self.pick((", any colour", ", any color", ", whatever colour", ", whatever color",
                          ", whatever the colour", ", all colours", ", every colour",
                          " of any colour", ", colour doesn't matter", " of every color",
                          ", doesn't matter what colour", ", no matter the colour",
                          ", doesn't matter what colour it is", ", i want them all",
                          ", doesn't matter what colour they are", ". every colour.",
                          ", every colour, every last one of them", ", every colour",
                          " in every colour", ". any colour.", ", regardless of colour",
                          ", all colors", ". every colour.", " irrespective of hue",
                          ", irrespective of colour", ", regardless of hue", " (all colours)",
                          " (any colour)", " (all colors)", " (every colour)"))  # fmt: skip
        body = [(self.pick(("the", "all the", "", "every", "all")), "O"),
                (self.shape_word(shape, True), shape.upper()), (tail, "O")]  # fmt: skip
        return [frame, *self.verb(), *body, (self.pick(SUFFIXES), "O")], _product(
            COLORS, [shape]), "any_colour"  # fmt: skip

    def pointed(self) -> tuple[list[Chunk], set, str]:
        """ "you know those red boxes lying around? collect them": what to collect pointed
        at first (not a question), then the request."""
        r = self.r
        shape = self.pick(SHAPES)
        cs = r.sample(COLORS, self.pick((1, 1, 1, 2)))
        lead = (self.pick(POINTING), "O")
        noun = (self.shape_word(shape, True), shape.upper())
        where = (
            self.pick(
                (
                    "lying around",
                    "over there",
                    "scattered about",
                    "on the floor",
                    "everywhere",
                    "out there",
                    "",
                    "sitting around",
                    "all over",
                )
            ),
            "O",
        )
        mark = (self.pick(("?", "?", ",", " -", ".", "? yeah,", "? well,")), "O")  # fmt: skip
        them = (self.pick(("them", "them all", "those", "them up", "'em", "all of them")), "O")
        verb = self.verb()
        if r.random() < 0.35:  # "The kids left their red balls all over the place again."
            lead = (self.pick(("the kids left their", "someone left the", "somebody left their",
                               "the night crew left the", "there are still some",
                               "the visitors dropped their", "i can see some",
                               "someone dumped the", "the last shift left")), "O")  # fmt: skip
            where = (self.pick(("all over the place again", "everywhere again", "lying around",
                                "on the floor again", "out there", "all over the floor", "",
                                "around again")), "O")  # fmt: skip
            mark = (self.pick((". would you mind", ". could you", ". can someone", ". please",
                               ". ", "! can you")), "O")  # fmt: skip
            if "mind" in mark[0]:
                verb = [(self.pick(("picking", "collecting", "grabbing", "gathering")), "POS")]
                them = (self.pick(("them up?", "them?", "those up?", "them up for me?")), "O")
        chunks = [lead, *self.colors_chunks(cs), noun, where, mark, *verb, them,
                  (self.pick(SUFFIXES), "O")]  # fmt: skip
        return chunks, _product(cs, [shape]), "pointed"

    def undecided(self) -> list[Chunk]:
        """Two requests with the choice between them left open: refused, as neither is
        asked for and both would be a guess."""
        r = self.r
        first, _, shape, coloured = self.phrase(None, False, False)
        second, *_ = self.phrase(shape, coloured)
        tail = self.pick(UNDECIDED_TAILS) if r.random() < 0.85 else ""
        if not tail or r.random() < 0.35:
            maybe = self.pick((", or maybe", "or maybe", ", or perhaps", "or possibly",
                               ", or else maybe"))  # fmt: skip
            middle = [(w, "AND" if w in (",", "or", "else") else "UNK") for w in lx.words(maybe)]
        else:
            middle = [(self.pick(("or", ", or", "or else")), "AND")]
        lead = [("either", "O")] if middle[-1][1] == "AND" and r.random() < 0.5 else []
        said = [(w, "O" if not w[0].isalnum() or w in ("i", "you", "to", "up", "the") else "UNK")
                for w in lx.words(tail)]  # fmt: skip
        if said and all(t == "O" for _, t in said):  # "up to you": the words say it together
            said = [(w, "UNK" if w[0].isalnum() else "O") for w, _ in said]
        return [(self.pick(self.framings), "O"), *self.verb(), *lead, *first, *middle, *second,
                *said, (self.pick(("", ".", "!")), "O")]  # fmt: skip

    def cancelled(self) -> list[Chunk]:
        """ "I was going to ask for the blue boxes, but never mind, forget it": a request
        taken back with nothing after it (refused)."""
        r = self.r
        body, _ = self.phrase_list(self.pick((1, 1, 2)))
        if r.random() < 0.6:
            lead = [(self.pick(CANCELLED_LEADS), "O")]
        else:
            lead = [(self.pick(self.framings), "O"), *self.verb()]
        sep = (self.pick((", but", " - but", "... ", ". ", ", ", " but", "… actually")), "O")
        end = (self.pick(("", ".", ", thanks", ", sorry", " for now", ", i'll do it later",
                          ", not today", "!")), "O")  # fmt: skip
        return [*lead, *body, sep, (self.pick(CANCELLINGS), "UNDO"), end]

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
        labels = self.pick((LIST_NUMBERS, LIST_NUMBERS, LIST_LETTERS))
        mixed = marks[0] in ".)" and r.random() < 0.2  # "1) red balls 2. blue boxes"
        body = []
        for i, (chunks, *_) in enumerate(items):
            if marks[0] in ".)":
                mark = self.pick(".)") if mixed else marks[0]
                body += [(labels[i], "O"), (mark, "AND")]
            else:
                body.append((marks[0], "AND"))
            body += chunks
        intro = (self.pick(("team:", "targets:", "today:", "")), "O")
        verb = [*self.verb(), (":", "O")] if r.random() < 0.3 else []
        tail = self.collect_those() if not verb else []
        return [intro, *verb, *body, *tail, (self.pick(SUFFIXES[:5]), "O")], kinds, "list"

    def collect_those(self) -> list[Chunk]:
        """What may follow a list: "- collect those", ", grab them all" (or nothing)."""
        if self.r.random() < 0.75:
            return []
        sep = (self.pick((" -", " —", ",", ".", ";", " -- ")), "AND")
        them = (self.pick(("those", "them", "them all", "these", "all of them", "those please",
                           "'em", "all of those")), "O")  # fmt: skip
        return [sep, *self.verb(), them]

    def everything_else(self) -> tuple[list[Chunk], set, str]:
        """ "leave X, take everything else" / "collect X and ignore the rest"."""
        r = self.r
        items, named = self.phrase_list(self.pick((1, 1, 2)), JOINERS[:-1])
        rest = self.pick((("everything", "else"), ("anything", "else"), ("the", "rest"),
                          ("all the", "rest"), ("the", "others"), ("all", "others"),
                          ("whatever is", "left"), ("all the", "remainder"),
                          ("what's", "left"), ("whatever's", "left"), ("what is", "left"),
                          ("what", "remains"), ("whatever", "remains"),
                          ("everything that's", "left"), ("all that's", "left")))  # fmt: skip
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
        if form < 0.33:  # "... except any that aren't red", "... but the balls that aren't blue"
            return self._negated_relative(word)
        if form < 0.5:  # "... except the green ones": that colour, any shape
            cs = r.sample(COLORS, 1 + int(r.random() < 0.2))
            the = [("the", "O")] if r.random() < 0.7 else []
            one = "one" if len(cs) == 1 and r.random() < 0.3 else "ones"  # "the red one"
            ones = [(one, "ONES")] if the or r.random() < 0.5 else []
            return [word, *the, *self.colors_chunks(cs), *ones], _product(cs, list(SHAPES)), False
        chunks, kinds = self.phrase_list(self.pick((1, 1, 2)), AND_ONLY)
        return [word, *chunks], kinds, False

    def _negated_relative(self, word: Chunk) -> tuple[list[Chunk], set, bool]:
        """ "except any that aren't red", "but the ones which are not green", "except the
        balls that aren't blue": the exclusion takes what is not of the relative's colours
        (from its own noun, else from the phrase it excludes from)."""
        r = self.r
        cs = r.sample(COLORS, 1 + int(r.random() < 0.2))
        shapes = list(SHAPES)
        if r.random() < 0.6:
            head = [(self.pick(("any", "those", "all", "any of those", "anything")), "O")]
            if head[0][0] == "anything":
                head = [("anything", "THING")]
            elif r.random() < 0.5:
                head = [(self.pick(("the", "any", "all the", "")), "O"),
                        (self.pick(("ones", "one")), "ONES")]  # fmt: skip
        else:
            shape = self.pick(SHAPES)
            shapes = [shape]
            head = [(self.pick(("the", "any", "all the", "")), "O"),
                    (self.shape_word(shape, True), shape.upper())]  # fmt: skip
        lead = (self.pick(("that", "which", "that")), "REL")
        neg = (self.pick(REL_NEGATIONS), "EXC")
        chunks = [word, *head, lead, neg, *self.colors_chunks(cs)]
        return chunks, _product([c for c in COLORS if c not in cs], shapes), False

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
        if form < 0.28:  # a correction: "not X, Y"; "it's not X I want, it's Y"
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
                ones = _coloured_shape(neg)
                if ones and r.random() < 0.3:  # "not the red balls, the blue ones"
                    c = self.pick([c for c in COLORS if (c, ones) not in unwanted])
                    pos = [("the", "O"), (self.color_word(c), c.upper()), ("ones", "ONES")]
                    wanted = {(c, ones)}
                body = [(lead, "NEG"), *neg, (sep, "POS"), *pos, *self.collect_those()]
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
            scope = _product(list(COLORS), [shape])
            if r.random() < 0.3:
                noun = (self.shape_word(shape, True), shape.upper())
                other = [(self.pick(("the", "all the")), "O"), ("rest", "OTHER"), ("of the", "O"),
                         noun]  # fmt: skip
            elif r.random() < 0.35:  # "avoid the blue balls but collect all the other blue things"
                c = next(iter(unwanted))[0]
                thing = (self.pick(THINGS[:4] if plural else THINGS[4:6]), "THING")
                other = [*other[:2], (self.color_word(c), c.upper()), thing]
                scope = _product([c], list(SHAPES))
            sep = (self.pick((" and", ",", ";", ". ", " but")), "AND")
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
        if r.random() < 0.35:  # "grab every box, leave the green ones alone"
            first, kinds, shape = self._shape_phrase(colour=False)
            c = self.pick(COLORS)
            lead = (self.pick((",", ", but", "; ", ". ", " and", " but")), "AND")
            neg = neg_chunks(self.pick(NEG_IGNORE))
            alone = (self.pick((" alone", "", " be", "")) if neg[0][0] == "leave" else "", "O")
            body = [*self.verb(), *first, lead, *neg, ("the", "O"), (self.color_word(c), c.upper()),
                    ("ones", "ONES"), alone]  # fmt: skip
            return [frame, *body, end], kinds - {(c, shape)}, "exclusion"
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
        """An exclusion, sometimes with one more thing to leave said after it: "Collect every
        object except green ones. Oh, and leave the blue balls too"."""
        if self.r.random() < 0.08:
            return self.taken_off()
        chunks, kinds, category = self._exclusion()
        tags = {t for _, t in chunks}
        if self.r.random() > 0.08 or tags & {"OTHER", "UNDO", "PLUS"} or not kinds:
            return chunks, kinds, category
        more, unwanted = self.phrase_list(1, AND_ONLY)
        sep = (self.pick((". oh, and", ". oh and", ". also", ", and", ". and", "; also")), "AND")
        verb = neg_chunks(self.pick(("leave", "skip", "ignore", "don't take", "forget",
                                     "don't collect", "leave out", *NO_VERB)))  # fmt: skip
        tail = (self.pick((" too", " as well", "", ".", " too.", ", thanks")), "O")
        return [*chunks, sep, *verb, *more, tail], kinds - unwanted, category

    def taken_off(self) -> tuple[list[Chunk], set, str]:
        """A request, then one of its parts taken off in a sentence of its own: "Grab the
        red balls and the green balls. Actually, forget the green balls." """
        r = self.r
        items = [self.phrase(None, False, i == 2) for i in range(self.pick((2, 2, 3)))]
        body: list[Chunk] = []
        for i, (chunks, *_) in enumerate(items):
            if i:
                body.append((self.pick((" and", ",", ", and")), "AND"))
            body += chunks
        drop = self.pick(items)
        kinds = set().union(*(k for _, k, *_ in items)) - drop[1]
        if not kinds:
            return self._exclusion()
        sep = [(self.pick((".", ".", "...", ";", "!")), "AND"),
               (self.pick(("actually", "actually,", "on second thought,", "hmm, actually",
                           "wait,", "oh,", "hmm.", "hmm, no,")), "O")]  # fmt: skip
        if r.random() < 0.4:  # said in one breath: "..., and the green ones too - no, forget them"
            if drop is items[-1] and r.random() < 0.5:
                body.append((self.pick((" too", " as well", " also")), "O"))
            sep = [(self.pick((" -", ",", " --", "...")), "AND"),
                   (self.pick(("no,", "no", "no wait,", "actually no,", "hmm, no,", "wait, no,",
                               "on second thought,", "nah,")), "O")]  # fmt: skip
        verb = neg_chunks(
            self.pick(
                (
                    "forget",
                    "forget about",
                    "skip",
                    "leave",
                    "ignore",
                    "don't bother with",
                    "never mind",
                )
            )
        )
        again = [c for c in drop[0] if c[0] not in DETERMINERS]
        tail = (self.pick(("", ".", " after all", ". thanks", ", we have enough")), "O")
        return (
            [
                (self.pick(self.framings), "O"),
                *self.verb(),
                *body,
                *sep,
                *verb,
                ("the" if r.random() < 0.6 else "", "O"),
                *again,
                tail,
            ],
            kinds,
            "exclusion",
        )

    def _exclusion(self) -> tuple[list[Chunk], set, str]:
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
                if r.random() < 0.2:  # "the balls, all of them, bar the green ones"
                    whole = self.pick(("all of them", "all of 'em", "the lot", "every last one"))
                    base = [*base, (",", "AND"), (whole, "O"), (self.pick((",", ",", "-")), "AND")]
            neg, unwanted = self.phrase_list(self.pick((1, 1, 2, 2, 3)), AND_ONLY)
            exc = self.pick(EXC_BEFORE)
            body = [*base, (exc, "EXC"), *neg]
            if "leaving" in exc and r.random() < 0.6:  # "..., leaving the yellow ones behind"
                body.append((self.pick(("behind", "alone", "where they are", "out")), "O"))
            if r.random() < 0.12:
                body.append((self.pick(STAYS), "O"))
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
                    "not",
                    "not",
                    "anything but",
                    "everything but",
                    "all but",
                    "all but",
                    "everything but",
                    "no",
                    "everything except",
                    "anything except",
                    "all except",
                )
            )
            tag = "NEG" if lead in ("not", "no") else None
            if tag:  # no comma: "not the red balls, the blue ones" is a correction
                neg, unwanted = self.phrase_list(self.pick((1, 1, 2, 2, 3)), AND_ONLY)
                # often first: "not the boxes" (5 of 16,000 sentences started so, and one
                # retrain read that 'not' as nothing)
                frame = self.pick(self.framings) if r.random() < 0.5 else ""
                chunks = [(frame, "O"), (lead, "NEG"), *neg]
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

    def selector(self) -> list[Chunk]:
        """ "the small green balls", "the box in the top-left corner", "the first blue box
        you see", "agent 2, grab the red balls", "only one red box"."""
        r = self.r
        c, shape = self.pick(COLORS), self.pick(SHAPES)
        colour = [(self.color_word(c), c.upper())] if r.random() < 0.7 else []
        noun = (self.shape_word(shape, r.random() < 0.5), shape.upper())
        frame, verb = (self.pick(self.framings), "O"), self.verb()
        form = r.random()
        if form < 0.25:
            det = (self.pick(("the", "all the", "any", "every", "")), "O")
            return [frame, *verb, det, (self.pick(SIZES), "UNK"), *colour, noun,
                    (self.pick(SUFFIXES), "O")]  # fmt: skip
        if form < 0.55:
            return [frame, *verb, ("the", "O"), *colour, noun, *self.pick(PLACES),
                    (self.pick(SUFFIXES), "O")]  # fmt: skip
        if form < 0.75:
            tail = (self.pick(RANK_TAILS), "O")
            return [frame, *verb, ("the", "O"), (self.pick(RANKS), "UNK"), *colour, noun, tail]
        if form < 0.9:
            who = (self.pick(("agent", "robot", "bot", "drone")), "O")
            number = (self.pick(("1", "2", "3", "one", "two", "three", "7")), "UNK")
            body, _ = self.phrase_list(self.pick((1, 1, 2)))
            return [who, number, (self.pick((",", ":", "", "-")), "O"), *verb, *body,
                    (self.pick(SUFFIXES), "O")]  # fmt: skip
        return [frame, *verb, (self.pick(("only one", "just one", "exactly one")), "UNK"),
                *colour, noun, (self.pick(SUFFIXES), "O")]  # fmt: skip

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
            undone = max((i for i, (_, t) in enumerate(chunks) if t == "UNDO"), default=-1)
            spots = [i for i, (_, t) in enumerate(chunks)
                     if t in lx.COLOR_TAGS + lx.SHAPE_TAGS and i > undone]  # fmt: skip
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
        if form < 0.70:  # a choice of objects a task cannot express: size, place, rank
            return self.selector(), "selector"
        if form < 0.74:  # another action on objects
            body, _ = self.phrase_list(self.pick((1, 1, 2)))
            return [
                (self.pick(self.framings), "O"),
                (self.pick(OTHER_ACTIONS), "UNK"),
                *body,
                (self.pick(SUFFIXES), "O"),
            ], "other_action"
        if form < 0.86:  # partly understood: a good request and something else
            chunks, _, _ = self.request()
            tail = self.pick(UNK_TAILS).split(" ")
            words = [
                (w, "UNK" if w not in ("the", "a", "me", "your", "off", "on") else "O")
                for w in tail
            ]
            return [*chunks, (self.pick(("and", ", then", "and then")), "AND"), *words], "partial"
        if form < 0.88:  # "either the red balls or the blue boxes, not sure which yet"
            return self.undecided(), "undecided"
        if form < 0.92:  # a request taken back: "... but never mind, forget it"
            return self.cancelled(), "cancelled"
        # nothing left to collect
        lead = self.pick(("don't pick up", "do not collect", "ignore", "don't collect", "skip"))
        obj = self.pick(("anything", "everything", "any of them", "all objects"))
        tag = "O" if obj == "any of them" else "THING"
        if obj == "any of them":
            return [*neg_chunks(lead), ("any of", "O"), ("them", "O")], "nothing_left"
        return [(self.pick(self.framings), "O"), *neg_chunks(lead), (obj, tag)], "nothing_left"


SHARED = ("", "SHARED")  # marks a bare shape meant to share the colour before it


def _shares_colour(colour: Chunk, noun: Chunk, joiner: Chunk) -> bool:
    """The composer gives a bare shape after these three chunks the colour: "yellow balls
    and" (a shape, then one of compose.SHARING_JOINERS), "the red stuff," (any shape, then a
    comma or dash)."""
    j = lx.words(joiner[0])
    after_shape = len(j) == 1 and j[0] in SHARING_JOINERS and noun[1] in lx.SHAPE_TAGS
    after_thing = j in ([","], ["-"]) and noun[1] == "THING"
    return (after_shape or after_thing) and colour[1] in lx.COLOR_TAGS and joiner[1] == "AND"


def _break_shared_colours(chunks: list[Chunk]) -> list[Chunk]:
    """ "the" before every bare shape the composer would give the colour before it ("yellow
    balls and boxes", "the red stuff, boxes") that the generator did not mean so (not after
    ``SHARED``): other sites join phrases too, and a bare shape there is every colour."""
    out: list[Chunk] = []
    for chunk in chunks:
        # a shape that shares a colour has it said before it (the composer copies it there)
        said = [(i, c if c != SHARED else ("", "RED")) for i, c in enumerate(out)
                if (lx.words(c[0]) and c != ("-", "O")) or c == SHARED]  # fmt: skip
        if chunk[1] in lx.SHAPE_TAGS and out[-1:] != [SHARED]:
            if said and said[-1][1] == ("both", "O") and len(said) > 1:
                said = said[:-1]
            if len(said) >= 3 and _shares_colour(*(c for _, c in said[-3:])):
                out.append(("the", "O"))
        out.append(chunk)
    return [c for c in out if c != SHARED]


def _coloured_shape(chunks: list[Chunk]) -> str | None:
    """The shape of a phrase that is one colour right before one shape word, else None."""
    said = [t for text, t in chunks if t != "O" and lx.words(text)]
    if len(said) == 2 and said[0] in lx.COLOR_TAGS and said[1] in lx.SHAPE_TAGS:
        return said[1].lower()
    return None


def _first_tag(chunks: list[Chunk]) -> str:
    return next((t for text, t in chunks if t != "O" and lx.words(text)), "")


def _product(cs, shapes) -> set[tuple[str, str]]:
    return {(c, s) for c in cs for s in shapes}


# ---------------------------------------------------------------- noise
_TYPO_TAGS = (*lx.COLOR_TAGS, *lx.SHAPE_TAGS, "THING", "NEG", "EXC", "POS")


def _typo(word: str, r: random.Random) -> str:
    if len(word) < 3 or not word.isalpha():
        return word
    if len(word) == 3:  # "rd", "bx": texting
        return lx.skeleton(word) if r.random() < 0.15 else word
    if word.endswith("s") and r.random() < 0.1:  # "ballz", "boxez"
        return word[:-1] + "z"
    if r.random() < 0.08 and len(lx.skeleton(word)) >= 3:  # "grn", "bxs"
        return lx.skeleton(word)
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
        if not chunk_words and "\n" in text and ws and (ws[-1][-1].isalnum() or ws[-1] == ")"):
            chunk_words = [","]  # a line break between words: lx.words reads a comma
        for k, w in enumerate(chunk_words):
            if tag in _TYPO_TAGS and r.random() < typo_rate:
                typo = _typo(w, r)
                if tag == "POS" or lx.typo_class(typo) == tag:
                    w = typo
            elif tag == "O" and r.random() < typo_rate / 2 and len(w) >= 3 and w != "both":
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
    tries = dropped = 0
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
        text, ws, tags = _render(_break_shared_colours(chunks), r)
        if not ws or text in seen:
            continue
        if kinds is not None and split == "train" and set(kinds) >= HELDOUT_COMBINATION:
            continue
        got = compose(ws, tags)
        want_refused = kinds is None
        if got.refused != want_refused or (not want_refused and got.kinds != kinds):
            # A rare sentence the generator means one way and the composer reads another
            # (a pause splitting a colour list from its nouns, "the... pale blue... and
            # yellow ones, orbs"; "navy boxes, all of the boxes" read as one phrase said
            # twice) is dropped; more than 1 in 200 is a generator bug.
            dropped += 1
            if dropped <= n // 200:
                continue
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
