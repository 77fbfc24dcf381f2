"""Targets and tasks: what the fleet is told to collect.

A target is a conjunction: a color (or any color) AND a shape (or any shape).
"collect the red boxes and the blue balls" is the task (red box) + (blue ball); a blue box
matches neither target, only the color of one and the shape of the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .constants import ANY, COLOR_CODES, COLOR_NAMES, OBJECT_NAMES, SHAPE_CODES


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

    def as_array(self, max_targets: int) -> np.ndarray:
        """(max_targets, 2) int8 rows of (color, shape); unused rows are -1."""
        if len(self.targets) > max_targets:
            raise ValueError(f"task has {len(self.targets)} targets, more than {max_targets}")
        out = np.full((max_targets, 2), -1, dtype=np.int8)
        for i, t in enumerate(self.targets):
            out[i] = (t.color, t.shape)
        return out
