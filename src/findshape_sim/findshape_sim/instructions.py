"""Instruction sets: the JSON files of (instruction, targets) entries and the held-out splits.

    train = load_instructions("train")            # a shipped set, or a path to a JSON file
    world = BatchedWorld(64, tasks=train.tasks)

The file format is the original project's: a JSON list of
``{"instruction": str, "targets": [{"shape": "ball"|"box"|"na", "color": "red"|...|"na"}]}``
where "na" means any. Shipped sets (see docs/instructions.md): ``paper`` (the 20 entries of the
original), ``train``, ``heldout_phrasings`` (the same target sets, new phrasings),
``compositional_train`` / ``compositional_test`` (split on ``RESERVED_PAIRS``).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from .constants import BALL, BOX, COLOR_CODES, GREEN, SHAPE_CODES, YELLOW
from .grammar import InstructionError, parse_instruction
from .tasks import Target, Task

OPERATOR_SETS = (
    *(f"operator/{n}" for n in ("natural", "synonyms", "lists", "typos", "negation",
                                "relative", "refuse", "dev")),
    "operator_b/negation", "operator_b/mixed", "operator_c/negation", "operator_c/mixed",
    "operator_d/negation", "operator_d/mixed", "operator_d/lists",
    *(f"operator_e/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_f/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_g/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_h/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_i/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_j/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_k/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_l/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_m/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_n/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_o/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_p/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
    *(f"operator_q/{n}" for n in ("natural", "synonyms_typos", "negation", "lists", "refuse")),
)  # fmt: skip
"""Operator language written blind for measuring the reader (data/instructions/operator*/;
docs/reader.md says which were looked at while the reader was built)."""
SHIPPED_SETS = (
    "paper", "train", "heldout_phrasings", "compositional_train", "compositional_test",
    *OPERATOR_SETS,
)  # fmt: skip

RESERVED_PAIRS: tuple[Target, ...] = (Target(GREEN, BALL), Target(YELLOW, BOX))
"""(color, shape) conjunctions never asked for in compositional_train: green balls, yellow boxes.
Green, yellow, balls and boxes all still appear there in other targets."""

_ACCEPTED_COLORS = (*COLOR_CODES, "na")
_ACCEPTED_SHAPES = (*SHAPE_CODES, "na")
_ENTRY_KEYS = ("instruction", "targets")
_TARGET_KEYS = ("shape", "color")


class InstructionFileError(ValueError):
    """A malformed instruction file; the message names the file, the entry and the bad value."""


@dataclass(frozen=True)
class InstructionEntry:
    """One instruction and the task it asks for (``task.instruction`` is the same text)."""

    instruction: str
    task: Task

    def to_json(self) -> dict:
        targets = [t.to_json() for t in self.task.targets]
        return {"instruction": self.instruction, "targets": targets}


PairLike = Target | tuple[str, str] | tuple[int, int]


def _as_target(pair: PairLike) -> Target:
    """A Target, a (color, shape) pair of names ("green", "ball") or of codes (GREEN, BALL)."""
    if isinstance(pair, Target):
        return pair
    color, shape = pair
    if isinstance(color, str) or isinstance(shape, str):
        return Target.from_names(str(color), str(shape))
    return Target(int(color), int(shape))


class InstructionSet:
    """A named list of instruction entries."""

    def __init__(
        self, name: str, entries: Iterable[InstructionEntry], refusals: Iterable[str] = ()
    ) -> None:
        self.name = name
        self.entries: list[InstructionEntry] = list(entries)
        # texts of the file's {"instruction": ..., "expect": "refuse"} entries: a reader must
        # refuse them; there is nothing to play for them
        self.refusals: list[str] = list(refusals)

    def __len__(self) -> int:
        return len(self.entries)

    def __iter__(self) -> Iterator[InstructionEntry]:
        return iter(self.entries)

    def __getitem__(self, index: int) -> InstructionEntry:
        return self.entries[index]

    def __repr__(self) -> str:
        return (
            f"InstructionSet({self.name!r}, {len(self)} entries, "
            f"{len(self.target_sets())} target sets)"
        )

    @property
    def tasks(self) -> list[Task]:
        """One Task per entry, each carrying its instruction text."""
        return [e.task for e in self.entries]

    @property
    def instructions(self) -> list[str]:
        return [e.instruction for e in self.entries]

    def target_sets(self) -> list[tuple[tuple[int, int], ...]]:
        """The distinct ``Task.key()`` values, in order of first appearance."""
        return list(dict.fromkeys(e.task.key() for e in self.entries))

    def by_target_set(self) -> dict[tuple[tuple[int, int], ...], list[InstructionEntry]]:
        """Entries grouped by target set (the phrasings of each set)."""
        groups: dict[tuple[tuple[int, int], ...], list[InstructionEntry]] = {}
        for e in self.entries:
            groups.setdefault(e.task.key(), []).append(e)
        return groups

    def filter(
        self, keep: Callable[[InstructionEntry], bool], name: str | None = None
    ) -> InstructionSet:
        """The entries for which ``keep(entry)`` is true."""
        return InstructionSet(name or self.name, [e for e in self.entries if keep(e)])

    def without_pairs(
        self, pairs: Iterable[PairLike] = RESERVED_PAIRS, name: str | None = None
    ) -> InstructionSet:
        """Drop every entry that has one of ``pairs`` as a target (exact color AND shape)."""
        banned = {_as_target(p) for p in pairs}
        return self.filter(lambda e: not banned.intersection(e.task.targets), name)

    def with_pairs(
        self, pairs: Iterable[PairLike] = RESERVED_PAIRS, name: str | None = None
    ) -> InstructionSet:
        """Keep only the entries that have one of ``pairs`` as a target."""
        wanted = {_as_target(p) for p in pairs}
        return self.filter(lambda e: bool(wanted.intersection(e.task.targets)), name)

    def to_json(self) -> list[dict]:
        """The entries in the file format (a JSON-ready list of dicts)."""
        return [e.to_json() for e in self.entries]

    def save(self, path: str | os.PathLike) -> Path:
        """Write the set as a JSON file (UTF-8, indented); return the path."""
        path = Path(path)
        text = json.dumps(self.to_json(), indent=2, ensure_ascii=False)
        path.write_text(text + "\n", encoding="utf-8")
        return path


def list_instruction_sets() -> list[str]:
    """The names of the shipped instruction sets."""
    return list(SHIPPED_SETS)


def _shipped_file(name: str):
    parts = name.split("/")
    return resources.files("findshape_sim").joinpath(
        "data", "instructions", *parts[:-1], f"{parts[-1]}.json"
    )


def _entry_error(where: str, index: int, entry: object, why: str) -> InstructionFileError:
    text = entry.get("instruction") if isinstance(entry, dict) else None
    label = f"entry {index}" + (f" ({text[:60]!r})" if isinstance(text, str) else "")
    return InstructionFileError(f"{where}: {label}: {why}")


def _parse_target(where: str, index: int, entry: dict, k: int, raw: object) -> Target:
    def bad(why: str) -> InstructionFileError:
        return _entry_error(where, index, entry, f"target {k}: {why}")

    if not isinstance(raw, dict):
        raise bad(f"must be an object {{'shape': ..., 'color': ...}}, got {raw!r}")
    missing = [key for key in _TARGET_KEYS if key not in raw]
    if missing:
        raise bad(f"missing key(s) {missing}; a target has 'shape' and 'color'")
    extra = sorted(set(raw) - set(_TARGET_KEYS))
    if extra:
        raise bad(f"unknown key(s) {extra}; a target has only 'shape' and 'color'")
    color, shape = raw["color"], raw["shape"]
    if not isinstance(color, str) or color.lower() not in _ACCEPTED_COLORS:
        raise bad(f"unknown color {color!r}; accepted: {', '.join(_ACCEPTED_COLORS)}")
    if not isinstance(shape, str) or shape.lower() not in _ACCEPTED_SHAPES:
        raise bad(f"unknown shape {shape!r}; accepted: {', '.join(_ACCEPTED_SHAPES)}")
    return Target.from_names(color, shape)


def _describe_targets(targets: Iterable[Target]) -> str:
    return "[" + ", ".join(f"{t.color_name}/{t.shape_name}" for t in targets) + "]"


def parse_entries(
    data: object, where: str = "<data>", check_grammar: bool = False
) -> list[InstructionEntry]:
    """Validate decoded JSON ``data`` and return its entries with targets (``expect:
    refuse`` entries are left out); ``where`` names it in errors."""
    return split_entries(data, where, check_grammar)[0]


def split_entries(
    data: object, where: str = "<data>", check_grammar: bool = False
) -> tuple[list[InstructionEntry], list[str]]:
    """Validate decoded JSON ``data``: (entries with targets, texts of the ``{"instruction":
    ..., "expect": "refuse"}`` entries). ``check_grammar`` also checks each entry's text
    against the rule grammar (a test oracle for our own generated sets)."""
    if not isinstance(data, list):
        raise InstructionFileError(
            f"{where}: must be a JSON list of entries "
            f'{{"instruction": ..., "targets": [...]}}, got a {type(data).__name__}'
        )
    if not data:
        raise InstructionFileError(f"{where}: the list is empty; it needs at least one entry")
    entries: list[InstructionEntry] = []
    refusals: list[str] = []
    for i, entry in enumerate(data):
        if not isinstance(entry, dict):
            raise _entry_error(
                where, i, entry, f'must be an object {{"instruction": ..., "targets": [...]}}, '
                f"got {type(entry).__name__} {str(entry)[:60]!r}"
            )  # fmt: skip
        if "expect" in entry:
            refusals.append(_refusal_entry(where, i, entry))
            continue
        missing = [key for key in _ENTRY_KEYS if key not in entry]
        if missing:
            raise _entry_error(where, i, entry, f"missing key(s) {missing}; needs {_ENTRY_KEYS}")
        extra = sorted(set(entry) - set(_ENTRY_KEYS))
        if extra:
            raise _entry_error(where, i, entry, f"unknown key(s) {extra}; accepted {_ENTRY_KEYS}")
        text, raw_targets = entry["instruction"], entry["targets"]
        if not isinstance(text, str) or not text.strip():
            raise _entry_error(
                where, i, entry, f"'instruction' must be a non-empty string, got {text!r}"
            )
        if not isinstance(raw_targets, list):
            raise _entry_error(
                where, i, entry, f"'targets' must be a list, got {type(raw_targets).__name__}"
            )
        if not raw_targets:
            raise _entry_error(where, i, entry, "'targets' is empty; it needs at least one target")
        targets = tuple(_parse_target(where, i, entry, k, t) for k, t in enumerate(raw_targets))
        task = Task(targets, instruction=text)
        if check_grammar:
            try:
                parsed = parse_instruction(text)
            except InstructionError as err:
                raise _entry_error(
                    where, i, entry, f"the grammar cannot read it ({err}); pass "
                    f"check_grammar=False to load it anyway"
                ) from None  # fmt: skip
            if parsed.key() != task.key():
                raise _entry_error(
                    where, i, entry, f"states targets {_describe_targets(task.targets)} but "
                    f"the grammar reads {_describe_targets(parsed.targets)}; fix the text or "
                    f"the targets, or pass check_grammar=False"
                )  # fmt: skip
        entries.append(InstructionEntry(text, task))
    return entries, refusals


def _refusal_entry(where: str, i: int, entry: dict) -> str:
    if sorted(entry) != ["expect", "instruction"] or entry["expect"] != "refuse":
        raise _entry_error(where, i, entry, 'a refusal entry is exactly {"instruction": str, '
                           '"expect": "refuse"}')  # fmt: skip
    if not isinstance(entry["instruction"], str):
        raise _entry_error(where, i, entry, "'instruction' must be a string")
    return entry["instruction"]


def load_instructions(
    source: str | os.PathLike, check_grammar: bool = False, name: str | None = None
) -> InstructionSet:
    """Load a shipped set by name (see ``list_instruction_sets()``) or a JSON file by path,
    whatever its wording: the targets are in the file.

    Raises InstructionFileError for a missing or malformed file; with ``check_grammar`` also
    when the rule grammar's reading of an entry's text differs from its targets.
    """
    if isinstance(source, InstructionSet):
        return source
    if isinstance(source, str) and source in SHIPPED_SETS:
        resource = _shipped_file(source)
        where = f"shipped set {source!r} ({resource})"
        label = name or source
        try:
            raw = resource.read_text(encoding="utf-8")
        except OSError as err:
            raise InstructionFileError(f"{where}: cannot be read: {err}") from None
    else:
        if not isinstance(source, (str, os.PathLike)):
            raise InstructionFileError(
                f"source must be a path or a shipped set name, got {type(source).__name__}"
            )
        path = Path(source)
        where = str(path)
        label = name or path.stem
        if not path.is_file():
            raise InstructionFileError(
                f"{where}: no such file; the shipped sets are {', '.join(SHIPPED_SETS)}"
            )
        try:
            raw = path.read_text(encoding="utf-8")
        except UnicodeDecodeError as err:
            raise InstructionFileError(f"{where}: not UTF-8 text: {err}") from None
        except OSError as err:
            raise InstructionFileError(f"{where}: cannot be read: {err}") from None
    try:
        data = json.loads(raw)
    except json.JSONDecodeError as err:
        raise InstructionFileError(
            f"{where}: not valid JSON: {err.msg} at line {err.lineno} column {err.colno}"
        ) from None
    entries, refusals = split_entries(data, where, check_grammar)
    return InstructionSet(label, entries, refusals)


__all__ = [
    "RESERVED_PAIRS",
    "SHIPPED_SETS",
    "InstructionEntry",
    "InstructionFileError",
    "InstructionSet",
    "list_instruction_sets",
    "load_instructions",
    "parse_entries",
    "split_entries",
]
