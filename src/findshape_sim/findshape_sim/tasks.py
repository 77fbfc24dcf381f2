"""Targets and tasks: what the fleet is told to collect.

A target is a conjunction: a color (or any color) AND a shape (or any shape).
"collect the red boxes and the blue balls" is the task (red box) + (blue ball); a blue box
matches neither target, only the color of one and the shape of the other.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np

from .constants import ANY, COLOR_CODES, COLOR_NAMES, OBJECT_NAMES, SHAPE_CODES


def instruction_id(text: str) -> str:
    """A short id of an instruction, the same for any spacing or case: readings, gates and
    the sim's status carry it so that every node can tell which instruction it works on."""
    norm = " ".join(str(text).lower().split())
    return hashlib.sha1(norm.encode("utf-8", "replace")).hexdigest()[:12]


@dataclass(frozen=True, order=True)
class Target:
    color: int = ANY  # a color code (constants.RED, ...) or ANY
    shape: int = ANY  # constants.BALL, constants.BOX or ANY

    @classmethod
    def from_names(cls, color: str | None, shape: str | None) -> Target:
        """Build from names as the instruction files spell them; "na" or None means any."""
        color = "na" if color is None else str(color).lower()
        shape = "na" if shape is None else str(shape).lower()
        if color != "na" and color not in COLOR_CODES:
            raise ValueError(f"unknown color {color!r}; accepted: {sorted(COLOR_CODES)} or 'na'")
        if shape != "na" and shape not in SHAPE_CODES:
            raise ValueError(f"unknown shape {shape!r}; accepted: {sorted(SHAPE_CODES)} or 'na'")
        return cls(COLOR_CODES.get(color, ANY), SHAPE_CODES.get(shape, ANY))

    @property
    def color_name(self) -> str:
        return "na" if self.color == ANY else COLOR_NAMES[self.color]

    @property
    def shape_name(self) -> str:
        return "na" if self.shape == ANY else OBJECT_NAMES[self.shape]

    def matches(self, color: int, shape: int) -> bool:
        return (self.color in (ANY, color)) and (self.shape in (ANY, shape))

    def describe(self) -> str:
        """Plain English: "red boxes", "yellow objects", "balls", "objects"."""
        noun = {"na": "objects", "ball": "balls", "box": "boxes"}[self.shape_name]
        return noun if self.color == ANY else f"{self.color_name} {noun}"

    def to_json(self) -> dict:
        return {"shape": self.shape_name, "color": self.color_name}


@dataclass(frozen=True)
class Task:
    """An instruction and the targets it asks for (one or more, no duplicates)."""

    targets: tuple[Target, ...]
    instruction: str = ""

    def __post_init__(self) -> None:
        if not self.targets:
            raise ValueError("a task needs at least one target")
        unique = tuple(dict.fromkeys(self.targets))  # drop repeats, keep order
        object.__setattr__(self, "targets", unique)

    def matches(self, color: int, shape: int) -> bool:
        return any(t.matches(color, shape) for t in self.targets)

    def partially_matches(self, color: int, shape: int) -> bool:
        """Matches the color of one target or the shape of one, but no target as a whole."""
        if self.matches(color, shape):
            return False
        return any(
            (t.color != ANY and t.color == color) or (t.shape != ANY and t.shape == shape)
            for t in self.targets
        )

    def describe(self) -> str:
        parts = [t.describe() for t in self.targets]
        return parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]

    def key(self) -> tuple[tuple[int, int], ...]:
        """An order-free identity of the target set, for grouping results."""
        return tuple(sorted((t.color, t.shape) for t in self.targets))

    def kinds(self) -> frozenset[tuple[int, int]]:
        """The (color, shape) codes of every object kind this task asks for (1 to 8)."""
        return frozenset(
            (c, s) for s in SHAPE_CODES.values() for c in COLOR_CODES.values() if self.matches(c, s)
        )

    @classmethod
    def from_kinds(cls, kinds, instruction: str = "") -> Task:
        """A task asking for exactly ``kinds``: (color, shape) pairs of names ("red", "box")
        or codes; the fewest targets that cover them (``compact``)."""
        codes = set()
        for c, s in kinds:
            c = COLOR_CODES[c] if isinstance(c, str) else int(c)
            s = SHAPE_CODES[s] if isinstance(s, str) else int(s)
            codes.add((c, s))
        if not codes:
            raise ValueError("a task needs at least one kind of object")
        return cls(_cover(codes), instruction)

    def compact(self) -> Task:
        """The same kinds with the fewest targets; any set of the 8 kinds needs at most 4
        (one per colour), so every task fits a world's 4 target rows."""
        return Task(_cover(set(self.kinds())), self.instruction)

    def as_array(self, max_targets: int) -> np.ndarray:
        """(max_targets, 2) int8 rows of (color, shape); unused rows are -1. A task with more
        targets is written in its ``compact`` form."""
        targets = self.targets
        if len(targets) > max_targets:
            targets = self.compact().targets
        if len(targets) > max_targets:
            raise ValueError(f"task has {len(targets)} targets, more than {max_targets}")
        out = np.full((max_targets, 2), -1, dtype=np.int8)
        for i, t in enumerate(targets):
            out[i] = (t.color, t.shape)
        return out


def _cover(kinds: set[tuple[int, int]]) -> tuple[Target, ...]:
    """Fewest targets covering exactly ``kinds`` ((color, shape) codes): the smaller of a
    cover by whole shapes first and a cover by whole colours first."""
    colors, shapes = list(COLOR_CODES.values()), list(SHAPE_CODES.values())
    if kinds == {(c, s) for c in colors for s in shapes}:
        return (Target(ANY, ANY),)

    def by_shape() -> list[Target]:
        out, left = [], set(kinds)
        for s in shapes:
            if all((c, s) in left for c in colors):
                out.append(Target(ANY, s))
                left -= {(c, s) for c in colors}
        return out + by_color(left)

    def by_color(left: set[tuple[int, int]]) -> list[Target]:
        out = []
        for c in colors:
            have = [s for s in shapes if (c, s) in left]
            if len(have) == len(shapes):
                out.append(Target(c, ANY))
            else:
                out += [Target(c, s) for s in have]
        return out

    return tuple(min(by_shape(), by_color(set(kinds)), key=len))
