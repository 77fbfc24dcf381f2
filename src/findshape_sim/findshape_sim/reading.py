"""A reading: what the reader understood an instruction to ask for, or why it refused it.

This is the one message that leaves the reader (``findshape_language.reader``): the
language node publishes it (JSON on ``reading``), the sim scores its task, the policy acts on
its table, evaluation compares it with an instruction file's targets. It lives with the
world's tasks because every layer above reads it; no torch here.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from .constants import COLORS, SHAPES
from .tasks import Task, instruction_id

KINDS: tuple[tuple[str, str], ...] = tuple((c, s) for s in SHAPES for c in COLORS)
"""The 8 object kinds as (colour, shape) names, in the order of a reading's table."""


def describe_kinds(kinds) -> str:
    """Plain English, merging whole colours and shapes: "red objects, blue balls"."""
    left = set(kinds)
    if left == set(KINDS):
        return "all objects"
    parts: list[str] = []
    for c in COLORS:
        if all((c, s) in left for s in SHAPES):
            parts.append(f"{c} objects")
            left -= {(c, s) for s in SHAPES}
    for s in SHAPES:
        plural = "boxes" if s == "box" else s + "s"
        if all((c, s) in left for c in COLORS):
            parts.append(plural)
            left -= {(c, s) for c in COLORS}
        else:
            parts += [f"{c} {plural}" for c in COLORS if (c, s) in left]
    return ", ".join(parts)


def kinds_table(kinds) -> np.ndarray:
    """(colour, shape) pairs (a reading's or a status's kinds) -> the (shapes, colours)
    float32 0/1 table (``SHAPES`` x ``COLORS``, the layout of
    ``findshape_policy.model.TABLE_SHAPE``); ValueError for a name this world lacks."""
    out = np.zeros((len(SHAPES), len(COLORS)), dtype=np.float32)
    for c, s in kinds:
        out[SHAPES.index(s), COLORS.index(c)] = 1.0
    return out


@dataclass(frozen=True)
class Reading:
    """``kinds``: (colour, shape) pairs in ``KINDS`` order; empty exactly when refused."""

    instruction: str
    kinds: tuple[tuple[str, str], ...] = ()
    refusal: str = ""
    confidence: float = 1.0
    id: str = field(default="")

    def __post_init__(self) -> None:
        if not self.id:
            object.__setattr__(self, "id", instruction_id(self.instruction))
        kinds = tuple(k for k in KINDS if k in set(self.kinds))
        if len(kinds) != len(set(self.kinds)):
            unknown = sorted(set(self.kinds) - set(KINDS))
            raise ValueError(
                f"unknown kinds {unknown}; accepted: (colour, shape) with colour "
                f"in {COLORS} and shape in {SHAPES}"
            )
        object.__setattr__(self, "kinds", kinds)
        if bool(kinds) == bool(self.refusal):
            raise ValueError("a reading has either kinds or a refusal, not both or neither")

    @property
    def refused(self) -> bool:
        return bool(self.refusal)

    @property
    def words(self) -> str:
        """What the fleet is doing, in words: "collecting: blue balls, red boxes"."""
        if self.refused:
            return f"refused: {self.refusal}"
        return "collecting: " + describe_kinds(set(self.kinds))

    def sentence(self) -> str:
        """The task as one plain request, "collect the red objects and the blue balls" (what
        a gate that reads text sees; '' for a refusal)."""
        if self.refused:
            return ""
        parts = [f"the {p}" for p in describe_kinds(set(self.kinds)).split(", ")]
        body = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
        return "collect " + body

    def table(self) -> np.ndarray:
        """(shapes, colours) float32 0/1: the table gate the policy acts on."""
        return kinds_table(self.kinds)

    def task(self) -> Task:
        """The world's task for this reading (ValueError for a refusal)."""
        if self.refused:
            raise ValueError(f"a refused reading has no task: {self.refusal}")
        return Task.from_kinds(self.kinds, self.instruction)

    def targets(self) -> list[dict[str, str]]:
        """The kinds as instruction-file targets: [{"shape": "box", "color": "red"}, ...]."""
        return [{"shape": s, "color": c} for c, s in self.kinds]

    def to_dict(self) -> dict:
        return {
            "id": self.id,
            "instruction": self.instruction,
            "refused": self.refused,
            "reason": self.refusal,
            "kinds": [list(k) for k in self.kinds],
            "words": self.words,
            "confidence": round(float(self.confidence), 4),
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), separators=(",", ":"))

    @classmethod
    def from_dict(cls, d: dict) -> Reading:
        """Inverse of ``to_dict``; ValueError naming what is wrong."""
        if not isinstance(d, dict):
            raise ValueError(f"a reading is a JSON object, got {type(d).__name__}")
        try:
            kinds = tuple((str(c), str(s)) for c, s in d.get("kinds", ()))
            return cls(
                instruction=str(d["instruction"]),
                kinds=kinds,
                refusal=str(d.get("reason", "")),
                confidence=float(d.get("confidence", 1.0)),
                id=str(d.get("id", "")),
            )
        except (KeyError, TypeError) as e:
            raise ValueError(f"not a reading: {type(e).__name__}: {e}") from None

    @classmethod
    def from_json(cls, text: str | bytes) -> Reading:
        try:
            return cls.from_dict(json.loads(text))
        except json.JSONDecodeError as e:
            raise ValueError(f"a reading is JSON; this is not: {e}") from None


def kinds_of_targets(targets: list[dict]) -> frozenset[tuple[str, str]]:
    """Instruction-file targets ("na" = any) -> the set of kinds they cover."""
    out = set()
    for t in targets:
        color, shape = str(t.get("color", "na")).lower(), str(t.get("shape", "na")).lower()
        for c in COLORS if color == "na" else (color,):
            for s in SHAPES if shape == "na" else (shape,):
                out.add((c, s))
    unknown = out - set(KINDS)
    if unknown:
        raise ValueError(
            f"unknown target kinds {sorted(unknown)}; colours {COLORS}, shapes {SHAPES} or 'na'"
        )
    return frozenset(out)
