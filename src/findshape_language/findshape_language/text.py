"""Instruction text checks shared by the encoder, the cache and the language node (no torch).

Policy for awkward input, decided once here so every entry point behaves the same:

* Unicode is NFKC-normalised (full-width letters, ligatures -> plain forms).
* Control, format, private-use and surrogate characters (categories Cc, Cf, Co, Cs) are
  *stripped*, except whitespace controls (tab, newline, ...), which count as whitespace.
  Stripping rather than rejecting keeps pasted text with a stray BOM or NUL usable; lone
  surrogates must go because the Rust tokenizer rejects them with an opaque TypeError.
* Runs of whitespace within a line collapse to one space; leading/trailing whitespace is
  dropped. Line breaks are kept, one for any run of them: a list typed one item per line
  ("collect:\nall balls\nyellow boxes") is a list, and the reader reads a line break between
  two words as a comma.
* What is left must be non-empty and at most ``MAX_CHARS`` characters.
* Non-English text and emoji are accepted: the WordPiece tokenizer maps what its vocabulary
  lacks to ``[UNK]``, so they encode fine (the gate is then uninformed about those words).
  Whether an instruction *means* anything is the reader's job (``reader.py``).
"""

from __future__ import annotations

import unicodedata

MAX_CHARS = 500
"""Longest accepted instruction, in characters after normalisation."""

_HARD_MAX_CHARS = 100 * MAX_CHARS  # raw input above this is refused before normalising
_STRIP_CATEGORIES = frozenset({"Cc", "Cf", "Co", "Cs"})


class InstructionTextError(ValueError):
    """The instruction text cannot be encoded (empty, too long, not a string)."""


class EncoderNotFoundError(RuntimeError):
    """No text encoder could be loaded from what was asked for; the message lists what was tried."""


def _keep(ch: str) -> bool:
    return ch.isspace() or unicodedata.category(ch) not in _STRIP_CATEGORIES


def normalize_instruction(text: object) -> str:
    """Return the canonical form of ``text`` (the cache key), or raise InstructionTextError."""
    if not isinstance(text, str):
        raise InstructionTextError(f"instruction must be a str, got {type(text).__name__}")
    if len(text) > _HARD_MAX_CHARS:
        raise InstructionTextError(_too_long(len(text)))
    text = unicodedata.normalize("NFKC", text)
    kept = "".join(ch for ch in text if _keep(ch)).replace("\r\n", "\n").replace("\r", "\n")
    lines = (" ".join(line.split()) for line in kept.split("\n"))
    text = "\n".join(line for line in lines if line)
    if not text:
        raise InstructionTextError(
            "instruction is empty (nothing left after removing whitespace and control characters)"
        )
    if len(text) > MAX_CHARS:
        raise InstructionTextError(_too_long(len(text)))
    return text


def _too_long(n: int) -> str:
    return f"instruction is too long: {n} characters; the limit is {MAX_CHARS} characters"


def preview(text: str, n: int = 40) -> str:
    """Short repr of ``text`` for error messages."""
    return repr(text if len(text) <= n else text[:n] + "...")
