"""The instruction grammar lives in findshape_sim (the world needs it for rewards); re-exported
here so language-side code has one import root."""

from findshape_sim.grammar import InstructionError, Task, parse_instruction

__all__ = ["InstructionError", "Task", "parse_instruction"]
