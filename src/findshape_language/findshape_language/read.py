"""Print what the reader understands an instruction to ask for, or why it refuses it.

    python -m findshape_language.read "Team, grab every red box and the blue balls too"
    collecting: blue balls, red boxes
    python -m findshape_language.read --json "make me a sandwich"
    python -m findshape_language.read --tags "every box that is red"   # why: each word's tag

Exit 0 with a reading or a refusal; 2 with one line when the reader cannot be loaded.
"""

from __future__ import annotations

import argparse
import os
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description="Read instructions with the FindShape reader.")
    ap.add_argument("text", nargs="+", help="one or more instructions")
    ap.add_argument("--reader", default=None, help="a reader folder (default: the shipped one)")
    ap.add_argument("--encoder", default=None, help="override the encoder (HF name or path)")
    ap.add_argument("--json", action="store_true", help="print each reading as JSON")
    ap.add_argument("--tags", action="store_true", help="also print each word's tag")
    a = ap.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    from .reader import load_reader

    try:
        reader = load_reader(a.reader, a.encoder)
    except (OSError, ValueError, RuntimeError) as e:
        print(f"read: error: {e}", file=sys.stderr)
        return 2
    for text in a.text:
        r = reader.read(text)
        print(r.to_json() if a.json else r.words)
        if a.tags:
            print("  " + " ".join(f"{w}/{t}" for w, t in reader.tags(text)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
