"""The instruction grammar: constructions it must read, and inputs it must refuse cleanly."""

from __future__ import annotations

import random
import time

import pytest

from findshape_sim.constants import ANY, BALL, BLUE, BOX, GREEN, RED, YELLOW
from findshape_sim.grammar import (
    MAX_LENGTH,
    VOCABULARY,
    InstructionError,
    describe_vocabulary,
    parse_instruction,
)
from findshape_sim.tasks import Target, Task


def key(*pairs: tuple[int, int]) -> tuple[tuple[int, int], ...]:
    return Task(tuple(Target(c, s) for c, s in pairs)).key()


CASES = [
    ("collect the red boxes and the blue balls", [(RED, BOX), (BLUE, BALL)]),
    ("Collect all yellow objects.", [(YELLOW, ANY)]),
    ("anything red", [(RED, ANY)]),
    ("find everything that is blue", [(BLUE, ANY)]),
    ("everything", [(ANY, ANY)]),
    ("pick up everything of any color", [(ANY, ANY)]),
    ("red and blue balls", [(RED, BALL), (BLUE, BALL)]),
    ("the red, blue and green boxes", [(RED, BOX), (BLUE, BOX), (GREEN, BOX)]),
    ("balls that are green", [(GREEN, BALL)]),
    ("balls that are green and blue", [(GREEN, BALL), (BLUE, BALL)]),
    ("every box", [(ANY, BOX)]),
    ("go to each ball", [(ANY, BALL)]),
    ("balls of any color", [(ANY, BALL)]),
    ("Boxes, any colour.", [(ANY, BOX)]),
    ("red objects of any shape", [(RED, ANY)]),
    ("all items", [(ANY, ANY)]),
    ("the red boxes and the blue ones", [(RED, BOX), (BLUE, BOX)]),
    ("the red balls and the boxes", [(RED, BALL), (ANY, BOX)]),
    ("all balls and red boxes", [(ANY, BALL), (RED, BOX)]),
    ("objects in blue", [(BLUE, ANY)]),
    ("red-colored boxes", [(RED, BOX)]),
    ("each and every green ball", [(GREEN, BALL)]),
    ("Please, could you pick up every green ball?", [(GREEN, BALL)]),
    (
        "I'd like you to fetch all the yellow items as well as the blue box",
        [(YELLOW, ANY), (BLUE, BOX)],
    ),
    ("I want you to locate the red ball plus the green box", [(RED, BALL), (GREEN, BOX)]),
    ("search for the red box, the blue ball", [(RED, BOX), (BLUE, BALL)]),
    ("move to a blue ball", [(BLUE, BALL)]),
    ("look for some green balls", [(GREEN, BALL)]),
    ("go and get the yellow box", [(YELLOW, BOX)]),
    ("find and collect red balls & blue boxes", [(RED, BALL), (BLUE, BOX)]),
    ("gather green balls + yellow boxes", [(GREEN, BALL), (YELLOW, BOX)]),
    ("grab, fetch, retrieve, bring, take the red balls", [(RED, BALL)]),
    ("COLLECT   THE  RED\tBALLS!!!", [(RED, BALL)]),
    ("collect the red balls, then the blue boxes, thanks", [(RED, BALL), (BLUE, BOX)]),
    ("\uff52\uff45\uff44 \uff42\uff41\uff4c\uff4c\uff53", [(RED, BALL)]),  # full-width letters
    ("collect the red balls and the red balls", [(RED, BALL)]),
]


@pytest.mark.parametrize(("text", "pairs"), CASES)
def test_reads(text: str, pairs: list[tuple[int, int]]) -> None:
    task = parse_instruction(text)
    assert task.key() == key(*pairs)
    assert task.instruction == text


def test_keeps_order_of_mention() -> None:
    task = parse_instruction("the blue balls and the red boxes")
    assert task.targets == (Target(BLUE, BALL), Target(RED, BOX))


def test_synonymous_verbs_mean_collect() -> None:
    verbs = [
        "collect",
        "find",
        "locate",
        "get",
        "gather",
        "grab",
        "fetch",
        "retrieve",
        "bring",
        "take",
        "pick",
    ]
    verbs += ["search for", "move to", "go to", "pick up", "look for"]
    keys = {parse_instruction(f"{v} the red boxes").key() for v in verbs}
    assert keys == {key((RED, BOX))}


def test_politeness_and_articles_are_ignored() -> None:
    base = parse_instruction("red boxes").key()
    for prefix in ("please", "can you", "could you", "i want you to", "kindly", "would you"):
        for det in ("the", "all", "all the", "every", "each", "any", "some", "a"):
            assert parse_instruction(f"{prefix} collect {det} red boxes").key() == base


def test_unknown_words_are_named() -> None:
    with pytest.raises(InstructionError) as err:
        parse_instruction("collect the purple triangles")
    message = str(err.value)
    assert "'purple'" in message and "'triangles'" in message
    assert "red" in message and "ball" in message  # the vocabulary is listed


def test_negation_is_not_silently_ignored() -> None:
    with pytest.raises(InstructionError, match="don't"):
        parse_instruction("don't collect the red balls")
    with pytest.raises(InstructionError, match="'except'"):
        parse_instruction("collect everything except the red balls")


@pytest.mark.parametrize(
    ("text", "fragment"),
    [
        ("", "empty"),
        ("   \n\t ", "empty"),
        ("x" * (MAX_LENGTH + 1), str(MAX_LENGTH)),
        ("collect the red", "no shape"),
        ("red", "no shape"),
        ("red balls and boxes", "ambiguous"),
        ("balls and boxes that are red", "ambiguous"),
        ("red blue balls", "two colors"),
        ("balls boxes", "two nouns"),
        ("balls red", "color after the noun"),
        ("red balls of any color", "any color"),
        ("balls of any shape", "any shape"),
        ("collect all", "nothing"),
        ("please", "nothing"),
        ("the blue ones", "refers back"),
        ("collect the balls that are", "color"),
    ],
)
def test_refuses_with_a_reason(text: str, fragment: str) -> None:
    with pytest.raises(InstructionError, match=fragment):
        parse_instruction(text)


def test_limit_holds_for_huge_text_fast() -> None:
    start = time.perf_counter()
    with pytest.raises(InstructionError, match="limit"):
        parse_instruction("red balls " * 10_000)
    assert time.perf_counter() - start < 0.05


@pytest.mark.parametrize(
    "text",
    [
        "🙂",
        "collect the red balls 🙂",
        "\x00\x01\x02",
        "red\x00balls",
        "\ud800",
        "\u0301\u0301",
        "collect ░▒▓ balls",
        "١٢٣",
        "2 red balls",
        "\x1b[31mred\x1b[0m balls",
    ],
)
def test_garbage_raises_instruction_error(text: str) -> None:
    with pytest.raises(InstructionError):
        parse_instruction(text)


def test_bytes_and_non_strings() -> None:
    assert parse_instruction(b"collect the red balls").key() == key((RED, BALL))
    with pytest.raises(InstructionError, match="UTF-8"):
        parse_instruction(b"\xff\xfe\x00")
    for bad in (None, 3, ["red balls"]):
        with pytest.raises(InstructionError):
            parse_instruction(bad)  # type: ignore[arg-type]


def test_fuzz_never_raises_anything_else() -> None:
    rng = random.Random(1234)
    words = [w for group in VOCABULARY.values() for w in group] + ["xyzzy", "🙂", "\x00", ","]
    chars = [chr(c) for c in range(0, 0x2FFF, 13)] + ["\ud800", "\U0001f600"]
    for i in range(1500):
        if i % 2:
            text = "".join(rng.choice(chars) for _ in range(rng.randint(0, 30)))
        else:
            text = " ".join(rng.choice(words) for _ in range(rng.randint(0, 10)))
        try:
            task = parse_instruction(text)
        except InstructionError:
            continue
        assert isinstance(task, Task) and task.targets


def test_deterministic_and_fast() -> None:
    text = "Please pick up the red boxes, the blue balls and anything yellow"
    first = parse_instruction(text)
    start = time.perf_counter()
    for _ in range(200):
        assert parse_instruction(text) == first
    assert (time.perf_counter() - start) / 200 < 0.005


def test_vocabulary_is_documented() -> None:
    assert set(VOCABULARY["colors"]) == {"red", "blue", "green", "yellow"}
    text = describe_vocabulary()
    for word in ("collect", "search for", "move to", "of any color", "as well as", "please"):
        assert word in text
