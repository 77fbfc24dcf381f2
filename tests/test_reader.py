"""The reader: words, lexicon hints, the composer, the corpus, readings and the trained
reader on the path the nodes use (text -> Reading)."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from findshape_language import lexicon as lx
from findshape_language.compose import compose
from findshape_language.corpus import HELDOUT_COLOR_WORDS, HELDOUT_COMBINATION, generate
from findshape_sim.instructions import InstructionFileError, load_instructions
from findshape_sim.reading import KINDS, Reading, kinds_of_targets
from findshape_sim.tasks import Task


def _compose(tagged: str):
    """'red/RED boxes/BOX' -> compose(words, tags)."""
    pairs = [p.rsplit("/", 1) for p in tagged.split()]
    return compose([w for w, _ in pairs], [t for _, t in pairs])


BALLS = {(c, "ball") for c in ("red", "blue", "green", "yellow")}
BOXES = {(c, "box") for c in ("red", "blue", "green", "yellow")}


@pytest.mark.parametrize("tagged, kinds", [
    # "other" with a noun ranges over that noun only
    ("leave/NEG the/O yellow/YELLOW boxes/BOX alone/O and/AND take/POS all/O the/O "
     "other/OTHER boxes/BOX", BOXES - {("yellow", "box")}),
    ("collect/POS the/O red/RED balls/BALL and/AND ignore/NEG the/O other/OTHER balls/BALL",
     {("red", "ball")}),
    # a negation after what it negates
    ("the/O rest/OTHER of/O the/O objects/THING can/O stay/NEG ;/AND just/O fetch/POS "
     "the/O green/GREEN boxes/BOX", {("green", "box")}),
    ("get/POS the/O red/RED balls/BALL ./AND everything/THING else/OTHER stays/NEG "
     "where/O it/O is/O", {("red", "ball")}),
    ("the/O boxes/BOX are/O not/NEG needed/O ,/AND collect/POS the/O balls/BALL", BALLS),
    ("collect/POS everything/THING ,/AND but/O the/O boxes/BOX can/O stay/NEG", BALLS),
    ("collect/POS the/O rest/OTHER -/AND everything/THING except/EXC the/O blue/BLUE "
     "balls/BALL", set(KINDS) - {("blue", "ball")}),
    # a noun right after "any shape" names it: "all the boxes" read with "all the"/THING
    ("collect/POS all/THING the/THING boxes/BOX except/EXC red/RED", BOXES - {("red", "box")}),
    # "ones" in a negation keeps its own scope
    ("don't/NEG grab/POS any/O balls/BALL ./AND boxes/BOX only/O ,/POS but/EXC not/EXC the/O "
     "blue/BLUE ones/ONES", BOXES - {("blue", "box")}),
    # "ones" refers back across parts of what to collect
    ("when/O you/O collect/POS the/O balls/BALL ,/AND don't/POS leave/POS out/POS the/O "
     "yellow/YELLOW ones/ONES", BALLS),
    ("ignore/NEG the/O boxes/BOX and/AND take/POS the/O red/RED ones/ONES", {("red", "ball")}),
    ("red/RED objects/THING and/AND blue/BLUE boxes/BOX",
     {("red", "ball"), ("red", "box"), ("blue", "box")}),
    ("every/O box/BOX that/REL is/REL red/RED", {("red", "box")}),
    ("red/RED or/AND blue/BLUE balls/BALL", {("red", "ball"), ("blue", "ball")}),
    ("go/POS to/POS the/O boxes/BOX ,/AND they/REL are/REL red/RED", {("red", "box")}),
    ("the/O boxes/BOX ,/AND the/O green/GREEN ones/ONES", {("green", "box")}),
    ("the/O red/RED boxes/BOX and/AND the/O blue/BLUE ones/ONES",
     {("red", "box"), ("blue", "box")}),
    ("red/RED balls/BALL and/AND blue/BLUE", {("red", "ball"), ("blue", "ball")}),
    ("everything/THING except/EXC the/O green/GREEN balls/BALL",
     set(KINDS) - {("green", "ball")}),
    ("not/NEG the/O red/RED ones/ONES", {k for k in KINDS if k[0] != "red"}),
    ("anything/THING but/EXC yellow/YELLOW", {k for k in KINDS if k[0] != "yellow"}),
    ("ignore/NEG the/O boxes/BOX and/AND collect/POS the/O red/RED balls/BALL",
     {("red", "ball")}),
    ("all/O balls/BALL which/REL aren't/EXC yellow/YELLOW", BALLS - {("yellow", "ball")}),
    ("everything/THING red/RED ,/AND and/AND the/O blue/BLUE boxes/BOX",
     {("red", "ball"), ("red", "box"), ("blue", "box")}),
    # exclusions take from the phrase before them, not from the whole sentence
    ("all/O balls/BALL except/EXC green/GREEN and/AND all/O boxes/BOX except/EXC blue/BLUE",
     set(KINDS) - {("green", "ball"), ("blue", "box")}),
    ("all/O balls/BALL but/EXC not/EXC the/O green/GREEN ones/ONES ,/AND plus/PLUS "
     "every/O blue/BLUE box/BOX", BALLS - {("green", "ball")} | {("blue", "box")}),
    ("every/O box/BOX that/REL isn't/EXC red/RED ,/AND and/AND also/PLUS the/O red/RED "
     "balls/BALL", BOXES - {("red", "box")} | {("red", "ball")}),
    ("the/O red/RED balls/BALL ,/AND and/AND any/O green/GREEN thing/THING that/REL "
     "isn't/EXC a/O ball/BALL", {("red", "ball"), ("green", "box")}),
    ("all/O the/O boxes/BOX ,/AND and/AND every/O ball/BALL besides/EXC the/O green/GREEN "
     "ones/ONES", set(KINDS) - {("green", "ball")}),
    ("all/O balls/BALL and/AND boxes/BOX except/EXC the/O green/GREEN ones/ONES",
     {k for k in KINDS if k[0] != "green"}),
    ("everything/THING but/EXC the/O red/RED ones/ONES ,/AND and/AND ignore/NEG the/O "
     "green/GREEN balls/BALL", {k for k in KINDS if k[0] != "red"} - {("green", "ball")}),
    ("ignore/NEG all/O the/O balls/BALL except/EXC the/O red/RED ones/ONES",
     BOXES | {("red", "ball")}),
    ("everything/THING except/EXC the/O red/RED balls/BALL and/AND the/O blue/BLUE "
     "boxes/BOX", set(KINDS) - {("red", "ball"), ("blue", "box")}),
    # the rest of what this composer reads
    ("grab/POS the/O non/NON -/O red/RED balls/BALL", BALLS - {("red", "ball")}),
    ("don't/POS leave/POS any/O red/RED objects/THING behind/O", {("red", "ball"), ("red", "box")}),
    ("no/NEG red/RED ,/AND no/NEG green/GREEN -/O collect/POS the/O rest/OTHER",
     {k for k in KINDS if k[0] in ("blue", "yellow")}),
    ("the/O balls/BALL which/REL are/REL red/RED or/AND blue/BLUE ,/AND and/AND the/O "
     "boxes/BOX which/REL are/REL green/GREEN", {("red", "ball"), ("blue", "ball"),
                                                 ("green", "box")}),
    ("balls/BALL :/REL red/RED ,/AND blue/BLUE ./AND boxes/BOX :/REL yellow/YELLOW",
     {("red", "ball"), ("blue", "ball"), ("yellow", "box")}),
    ("team/O pick/POS up/POS the/O balls/BALL ./AND the/O red/RED ones/ONES ./O",
     {("red", "ball")}),
    ("not/NEG the/O yellow/YELLOW ones/ONES ,/AND not/EXC the/O green/GREEN ones/ONES",
     {k for k in KINDS if k[0] in ("red", "blue")}),
    ("all/O the/O balls/BALL plus/PLUS the/O green/GREEN boxes/BOX ,/AND but/EXC no/EXC "
     "red/RED balls/BALL", BALLS - {("red", "ball")} | {("green", "box")}),
    ("every/O object/THING that's/REL neither/EXC red/RED nor/AND a/O ball/BALL",
     BOXES - {("red", "box")}),
    ("red/RED ,/AND blue/BLUE and/AND green/GREEN balls/BALL",
     {("red", "ball"), ("blue", "ball"), ("green", "ball")}),
    # a second predicate on the same noun: either one
    ("anything/THING that's/REL a/O box/BOX or/AND is/REL red/RED ,/AND pick/POS it/O up/POS",
     BOXES | {("red", "ball")}),
    ("everything/THING that/REL is/REL blue/BLUE or/AND is/REL a/O ball/BALL",
     BALLS | {("blue", "box")}),
    ("grab/POS the/O balls/BALL (/REL red/RED ones/ONES only/O )/AND", {("red", "ball")}),
    ("all/O the/O objects/THING that/REL are/REL balls/BALL and/AND are/REL yellow/YELLOW",
     {("yellow", "ball")}),  # "and": both
    # ", and" is one joiner: a colour list set off by dashes stays on its noun
    ("i/O want/POS the/O balls/BALL -/REL red/RED ,/AND green/GREEN ,/AND and/AND "
     "yellow/YELLOW -/AND and/AND the/O blue/BLUE boxes/BOX",
     BALLS - {("blue", "ball")} | {("blue", "box")}),
    # "all the red stuff" read with "all the"/THING: one phrase
    ("all/THING the/THING red/RED stuff/THING except/EXC the/O balls/BALL ,/AND and/AND "
     "all/THING the/THING yellow/YELLOW stuff/THING except/EXC the/O boxes/BOX",
     {("red", "box"), ("yellow", "ball")}),
    # after a comma in an exclusion, what it cannot take from is added
    ("get/POS all/O the/O balls/BALL except/EXC the/O red/RED one/ONES ,/AND and/AND the/O "
     "blue/BLUE boxes/BOX", BALLS - {("red", "ball")} | {("blue", "box")}),
    ("pick/POS up/POS the/O balls/BALL ,/AND all/O of/O them/O except/EXC green/GREEN ,/AND "
     "and/AND the/O boxes/BOX ,/AND only/O the/O green/GREEN ones/ONES",
     BALLS - {("green", "ball")} | {("green", "box")}),
    ("everything/THING except/EXC the/O red/RED balls/BALL ,/AND and/AND the/O blue/BLUE "
     "boxes/BOX", set(KINDS) - {("red", "ball"), ("blue", "box")}),
    # "nothing else", "none of", "nothing red" negate; a pause is no sentence end
    ("your/O job/O is/O the/O blue/BLUE balls/BALL ./AND nothing/NEG else/OTHER ./O",
     {("blue", "ball")}),
    ("nothing/NEG red/RED ,/AND nothing/NEG blue/BLUE ./AND everything/THING else/OTHER ,/O "
     "yes/O", {k for k in KINDS if k[0] in ("green", "yellow")}),
    ("none/NEG of/NEG the/O boxes/BOX ,/POS just/O the/O yellow/YELLOW balls/BALL",
     {("yellow", "ball")}),
    ("get/POS the/O balls/BALL and/AND do/NEG not/NEG \u2026/O take/POS the/O other/OTHER "
     "objects/THING", BALLS),
    # a bare shape right after "and" shares the colour before it; after "the" it does not
    ("yellow/YELLOW balls/BALL and/AND boxes/BOX ,/AND and/AND the/O blue/BLUE balls/BALL",
     {("yellow", "ball"), ("yellow", "box"), ("blue", "ball")}),
    ("red/RED and/AND blue/BLUE balls/BALL or/AND boxes/BOX",
     {(c, s) for c in ("red", "blue") for s in ("ball", "box")}),
    ("the/O yellow/YELLOW balls/BALL and/AND the/O boxes/BOX", BOXES | {("yellow", "ball")}),
    ("yellow/YELLOW balls/BALL and/AND boxes/BOX that/REL are/REL red/RED",
     {("yellow", "ball"), ("red", "box")}),
    ("everything/THING except/EXC red/RED balls/BALL and/AND boxes/BOX",
     {k for k in KINDS if k[0] != "red"}),
    # ... and the shapes set off after a coloured any-shape noun name its shapes
    ("the/O blue/BLUE items/THING ,/AND both/O balls/BALL and/AND boxes/BOX",
     {("blue", "ball"), ("blue", "box")}),
    ("all/O the/O yellow/YELLOW stuff/THING ,/AND balls/BALL and/AND boxes/BOX",
     {("yellow", "ball"), ("yellow", "box")}),
    # a self-correction: what follows the last one counts
    ("grab/POS the/O red/RED balls/BALL -/O no/UNDO wait/UNDO ,/UNDO not/NEG the/O red/RED "
     "balls/BALL ,/POS the/O blue/BLUE ones/ONES", {("blue", "ball")}),
    ("collect/POS the/O blue/BLUE boxes/BOX ./O actually/UNDO no/UNDO ,/UNDO make/UNDO "
     "that/UNDO the/O yellow/YELLOW boxes/BOX instead/O", {("yellow", "box")}),
])  # fmt: skip
def test_composer_reads_structure(tagged, kinds):
    got = _compose(tagged)
    assert not got.refused, got.refusal
    assert set(got.kinds) == kinds


@pytest.mark.parametrize("tagged, kinds", [
    # a ';' before "everything else" ends a negation; "or anything else" does not
    ("avoid/NEG the/O yellow/YELLOW boxes/BOX ;/AND everything/THING else/OTHER is/O "
     "fair/O game/O", (BALLS | BOXES) - {("yellow", "box")}),
    ("nothing/NEG red/RED ,/AND and/AND no/NEG balls/BALL ;/AND everything/THING "
     "else/OTHER", BOXES - {("red", "box")}),
    ("don't/NEG take/POS the/O red/RED balls/BALL or/AND anything/THING else/OTHER", set()),
    ("no/NEG green/GREEN ,/AND everything/THING else/OTHER ./AND collect/POS it/POS all/O",
     {k for k in BALLS | BOXES if k[0] != "green"}),
    # a restriction after what it restricts keeps what both name
    ("collect/POS the/O boxes/BOX ,/AND but/EXC only/O the/O yellow/YELLOW and/AND "
     "green/GREEN ones/ONES", {("yellow", "box"), ("green", "box")}),
    ("every/O colour/O except/EXC red/RED ,/AND but/EXC only/O boxes/BOX",
     BOXES - {("red", "box")}),
    ("collect/POS all/O colours/O but/EXC green/GREEN ,/AND balls/BALL only/O ./O",
     BALLS - {("green", "ball")}),
    # ... unless the two name nothing in common: then it is a list
    ("collect/POS the/O red/RED balls/BALL and/AND only/O the/O blue/BLUE boxes/BOX",
     {("red", "ball"), ("blue", "box")}),
    # a colour before a final "only" may end a colour list: no restriction
    ("bring/POS everything/THING that/REL aren't/EXC blue/BLUE ,/AND green/GREEN only/O",
     {k for k in BALLS | BOXES if k[0] in ("red", "yellow")}),
    # an exclusion of a negated relative takes what is not of its colours
    ("all/O the/O balls/BALL except/EXC any/O that/REL aren't/EXC red/RED", {("red", "ball")}),
    ("every/O box/BOX except/EXC the/O ones/ONES that/REL are/EXC not/EXC green/GREEN",
     {("green", "box")}),
    ("everything/THING except/EXC the/O balls/BALL that/REL aren't/EXC blue/BLUE",
     BOXES | {("blue", "ball")}),
    ("all/O the/O balls/BALL except/EXC any/O that/REL aren't/EXC red/RED ,/AND and/AND "
     "the/O blue/BLUE boxes/BOX", {("red", "ball"), ("blue", "box")}),
    # shapes set off after a coloured "ones" with no shape before it say what the ones are
    ("the/O green/GREEN ones/ONES ,/AND balls/BALL and/AND boxes/BOX alike/O",
     {("green", "ball"), ("green", "box")}),
    ("the/O green/GREEN ones/ONES ,/AND balls/BALL", {("green", "ball")}),
    # ... also past words that ask nothing before the comma
    ("collect/POS all/O the/O red/RED ones/ONES before/O then/O ,/AND balls/BALL and/AND "
     "boxes/BOX alike/O", {("red", "ball"), ("red", "box")}),
    ("the/O blue/BLUE ones/ONES for/O the/O depot/O ,/AND boxes/BOX", {("blue", "box")}),
    # ... but not past them after the comma: "both kinds of cubes" is every cube
    ("every/O blue/BLUE things/THING ,/AND both/O kinds/O of/O cubes/BOX", BOXES | {
        ("blue", "ball")}),
    # "non" before a shape: the other shape
    ("non/NON -/O box/BOX objects/THING", BALLS),
    ("the/O red/RED non/NON -/O ball/BALL things/THING", {("red", "box")}),
    # "the other blue things": the others of those colours
    ("avoid/NEG the/O blue/BLUE balls/BALL but/AND collect/POS all/O the/THING other/OTHER "
     "blue/BLUE things/THING", {("blue", "box")}),
    ("skip/NEG the/O red/RED boxes/BOX ,/AND take/POS every/O other/OTHER red/RED or/AND "
     "green/GREEN box/BOX", {("green", "box")}),
    # a shape word as an adjective of "things" / "ones"
    ("round/BALL things/BALL that/REL are/REL red/RED", {("red", "ball")}),
    ("the/O round/BALL red/RED things/THING", {("red", "ball")}),
    ("square/BOX ones/BOX", BOXES),
    # after a self-correction "ones" keeps the one shape taken back
    ("round/POS up/POS every/O yellow/YELLOW crate/BOX ,/O oh/O and/AND scratch/UNDO "
     "that/UNDO ,/UNDO the/O green/GREEN ones/ONES instead/O", {("green", "box")}),
    ("red/RED balls/BALL and/AND blue/BLUE boxes/BOX -/O no/UNDO wait/UNDO ,/UNDO the/O "
     "green/GREEN ones/ONES", {("green", "ball"), ("green", "box")}),
    # ... and a two-word shape is one noun wherever it stands
    ("collect/POS the/O red/RED boxes/BOX ;/AND don't/NEG collect/POS any/O other/OTHER "
     "square/BOX things/BOX", {("red", "box")}),
    ("not/NEG the/O blue/BLUE square/BOX things/BOX ;/POS the/O yellow/YELLOW ones/ONES",
     {("yellow", "box")}),
    ("the/O boxy/BOX yellow/YELLOW things/THING which/REL aren't/EXC yellow/YELLOW", set()),
    # shared colours reach past the words that shade them ("dark yellow")
    ("any/O blue/BLUE or/AND dark/O yellow/YELLOW ones/ONES ,/AND both/O balls/BALL and/AND "
     "boxes/BOX", {(c, s) for c in ("blue", "yellow") for s in ("ball", "box")}),
    ("any/O red/RED &/AND forest/O green/GREEN ones/ONES -/AND both/O boxes/BOX &/AND "
     "balls/BALL", {(c, s) for c in ("red", "green") for s in ("ball", "box")}),
    # what the ones are, in parentheses or after "the" ("the yellow ones, the balls i mean");
    # not after an any-shape noun ("the yellow stuff, the boxes" lists the boxes)
    ("collect/POS the/O yellow/YELLOW ones/ONES (/AND balls/BALL and/AND boxes/BOX )/O ,/AND "
     "plus/PLUS the/O blue/BLUE boxes/BOX", {("yellow", "ball"), ("yellow", "box"),
                                             ("blue", "box")}),
    ("go/POS get/POS the/O yellow/YELLOW ones/ONES ,/AND the/O balls/BALL i/O mean/O",
     {("yellow", "ball")}),
    ("i/O need/POS the/O yellow/YELLOW stuff/THING ,/AND the/O boxes/BOX", BOXES | {
        ("yellow", "ball")}),
    # colours under their shape: "Boxes - red. Balls - blue and green."
    ("boxes/BOX -/REL red/RED ./AND balls/BALL -/REL blue/BLUE and/AND green/GREEN ./O",
     {("red", "box"), ("blue", "ball"), ("green", "ball")}),
    # a corrected shape: one shape however many colours; none after two shapes
    ("not/NEG the/O red/RED balls/BALL or/AND the/O blue/BLUE balls/BALL ,/POS the/O "
     "green/GREEN ones/ONES", {("green", "ball")}),
    ("not/NEG the/O red/RED balls/BALL ,/AND blue/BLUE boxes/BOX or/AND green/GREEN "
     "boxes/BOX ,/POS the/O yellow/YELLOW ones/ONES", {("yellow", "ball"), ("yellow", "box")}),
    # a correction that only takes something off keeps the rest, however "no" is tagged
    ("collect/POS the/O yellow/YELLOW balls/BALL and/AND the/O green/GREEN ones/ONES too/O "
     "-/AND no/UNDO ,/UNDO forget/NEG the/O green/GREEN ones/ONES", {("yellow", "ball")}),
    ("collect/POS the/O yellow/YELLOW balls/BALL and/AND the/O green/GREEN ones/ONES too/O "
     "-/AND no/O ,/O forget/NEG the/O green/GREEN ones/ONES", {("yellow", "ball")}),
    ("all/O balls/BALL ./AND actually/UNDO ,/UNDO don't/NEG take/POS the/O red/RED ones/ONES",
     BALLS - {("red", "ball")}),
    ("red/RED balls/BALL ./AND scratch/UNDO that/UNDO ,/O ignore/NEG the/O red/RED "
     "balls/BALL", set()),
    ("red/RED balls/BALL -/AND no/UNDO wait/UNDO ,/O not/NEG the/O red/RED balls/BALL ,/POS "
     "the/O blue/BLUE ones/ONES", {("blue", "ball")}),
    # a verb right after its noun starts no new part: what follows still narrows the noun
    ("i/POS need/POS boxes/BOX loaded/POS -/AND the/O blue/BLUE ones/ONES and/AND the/O "
     "green/GREEN ones/ONES", {("blue", "box"), ("green", "box")}),
    ("get/POS the/O balls/BALL grab/POS the/O red/RED boxes/BOX", BALLS | {("red", "box")}),
    # colours between a bare noun and "also" are the noun's
    ("pick/POS up/POS the/O balls/BALL ,/AND both/O blue/BLUE and/AND green/GREEN ,/PLUS "
     "and/PLUS also/PLUS every/O red/RED box/BOX", {("blue", "ball"), ("green", "ball"),
                                                  ("red", "box")}),
    ("red/RED balls/BALL ,/AND plus/PLUS blue/BLUE", {("red", "ball"), ("blue", "ball")}),
    # shapes right after a question about coloured "ones" say what the ones are
    ("picking/POS up/POS the/O blue/BLUE ones/ONES ?/O balls/BALL and/AND boxes/BOX both/O",
     {("blue", "ball"), ("blue", "box")}),
    ("get/POS the/O red/RED ones/ONES ?/O the/O balls/BALL", {("red", "ball")}),
    # a choice of order is no choice of what
    ("collect/POS the/O balls/BALL in/O any/O order/O you/O like/POS", BALLS),
    # both shapes named bare after a colour say what "anything" covers, not "add everything"
    ("anything/THING grn/GREEN ,/AND balls/BALL or/AND crates/BOX",
     {("green", "ball"), ("green", "box")}),
    ("everything/THING that's/REL red/RED ,/AND balls/BALL or/AND boxes/BOX ,/O doesn't/O "
     "matter/O", {("red", "ball"), ("red", "box")}),
    ("red/RED boxes/BOX ,/AND balls/BALL", {("red", "box")} | BALLS),
])  # fmt: skip
def test_composer_reads_new_forms(tagged, kinds):
    got = _compose(tagged)
    if not kinds:
        assert got.refused and "nothing to collect" in got.refusal
        return
    assert not got.refused, got.refusal
    assert set(got.kinds) == kinds


@pytest.mark.parametrize("tagged, words", [
    ("collect/POS the/O purple/UNK_COLOR balls/BALL", ["'purple'", "red, blue, green"]),
    ("pick/POS up/POS the/O triangles/UNK_SHAPE", ["'triangles'", "balls and boxes"]),
    ("how/Q many/Q red/RED boxes/BOX", ["question"]),
    ("go/O left/O", ["not a request"]),
    ("paint/UNK the/O red/RED boxes/BOX", ["'paint'"]),
    ("don't/NEG pick/NEG up/NEG anything/THING", ["nothing to collect"]),
    ("nothing/NEG else/OTHER", ["nothing to collect"]),
    ("pick/POS up/POS three/UNK red/RED balls/BALL", ["'three'", "number"]),
    ("collect/POS the/O small/UNK green/GREEN balls/BALL", ["'small'", "size"]),
    ("grab/POS the/O ball/BALL closest/UNK to/O agent/O 2/UNK", ["'closest', '2'", "agent"]),
    ("red/RED balls/BALL -/O scratch/UNDO that/UNDO", ["not a request"]),
    ("do/O your/O thing/THING ./O", ["'your thing'"]),
    # "that" alone takes nothing back
    ("leave/NEG the/O balls/BALL ,/AND take/POS the/O boxes/BOX ./AND except/EXC the/O "
     "green/GREEN box/BOX ,/O leave/NEG that/UNDO one/ONES too/O", ["'that'", "not sure"]),
    ("the/O yellow/YELLOW objects/THING and/AND ,/AND on/O top/PLUS of/O that/UNDO ,/O "
     "the/O red/RED boxes/BOX", ["'that'", "not sure"]),
    ("i/O was/O going/O to/O ask/O for/O the/O blue/BLUE boxes/BOX ,/AND but/O never/UNDO "
     "mind/UNDO ,/UNDO forget/UNDO it/UNDO", ["not a request", "taken back"]),
    # "ones" with nothing to say what they are is not everything
    ("collect/POS the/O ones/ONES i/O mentioned/O earlier/O", ["which ones"]),
    # a choice left open is not a request for both
    ("collect/POS either/O the/O red/RED balls/BALL or/AND the/O blue/BLUE boxes/BOX ,/O "
     "not/UNK sure/UNK which/UNK yet/UNK", ["can't tell which", "'not', 'sure', 'which'"]),
    # however the words are tagged: the choice of what to collect left to the fleet
    ("grab/POS some/O balls/BALL ,/AND whichever/O colour/O you/O like/POS", ["can't tell"]),
    ("pick/POS up/POS whatever/THING you/O want/POS", ["choice is left"]),
])  # fmt: skip
def test_composer_refuses_with_a_reason(tagged, words):
    got = _compose(tagged)
    assert got.refused and not got.kinds
    for w in words:
        assert w in got.refusal


def test_a_request_typed_without_spaces_is_split_into_listed_words():
    assert lx.words("pickupallthegreenballs") == ["pickup", "all", "the", "green", "balls"]
    assert lx.words("pickup bluebals asap") == ["pickup", "blue", "bals", "asap"]
    assert lx.words("Collect RedBoxesAndBlueBalls!")[1:6] == ["red", "boxes", "and", "blue",
                                                             "balls"]  # fmt: skip
    # not when a piece is unlisted or nothing collectable is named
    assert lx.words("supercalifragilistic") == ["supercalifragilistic"]
    assert lx.words("pleasethankyou okay") == ["pleasethankyou", "okay"]


def test_words_and_typo_hints():
    assert lx.words("Red-balls,green  BOXES!!") == ["red", "-", "balls", ",", "green", "boxes",
                                                    "!", "!"]  # fmt: skip
    assert lx.words("collect...the \u2026 boxes \u2014 red\u2013blue") == [
        "collect", "\u2026", "the", "\u2026", "boxes", "-", "red", "-", "blue"]  # fmt: skip
    # a line break between words separates as a comma does (lists typed one per line)
    assert lx.words("collect:\nall balls\r\nyellow boxes\n\n- red") == [
        "collect", ":", "all", "balls", ",", "yellow", "boxes", ",", "-", "red"]  # fmt: skip
    assert lx.words("Task list\n- anything blue\n- green balls") == [  # bullets
        "task", "list", ",", "-", "anything", "blue", ",", "-", "green", "balls"]  # fmt: skip
    from findshape_language.text import normalize_instruction

    assert normalize_instruction(" collect:\r\n\n all   balls \n\t yellow boxes \n") == (
        "collect:\nall balls\nyellow boxes")  # fmt: skip
    # a colour run into its noun is split; emphasis by full stops is one sentence
    assert lx.words("redballs and purplecones") == ["red", "balls", "and", "purple", "cones"]
    assert lx.words("pickupthe boxes") == ["pickupthe", "boxes"]
    assert lx.words("PLEASE. PICK. UP. THE. RED. BOXES.") == [
        "please", "pick", "up", "the", "red", "boxes", "."]  # fmt: skip
    assert lx.words("Red box. Green ball.") == ["red", "box", ".", "green", "ball", "."]
    assert lx.typo_class("yelow") == "YELLOW"
    assert lx.typo_class("bxoes") == "BOX"
    assert lx.typo_class("red") is None  # listed words are not typos
    assert lx.one_edit_apart("grean", "green") and not lx.one_edit_apart("gren", "grain")
    assert len(lx.hint_features(["the", "blu", "ballz"])[0]) == lx.HINT_FEATURES


def test_corpus_checks_itself_and_keeps_held_out_parts_out_of_training():
    train = generate(600, seed=3, split="train")
    again = generate(600, seed=3, split="train")
    assert [e.text for e in train] == [e.text for e in again]  # deterministic
    held_words = {w for ws in HELDOUT_COLOR_WORDS.values() for w in ws}
    assert not any(held_words & set(e.words) for e in train)
    assert not any(e.kinds and e.kinds >= HELDOUT_COMBINATION for e in train)
    assert {e.kinds is None for e in train} == {True, False}
    held = generate(600, seed=3, split="heldout")
    assert any(held_words & set(e.words) for e in held)
    for e in train[:50]:  # the gold tags compose to the example's meaning
        got = compose(e.words, e.tags)
        assert got.refused == (e.kinds is None)


def test_corpus_has_lists_and_refuses_counts():
    train = generate(3000, seed=1, split="train")
    counts = [e for e in train if e.category == "count"]
    lists = [e for e in train if e.category == "list"]
    assert counts and all(e.kinds is None and "UNK" in e.tags for e in counts)
    assert lists and all(e.kinds for e in lists)  # "1. blue balls 2. ...", "six things: ..."


def test_typo_of_a_doubled_letter_breaks_a_tie():
    # "bals" is one edit from "balls" and from "bags" (an unknown shape): a doubled letter
    # typed once is the likelier slip; a tie of other edits stays unread
    assert lx.typo_class("bals") == "BALL" and lx.typo_class("gren") == "GREEN"
    assert lx.typo_class("bags") is None and lx.doubled_letter_apart("bals", "balls")
    assert not lx.doubled_letter_apart("bals", "bags")


def test_a_word_without_its_vowels_is_the_word_it_spells():
    # "cn u get the grn bxs": operators drop vowels; the consonants must name one class
    assert lx.skeleton("yellow") == "ylw" and lx.skeleton("boxes") == "bxs"
    assert [lx.typo_class(w) for w in ("grn", "bxs", "yllw", "blls", "cllct")] == [
        "GREEN", "BOX", "YELLOW", "BALL", "POS"]  # fmt: skip
    assert lx.typo_class("blck") is None  # "black" (no colour here) or "block": unread
    assert lx.typo_class("gren") == "GREEN"  # a word with a vowel is not read this way
    # two letters ("get rd bxs"): only a colour or a shape, and only one of them
    assert [lx.typo_class(w) for w in ("rd", "bx", "bl", "th", "cn", "my")] == [
        "RED", "BOX", None, None, None, None]  # fmt: skip


def test_corpus_has_taken_back_requests_pointing_and_shape_phrases():
    train = generate(3000, seed=1, split="train")
    cancelled = [e for e in train if e.category == "cancelled"]
    pointed = [e for e in train if e.category == "pointed"]
    assert cancelled and all(e.kinds is None and "UNDO" in e.tags for e in cancelled)
    assert pointed and all(e.kinds and "Q" not in e.tags for e in pointed)
    ws = lx.words("round things, square ones, round up, squares, forget it")
    hints = {w: h for w, (h, _) in zip(ws, lx.hints(ws), strict=True)}
    assert hints["things"] == "BALL" and hints["ones"] == "BOX" and hints["up"] == "POS"
    assert hints["squares"] == "UNK_SHAPE" and hints["it"] == "UNDO"


def test_corpus_has_radio_talk_recollections_conditions_and_any_shape_tails():
    # operator_k's radio talk ("Base to fleet: ... Over."), "i think it was the green balls
    # they wanted? yeah.", "if it's red and it's a box, pick it up", "collect blue. Both shapes."
    train = generate(4000, seed=2, split="train")
    by = {c: [e for e in train if e.category == c]
          for c in ("recalled", "any_shape", "any_colour", "condition")}  # fmt: skip
    assert all(by.values()) and all(e.kinds for es in by.values() for e in es)
    assert all(len({c for c, _ in e.kinds}) < 4 for e in by["any_shape"])
    assert all(len({s for _, s in e.kinds}) == 1 for e in by["any_colour"])
    radio = [e for e in train if e.kinds and {"acknowledge", "standby"} & set(e.words)]
    assert radio and all(e.tags[e.words.index(w)] == "O" for e in radio
                         for w in ("acknowledge", "standby") if w in e.words)  # fmt: skip


def test_corpus_has_open_choices_parts_taken_off_and_colours_under_shapes():
    # operator_l: "collect either the red balls or the blue boxes, not sure which yet"
    # (refused), "Grab the red balls and the green balls. Actually forget the green balls.",
    # "Boxes - red. Balls - blue and green.", lists one item per line
    train = generate(6000, seed=4, split="train")
    undecided = [e for e in train if e.category == "undecided"]
    assert undecided and all(e.kinds is None and "UNK" in e.tags for e in undecided)
    taken = [e for e in train if e.category == "exclusion" and {"actually", "forget"} <= set(
        e.words) and "NEG" in e.tags and e.kinds]  # fmt: skip
    assert taken
    shaped = [e for e in train if e.category == "list" and any(
        t in lx.SHAPE_TAGS and e.tags[i + 1] == "REL" and e.words[i + 1] in ("-", ":", "=")
        for i, t in enumerate(e.tags[:-1]))]  # fmt: skip
    assert shaped and all(e.kinds for e in shaped)
    assert any("\n" not in e.text and "," in e.words for e in train)


def test_every_set_of_kinds_is_a_task_of_at_most_four_targets():
    for n in range(1, 9):
        for kinds in itertools.combinations(KINDS, n):
            task = Task.from_kinds(kinds)
            assert len(task.targets) <= 4
            named = {(c, s) for c, s in kinds}
            assert kinds_of_targets([t.to_json() for t in task.targets]) == named


def test_reading_round_trip_and_table_layout():
    from findshape_policy.model import TABLE_COLORS, TABLE_SHAPES
    from findshape_sim.constants import COLOR_NAMES, OBJECT_NAMES

    r = Reading("grab red stuff and blue boxes",
                kinds=(("red", "ball"), ("red", "box"), ("blue", "box")))  # fmt: skip
    assert r.words == "collecting: red objects, blue boxes"
    assert r.sentence() == "collect the red objects and the blue boxes"
    assert Reading.from_json(r.to_json()) == r
    table = r.table()
    for i, s in enumerate(TABLE_SHAPES):
        for j, c in enumerate(TABLE_COLORS):
            assert table[i, j] == ((COLOR_NAMES[c], OBJECT_NAMES[s]) in r.kinds)
    with pytest.raises(ValueError, match="either kinds or a refusal"):
        Reading("x")
    with pytest.raises(ValueError, match="unknown kinds"):
        Reading("x", kinds=(("purple", "ball"),))
    with pytest.raises(ValueError, match="not a reading"):
        Reading.from_json('{"kinds": []}')


def test_instruction_files_skip_refusal_entries(tmp_path):
    f = tmp_path / "mixed.json"
    f.write_text(json.dumps([
        {"instruction": "bring me every crimson orb", "targets": [{"shape": "ball",
                                                                   "color": "red"}]},
        {"instruction": "make me a sandwich", "expect": "refuse"},
    ]))  # fmt: skip
    s = load_instructions(f)
    assert len(s.entries) == 1 and s.refusals == ["make me a sandwich"]
    f.write_text(json.dumps([{"instruction": "x", "expect": "maybe"}]))
    with pytest.raises(InstructionFileError, match="refusal entry"):
        load_instructions(f)


# ----------------------------------------------------------------------------- trained
@pytest.fixture(scope="module")
def reader():
    from findshape_language.reader import load_reader

    return load_reader()


@pytest.mark.parametrize("text, kinds", [
    ("Team, I need every red box picked up, and grab the blue balls too",
     {("red", "box"), ("blue", "ball")}),
    ("Blue balls only, please", {("blue", "ball")}),
    ("go to the boxes, they are red", {("red", "box")}),
    ("move towards the yellow balls", {("yellow", "ball")}),
    ("GRAB THE BLU BALLZ!!", {("blue", "ball")}),
    ("fetch the crimson cubes", {("red", "box")}),
    ("everything except the green balls", set(KINDS) - {("green", "ball")}),
    ("Collect the blue boxes. Actually no, make that the yellow boxes instead.",
     {("yellow", "box")}),
    ("Yellow balls and boxes, and the blue balls too.",
     {("yellow", "ball"), ("yellow", "box"), ("blue", "ball")}),
    ("First, grab the red balls, then the blue boxes.", {("red", "ball"), ("blue", "box")}),
    ("collect:\nall balls\nall green items\nyellow boxes",
     BALLS | {("green", "box"), ("yellow", "box")}),
    # operator_m's: words run together, emphasis by full stops, "leave ... alone"
    ("redballs and blueboxes", {("red", "ball"), ("blue", "box")}),
    ("PLEASE. PICK. UP. THE. RED. BOXES.", {("red", "box")}),
    ("Grab every box, leave the green ones alone.", BOXES - {("green", "box")}),
    # operator_n's: "al", "1s", "idk", "hold on" listed; a participle after its noun
    ("get da green 1s", {("green", "ball"), ("green", "box")}),
    ("collect al the cubes", BOXES),
    ("I need boxes loaded - the blue ones and the green ones, nothing else.",
     {("blue", "box"), ("green", "box")}),
    # operator_o's: context words listed, both shapes restated, run-on words, "make it",
    # "can you ...?" as a request, bracketed list labels
    ("The customer wants the red balls gathered up before the end of the shift, so let's "
     "get those.", {("red", "ball")}),
    ("anything grn, balls or crates", {("green", "ball"), ("green", "box")}),
    ("pickupallthegreenballs", {("green", "ball")}),
    ("red crates, chop chop", {("red", "box")}),
    ("Grab the blue boxes. Actually, scratch that, make it yellow boxes.", {("yellow", "box")}),
    ("Can you get each box?", BOXES),
    ("(a) red balls (b) blue boxes", {("red", "ball"), ("blue", "box")}),
    # operator_p's: call signs, reasons from open pools, "status is green", "whatever's",
    # "no wait", "-coloured", run-together typos, asides in brackets, "skip X, just Y"
    ("Unit 3, collect the green boxes when you're done charging.", {("green", "box")}),
    ("Echo team, grab the blue boxes, QA flagged them.", {("blue", "box")}),
    ("Pick up the red boxes and the green boxes, we're restocking the shelves.",
     {("red", "box"), ("green", "box")}),
    ("Status is green, proceed: collect yellow boxes.", {("yellow", "box")}),
    ("yellow boxes, red boxes, and whatever's blue",
     {("yellow", "box"), ("red", "box"), ("blue", "box"), ("blue", "ball")}),
    ("Blue balls, no wait, red balls.", {("red", "ball")}),
    ("Get the lemon-coloured spheres.", {("yellow", "ball")}),
    ("pickup bluebals asap", {("blue", "ball")}),
    ("Pick up the balls (all colours) and the red boxes.", BALLS | {("red", "box")}),
    ("No boxes, just balls. All of the balls.", BALLS),
])  # fmt: skip
def test_shipped_reader_reads_operator_language(reader, text, kinds):
    r = reader.read(text)
    assert not r.refused, r.refusal
    assert set(r.kinds) == kinds
    assert r.table().sum() == len(kinds)


_CANON_PHRASES = [
    *[(f"{c} {s}", {(c, k)}) for c in ("red", "blue", "green", "yellow")
      for s, k in (("balls", "ball"), ("boxes", "box"))],
    ("balls", BALLS), ("boxes", BOXES),
    *[(f"{c} objects", {(c, "ball"), (c, "box")}) for c in ("red", "green")],
]  # fmt: skip


@pytest.mark.parametrize("verb", ["collect", "pick up", "grab", "find", "go and collect"])
def test_shipped_reader_reads_every_plain_request(reader, verb):
    """What tests, docs and operators send first: a verb, a determiner and one phrase. A
    retrained tagger once refused "collect the balls" as unsure of 'the' (0.25 NEG)."""
    wrong = []
    for det, (phrase, kinds) in itertools.product(("the", "all the", ""), _CANON_PHRASES):
        text = " ".join(w for w in (verb, det, phrase) if w)
        r = reader.read(text)
        if r.refused or set(r.kinds) != kinds:
            wrong.append((text, r.words))
    assert not wrong, wrong


def test_an_ensemble_reads_the_mean_of_its_members(tmp_path):
    import torch
    from safetensors.torch import save_file

    from findshape_language.reader import Reader, TaggerEnsemble, WordTagger

    torch.manual_seed(0)
    members = [WordTagger(8, 16, 2).eval() for _ in range(3)]
    x, h = torch.randn(2, 5, 8), torch.randn(2, 5, lx.HINT_FEATURES)
    mask = torch.ones(2, 5, dtype=torch.bool)
    mask[1, 3:] = False  # a shorter sentence, padded
    with torch.inference_mode():  # the batched path over stacked weights
        mean = torch.stack([m(x, h, mask).softmax(-1) for m in members]).mean(0)
        got = TaggerEnsemble(members).eval()(x, h, mask).softmax(-1)
    assert torch.allclose(got[mask], mean[mask], atol=1e-5)

    # a reader folder from before ensembles (one tagger, no "members") still loads
    save_file(members[0].state_dict(), str(tmp_path / "tagger.safetensors"))
    cfg = {"encoder": {"name_or_path": "default", "max_tokens": 256},
           "tagger": members[0].config_dict()}  # fmt: skip
    (tmp_path / "config.json").write_text(json.dumps(cfg))

    class Enc:  # loading needs no encoder when one is given
        model_dim = 8

    loaded = Reader.load(tmp_path, encoder=Enc())
    assert len(loaded.tagger.members) == 1
    with torch.inference_mode():
        one = loaded.tagger(x, h, mask).softmax(-1)
        assert torch.allclose(one[mask], members[0](x, h, mask).softmax(-1)[mask], atol=1e-5)


def test_a_reading_resting_on_no_known_word_is_refused():
    from findshape_language.reader import decide, unlisted_words

    def sure(ws, tags):
        probs = np.full((len(ws), len(lx.TAGS)), 1e-6)
        for i, t in enumerate(tags):
            probs[i, lx.TAG_INDEX[t]] = 1.0
        return decide(ws, probs, 0.2, unlisted_words(ws))[0]

    got = sure(["flarb", "the", "zibble", "quox"], ["POS", "O", "POS", "BOX"])
    assert got.refused and "'quox'" in got.refusal
    assert sure(["grab", "the", "quox"], ["POS", "O", "BOX"]).kinds == frozenset(BOXES)


def _decide(ws, tags, second=None):
    """decide() on tags read with certainty, but for ``second``: (word index, tag, p)."""
    from findshape_language.reader import decide, unlisted_words

    probs = np.full((len(ws), len(lx.TAGS)), 1e-6)
    for i, t in enumerate(tags):
        probs[i, lx.TAG_INDEX[t]] = 1.0
    if second:
        w, t, p = second
        probs[w] *= 1 - p
        probs[w, lx.TAG_INDEX[t]] = p
    return decide(ws, probs, 0.25, unlisted_words(ws))[0]


def test_a_filler_typo_where_a_colour_stands_is_refused():
    # "bloo" is one edit from the filler "blood" and two from "blue": read as nothing it
    # made "pick up the bloo balls" every ball
    got = _decide(["pick", "up", "the", "bloo", "balls"], ["POS", "POS", "O", "O", "BALL"])
    assert got.refused and "'bloo'" in got.refusal
    teh = _decide(["collect", "teh", "balls"], ["POS", "O", "BALL"])  # a filler's typo
    assert teh.kinds == frozenset(k for k in KINDS if k[1] == "ball")


def test_a_colour_typo_read_as_nothing_is_refused():
    # "read" and "yello" are a colour's typos: read as nothing, "the read balls" was every
    # ball and "yello crates" every box
    for ws in (["pick", "up", "the", "read", "balls"], ["yello", "crates"]):
        tags = ["O" if w in ("the", "read", "yello") else "POS" for w in ws[:-1]]
        got = _decide(ws, [*tags, "BALL" if ws[-1] == "balls" else "BOX"])
        assert got.refused and f"'{ws[-2]}'" in got.refusal, got
    # a colour word the tagger reads as nothing where it changes nothing is no doubt
    same = _decide(["the", "red", "balls", "and", "all", "balls"],
                   ["O", "O", "BALL", "AND", "O", "BALL"])  # fmt: skip
    assert same.kinds == frozenset(k for k in KINDS if k[1] == "ball")


def test_talk_read_as_everything_beside_named_kinds_is_refused():
    # "whatever shape" read as a phrase of its own made the task every kind; a sentence
    # that asks for everything and nothing narrower is still everything
    ws = ["grab", "the", "yellow", "stuff", ",", "whatever", "shape"]
    tags = ["POS", "O", "YELLOW", "THING", "AND", "THING", "THING"]
    got = _decide(ws, tags)
    assert got.refused and "'whatever'" in got.refusal
    assert _decide(["collect", "everything"], ["POS", "THING"]).kinds == frozenset(KINDS)
    every = ["collect", "all", "the", "balls", "and", "everything", "else"]
    assert not _decide(every, ["POS", "O", "O", "BALL", "AND", "THING", "OTHER"]).refused


def test_decide_reads_polite_asks_corrections_and_just_after_a_negation():
    boxes = frozenset(k for k in KINDS if k[1] == "box")
    # "can you <verb> ...?" is a request whichever of "can" and "you" reads as a question
    ask = ["can", "you", "get", "each", "box", "?"]
    assert _decide(ask, ["Q", "Q", "POS", "O", "BOX", "O"]).kinds == boxes
    assert _decide(
        ["can", "you", "see", "the", "box", "?"], ["Q", "Q", "Q", "O", "BOX", "O"]
    ).refused
    # a listed correction saying read as listed is no doubt ("no wait")
    ws = ["blue", "balls", ",", "no", "wait", ",", "red", "balls"]
    tags = ["BLUE", "BALL", "AND", "UNDO", "UNDO", "O", "RED", "BALL"]
    assert _decide(ws, tags, (3, "O", 0.45)).kinds == {("red", "ball")}
    # "just" read as nothing after a negation left nothing: it starts what to collect,
    # where a shape says what; after a bare colour it stays a refusal
    skip = ["skip", "the", "balls", ",", "just", "the", "boxes"]
    assert _decide(skip, ["NEG", "O", "BALL", "AND", "O", "O", "BOX"]).kinds == boxes
    bare = [
        "pick",
        "up",
        "the",
        "green",
        "and",
        "blue",
        "balls",
        ".",
        "forget",
        "the",
        "blue",
        ",",
        "just",
        "green",
    ]
    tags = ["POS", "POS", "O", "GREEN", "AND", "BLUE", "BALL", "AND", "NEG", "O", "BLUE"]
    assert _decide(bare, [*tags, "AND", "O", "GREEN"]).refused
    # a choice by size or place read as nothing widens the task: refused by name
    near = _decide(["grab", "some", "stuff", ",", "whatever's", "closest"],
                   ["POS", "O", "THING", "AND", "THING", "O"])  # fmt: skip
    assert near.refused and "'closest'" in near.refusal
    # "something" asks for one object, however it is tagged
    some = _decide(["pick", "something", "up", ",", "anything"], ["POS", "O", "O", "O", "THING"])
    assert some.refused and "'something'" in some.refusal


def test_a_list_number_is_not_taken_for_a_count():
    ws = ["grab", ":", "1", ".", "blue", "balls", "2", ".", "green", "boxes"]
    tags = ["POS", "O", "O", "AND", "BLUE", "BALL", "O", "AND", "GREEN", "BOX"]
    assert _decide(ws, tags, (6, "UNK", 0.3)).kinds == {("blue", "ball"), ("green", "box")}
    count = ["pick", "up", "2", "red", "balls"]  # a count stays a doubt (and a refusal)
    assert _decide(count, ["POS", "POS", "O", "RED", "BALL"], (2, "UNK", 0.3)).refused


@pytest.mark.parametrize("text, named", [
    ("collect the purple balls", "purple"),
    ("pick up the triangles", "triangles"),
    ("make me a sandwich", ""),
    ("how many red boxes are there?", ""),
    ("", "empty"),
    ("x" * 600, "too long"),
    ("collect the red \ufffd\ufffd boxes", "UTF-8"),
    ("recoge las pelotas rojas", ""),
    ("Collect the small green balls.", "'small'"),
    ("Grab the first blue box you see.", "'first'"),
    ("Get the box in the top-left corner.", "'corner'"),
    ("flarb the zibble quox", ""),
    ("Do your thing.", ""),
    ("I was going to ask for the blue boxes, but never mind, forget it", "taken back"),
    ("Collect the red balls or the green balls, up to you.", ""),  # an open choice
    ("Grab some of the stuff.", "'some'"),  # part of a kind: a task is every object of it
    ("pick up the read balls please", "'read'"),
    ("pick something up, anything", "'something'"),  # one object, whichever
    ("Collect the ball at row 5, column 12.", "'row'"),  # a place on the grid
    ("Folks, the blue balls need to go to the bin. Round 'em up.", "'bin'"),  # not a box
    ("Grab some stuff, whatever's closest.", "'closest'"),  # a choice by nearness
])  # fmt: skip
def test_shipped_reader_refuses_with_a_reason(reader, text, named):
    r = reader.read(text)
    assert r.refused and not r.kinds and r.refusal
    assert named in r.refusal
    assert r.words.startswith("refused: ")


def test_reader_caches_and_serves_after_bad_input(reader):
    reader.read(None)
    first = reader.read("collect the red boxes")
    assert reader.read("collect the red boxes") is first
    assert first.kinds == (("red", "box"),)


@pytest.fixture
def shipped_reader_loaded_once(reader, monkeypatch):
    """The CLIs below run in this process (no fresh Python, no second load of the MiniLM
    encoder): loading the shipped reader gives the module's ``reader``, which is what
    ``load_reader()`` loaded; anything but the shipped reader is refused here."""
    from findshape_language import reader as reader_module

    def shipped(path=None, encoder=None, *args, **kwargs):
        assert path is None and encoder is None, (path, encoder)  # the CLI's default
        return reader

    monkeypatch.setattr(reader_module, "load_reader", shipped)
    monkeypatch.setattr(reader_module.Reader, "load", staticmethod(shipped))
    return reader


def test_read_cli_and_evaluate_language(tmp_path, capsys, shipped_reader_loaded_once):
    from script_util import run_script

    from findshape_language import read

    capsys.readouterr()
    assert read.main(["grab the red boxes", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["kinds"] == [["red", "box"]]
    f = tmp_path / "set.json"
    f.write_text(json.dumps([
        {"instruction": "grab the red boxes", "targets": [{"shape": "box", "color": "red"}]},
        {"instruction": "pick up the triangles", "expect": "refuse"},
    ]))  # fmt: skip
    j = tmp_path / "lang.json"
    code, _, err = run_script("evaluate_language", ["--instructions", str(f), "--json", str(j)],
                              capsys)  # fmt: skip
    assert code == 0, err
    data = json.loads(j.read_text())
    assert set(data["overall"]) == {"entries", "exact_match", "refused_when_expected",
                                    "false_refusals", "misread"}  # fmt: skip
    assert data["overall"]["exact_match"] == 1.0
    assert data["overall"]["refused_when_expected"] == 1.0
    row = data["per_instruction"][0]
    assert set(row) >= {"instruction", "expected", "reading", "refused", "reason", "correct"}
    code, _, err = run_script("evaluate_language", ["--instructions", str(tmp_path / "nope.json")],
                              capsys)  # fmt: skip
    assert code == 2 and len(err.strip().splitlines()) == 1


def test_policy_table_from_status_kinds():
    """The policy node takes a task's table from the status's kinds with ``kinds_table``."""
    from findshape_sim.reading import kinds_table

    r = Reading("x", kinds=(("green", "box"), ("yellow", "ball")))
    assert np.array_equal(kinds_table([list(k) for k in r.kinds]), r.table())


def test_evaluate_plays_any_wording_and_skips_refusal_entries(
    tmp_path, capsys, shipped_reader_loaded_once
):
    from script_util import run_script

    f = tmp_path / "set.json"
    f.write_text(json.dumps([
        {"instruction": "Everything except the green balls, thanks team",
         "targets": [{"shape": "na", "color": "red"}, {"shape": "na", "color": "blue"},
                     {"shape": "na", "color": "yellow"}, {"shape": "box", "color": "green"}]},
        {"instruction": "go left", "expect": "refuse"},
    ]))  # fmt: skip
    j = tmp_path / "eval.json"
    code, out, err = run_script("evaluate", ["--policy", "default", "--instructions", str(f),
                                             "--episodes", "3", "--json", str(j)],
                                capsys)  # fmt: skip
    assert code == 0, err[-2000:]
    data = json.loads(j.read_text())
    assert data["skipped_refusal_entries"] == 1 and data["reader_refused"] == []
    assert data["overall"]["episodes"] == 3
    assert "skipped 1 'expect: refuse' entries" in out


def test_docs_examples_are_read_as_docs_reader_md_says(reader):
    """Every sentence in docs/reader.md's table of what the reader understands is read (or
    refused, where the table says 'refused') by the shipped reader, so the page cannot drift
    from the weights again."""
    import re
    from pathlib import Path

    page = (Path(__file__).resolve().parents[1] / "docs" / "reader.md").read_text()
    table = page[page.index("## What it understands") : page.index("## Figures")]
    checked = 0
    for line in table.splitlines():
        if not line.startswith("| `") or "+" in line.split(" | ")[0]:
            continue  # a multi-line example ("Collection list:" + "- red balls" ...)
        said, read_as = line.split(" | ")[:2]
        for text in re.findall(r"`([^`]+)`", said):
            got = reader.read(text)
            assert got.refused == read_as.startswith("refused"), (text, got)
            checked += 1
    assert checked > 60


def test_docs_reader_md_holds_every_blind_sets_first_score():
    """docs/reader.md's table of first scores is what scripts/reader_results.py renders from
    its notes, so the page and the notes cannot drift; every set scored blind has a row."""
    from pathlib import Path

    from script_util import load_script

    results = load_script("reader_results")
    table = results.first_scores()
    page = (Path(__file__).resolve().parents[1] / "docs" / "reader.md").read_text()
    assert table in page
    scored = {name.split("/")[0] for name, note in results.SEEN.items() if "scored once" in note}
    rows = {line.split(" | ")[0][2:].split(" (")[0] for line in table.splitlines()[2:]}
    assert rows == scored and len(scored) >= 15
