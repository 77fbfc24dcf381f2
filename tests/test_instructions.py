"""Shipped instruction sets, their held-out splits, and the file format's error messages."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from findshape_sim.constants import ANY, BALL, BLUE, BOX, GREEN, RED, YELLOW
from findshape_sim.grammar import parse_instruction
from findshape_sim.instructions import (
    RESERVED_PAIRS,
    InstructionEntry,
    InstructionFileError,
    InstructionSet,
    list_instruction_sets,
    load_instructions,
)
from findshape_sim.tasks import Target, Task

N = ANY
# The original's 20 entries (ORIGINAL_IMPLEMENTATION.md), as (color, shape) pairs.
PAPER_SETS = [
    [(RED, BOX)], [(BLUE, BALL)], [(GREEN, BOX)], [(YELLOW, N)], [(RED, BALL)], [(GREEN, N)],
    [(BLUE, N)], [(RED, BOX)], [(GREEN, BALL)], [(YELLOW, BALL)],
    [(RED, BOX), (BLUE, BALL)], [(GREEN, BALL), (YELLOW, BOX)], [(BLUE, BOX), (RED, BALL)],
    [(GREEN, BOX), (YELLOW, BALL)], [(YELLOW, BOX), (RED, BALL)], [(RED, N), (BLUE, BOX)],
    [(BLUE, BALL), (GREEN, BOX)], [(YELLOW, BALL), (RED, BOX)], [(GREEN, N), (RED, BOX)],
    [(BLUE, BALL), (YELLOW, BOX)],
]  # fmt: skip


def key(pairs) -> tuple:
    return Task(tuple(Target(c, s) for c, s in pairs)).key()


def norm(text: str) -> str:
    return " ".join(re.sub(r"[^\w\s]", " ", text.lower()).split())


@pytest.fixture(scope="module")
def sets() -> dict[str, InstructionSet]:
    return {name: load_instructions(name) for name in list_instruction_sets()}


GENERATED = ["paper", "train", "heldout_phrasings", "compositional_train", "compositional_test"]


def test_shipped_names() -> None:
    assert list_instruction_sets()[:5] == GENERATED
    for name in list_instruction_sets()[5:]:  # the blind operator-language sets
        assert name.startswith("operator")


def test_every_shipped_set_loads_and_parses(sets) -> None:
    for name, s in sets.items():
        assert s.name == name and len(s) + len(s.refusals) > 0
        for entry in s.entries:
            assert isinstance(entry, InstructionEntry)
            assert entry.task.instruction == entry.instruction
            if name in GENERATED:  # the grammar is the oracle of the sets we generated
                assert parse_instruction(entry.instruction).key() == entry.task.key()
        texts = [norm(t) for t in s.instructions]
        if name in GENERATED:  # operators may type one phrase two ways ("RED BALLS!!!")
            assert len(texts) == len(set(texts)), f"{name} repeats a phrasing"


def test_paper_covers_exactly_the_original_sets(sets) -> None:
    paper = sets["paper"]
    assert len(paper) == 20
    assert [e.task.key() for e in paper.entries] == [key(p) for p in PAPER_SETS]
    assert len(paper.target_sets()) == 19  # red box appears twice, phrased differently


def test_train_has_paper_sets_and_any_sets(sets) -> None:
    train = sets["train"]
    keys = set(train.target_sets())
    assert {key(p) for p in PAPER_SETS} <= keys
    for extra in ([(N, BALL)], [(N, BOX)], [(N, N)], [(RED, N)]):
        assert key(extra) in keys
    assert 30 <= len(keys) <= 40
    for group in train.by_target_set().values():
        assert 4 <= len(group) <= 8


def test_heldout_phrasings_are_new(sets) -> None:
    train_texts = {norm(t) for t in sets["train"].instructions}
    held = sets["heldout_phrasings"]
    assert not train_texts & {norm(t) for t in held.instructions}
    assert set(held.target_sets()) == set(sets["train"].target_sets())
    assert {key(p) for p in PAPER_SETS} <= set(held.target_sets())


def test_compositional_split(sets) -> None:
    reserved = set(RESERVED_PAIRS)
    assert len(reserved) == 2
    train, test = sets["compositional_train"], sets["compositional_test"]
    train_targets = {t for e in train.entries for t in e.task.targets}
    assert not reserved & train_targets
    for pair in reserved:  # each part of a reserved pair is still seen in other targets
        assert any(t.color == pair.color for t in train_targets)
        assert any(t.shape == pair.shape for t in train_targets)
    # compositional_train is train minus the entries that ask for a reserved pair
    full = sets["train"]
    assert train.instructions == full.without_pairs(RESERVED_PAIRS).instructions
    assert len(train) < len(full)
    # every test entry asks for a reserved pair; single and two-target ones; new phrasings
    assert all(reserved & set(e.task.targets) for e in test.entries)
    assert {len(e.task.targets) for e in test.entries} == {1, 2}
    assert {p for e in test.entries for p in e.task.targets} >= reserved
    full_texts = {norm(t) for t in full.instructions}
    assert not full_texts & {norm(t) for t in test.instructions}
    held_texts = {norm(t) for t in sets["heldout_phrasings"].instructions}
    assert not held_texts & {norm(t) for t in test.instructions}


def test_set_api(sets, tmp_path: Path) -> None:
    train = sets["train"]
    assert len(train.tasks) == len(train)
    assert all(isinstance(t, Task) and t.instruction for t in train.tasks)
    reds = train.filter(lambda e: any(t.color == RED for t in e.task.targets), name="reds")
    assert reds.name == "reds" and 0 < len(reds) < len(train)
    for pairs in (RESERVED_PAIRS, [("green", "ball")], [(YELLOW, BOX)], [Target(RED, BOX)]):
        kept, dropped = train.without_pairs(pairs), train.with_pairs(pairs)
        assert len(kept) + len(dropped) == len(train) and len(dropped) > 0
    assert train.with_pairs([("green", "ball")]).instructions == (
        train.with_pairs([Target(GREEN, BALL)]).instructions
    )
    path = train.save(tmp_path / "copy.json")
    again = load_instructions(path)
    assert again.name == "copy"
    assert again.to_json() == train.to_json()
    assert json.loads(path.read_text()) == train.to_json()
    assert load_instructions(str(path)).instructions == train.instructions


# --- bad files -------------------------------------------------------------------------
GOOD = {"instruction": "collect the red balls", "targets": [{"shape": "ball", "color": "red"}]}


def write(tmp_path: Path, data, raw: str | None = None) -> Path:
    path = tmp_path / "bad.json"
    path.write_text(raw if raw is not None else json.dumps(data), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("data", "fragments"),
    [
        ({"instruction": "x"}, ["JSON list", "dict"]),
        ([], ["empty"]),
        ([GOOD, "collect"], ["entry 1", "str"]),
        ([GOOD, {"instruction": "collect the red balls"}], ["entry 1", "'targets'"]),
        ([{"targets": []}], ["entry 0", "'instruction'"]),
        ([GOOD, {**GOOD, "extra": 1}], ["entry 1", "'extra'"]),
        ([GOOD, {**GOOD, "targets": []}], ["entry 1", "empty"]),
        ([{**GOOD, "targets": {"shape": "ball"}}], ["entry 0", "must be a list"]),
        ([{**GOOD, "instruction": 7}], ["entry 0", "non-empty string"]),
        ([{**GOOD, "instruction": "  "}], ["entry 0", "non-empty string"]),
        ([GOOD, GOOD, {**GOOD, "targets": [{"shape": "ball", "color": "purple"}]}],
         ["entry 2", "'purple'", "red, blue, green, yellow, na"]),
        ([{**GOOD, "targets": [{"shape": "cube", "color": "red"}]}],
         ["entry 0", "'cube'", "ball, box, na"]),
        ([{**GOOD, "targets": [{"shape": "ball", "color": 3}]}], ["entry 0", "color 3"]),
        ([{**GOOD, "targets": [{"shape": "ball"}]}], ["entry 0", "target 0", "'color'"]),
        ([{**GOOD, "targets": ["red ball"]}], ["entry 0", "target 0", "'red ball'"]),
        ([GOOD, {**GOOD, "targets": [{"shape": "box", "color": "red"}]}],
         ["entry 1", "collect the red balls", "red/box", "red/ball", "check_grammar=False"]),
        ([{**GOOD, "instruction": "collect the purple balls"}], ["entry 0", "'purple'"]),
    ],
)  # fmt: skip
def test_bad_file_names_the_entry(tmp_path: Path, data, fragments: list[str]) -> None:
    path = write(tmp_path, data)
    with pytest.raises(InstructionFileError) as err:
        load_instructions(path, check_grammar=True)
    message = str(err.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, (fragment, message)


def test_grammar_check_can_be_turned_off(tmp_path: Path) -> None:
    data = [{"instruction": "the purple one", "targets": [{"shape": "box", "color": "red"}]}]
    s = load_instructions(write(tmp_path, data), check_grammar=False)
    assert s.tasks[0].key() == key([(RED, BOX)])
    assert s.tasks[0].instruction == "the purple one"


def test_not_json_and_missing_files(tmp_path: Path) -> None:
    with pytest.raises(InstructionFileError, match=r"not valid JSON.*line 1"):
        load_instructions(write(tmp_path, None, raw='[{"instruction": '))
    bad = tmp_path / "latin1.json"
    bad.write_bytes(b'["\xff"]')
    with pytest.raises(InstructionFileError, match="UTF-8"):
        load_instructions(bad)
    with pytest.raises(InstructionFileError, match="shipped sets are paper, train"):
        load_instructions("trian")
    with pytest.raises(InstructionFileError, match="no such file"):
        load_instructions(tmp_path / "absent.json")


def test_accepts_the_original_format_exactly(tmp_path: Path) -> None:
    data = [
        {"instruction": "Go to the red box", "targets": [{"shape": "box", "color": "red"}]},
        {"instruction": "Find all the blue objects", "targets": [{"shape": "na", "color": "blue"}]},
        {"instruction": "Search for the green ball and the yellow box",
         "targets": [{"shape": "ball", "color": "green"}, {"shape": "box", "color": "yellow"}]},
    ]  # fmt: skip
    s = load_instructions(write(tmp_path, data))
    assert [t.key() for t in s.tasks] == [
        key([(RED, BOX)]), key([(BLUE, N)]), key([(GREEN, BALL), (YELLOW, BOX)]),
    ]  # fmt: skip
    assert s.to_json() == data
