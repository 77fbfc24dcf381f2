#!/usr/bin/env python3
"""Score the reader alone on instruction files in the paper's format.

    python scripts/evaluate_language.py --instructions operator/natural --json out/lang.json
    python scripts/evaluate_language.py --instructions a.json b.json --show

Entries with targets must be read as exactly their set of kinds; ``{"instruction": ...,
"expect": "refuse"}`` entries must be refused. Per file (and over all of them) it prints
``exact_match`` (share of entries with targets read exactly), ``refused_when_expected``,
``false_refusals`` (share of entries with targets that were refused) and ``misread`` (share
of all entries read as a task that is not the expected one). ``--json`` writes
``{"overall": {...}, "per_instruction": [...], "per_file": {...}}``. Bad input exits 2
with one line.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):
        self.exit(2, f"evaluate_language.py: error: {message}\n")


def score(rows: list[dict]) -> dict:
    valid = [r for r in rows if r["expected"] != "refuse"]
    refuse = [r for r in rows if r["expected"] == "refuse"]
    misread = [r for r in rows if not r["refused"] and not r["correct"]]
    return {
        "entries": len(rows),
        "exact_match": sum(r["correct"] for r in valid) / len(valid) if valid else None,
        "refused_when_expected": sum(r["refused"] for r in refuse) / len(refuse)
        if refuse
        else None,
        "false_refusals": sum(r["refused"] for r in valid) / len(valid) if valid else None,
        "misread": len(misread) / len(rows) if rows else None,
    }


def read_file(reader, source: str) -> list[dict]:
    from findshape_sim.instructions import load_instructions
    from findshape_sim.reading import kinds_of_targets

    items = load_instructions(source)
    rows = []
    cases = [(e.instruction, e.to_json()["targets"]) for e in items.entries]
    cases += [(text, None) for text in items.refusals]
    for text, targets in cases:
        r = reader.read(text)
        expected = "refuse" if targets is None else sorted(kinds_of_targets(targets))
        correct = (
            r.refused if targets is None else (not r.refused and set(r.kinds) == set(expected))
        )
        rows.append({
            "file": source, "instruction": text,
            "expected": expected if targets is None else [list(k) for k in expected],
            "reading": [list(k) for k in r.kinds], "refused": r.refused,
            "reason": r.refusal, "correct": bool(correct),
        })  # fmt: skip
    return rows


def _fmt(x) -> str:
    return "   -  " if x is None else f"{100 * x:5.1f}%"


def main(argv: list[str] | None = None) -> int:
    p = _Parser(description="Score the reader on instruction files.")
    p.add_argument("--instructions", nargs="+", required=True,
                   help="shipped set names (e.g. operator/natural) or JSON files")  # fmt: skip
    p.add_argument("--json", dest="json_out", default=None)
    p.add_argument("--reader", default=None, help="a reader folder (default: shipped)")
    p.add_argument("--encoder", default=None, help="override the reader's encoder")
    p.add_argument("--show", action="store_true", help="print every wrong entry")
    a = p.parse_args(argv)
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    from findshape_language.reader import load_reader
    from findshape_sim.instructions import InstructionFileError

    try:
        reader = load_reader(a.reader, a.encoder)
    except (OSError, ValueError, RuntimeError) as e:
        print(f"evaluate_language.py: error: cannot load the reader: {e}", file=sys.stderr)
        return 2
    rows, per_file = [], {}
    for source in a.instructions:
        try:
            got = read_file(reader, source)
        except (InstructionFileError, OSError, ValueError) as e:
            print(f"evaluate_language.py: error: --instructions {source!r}: {e}", file=sys.stderr)
            return 2
        per_file[source] = score(got)
        rows += got
    overall = score(rows)
    print(f"{'set':28s} {'entries':>7s} {'exact':>7s} {'refused':>7s} {'false-ref':>9s} "
          f"{'misread':>7s}")  # fmt: skip
    for name, m in [*per_file.items(), ("overall", overall)]:
        print(f"{name:28s} {m['entries']:7d} {_fmt(m['exact_match']):>7s} "
              f"{_fmt(m['refused_when_expected']):>7s} {_fmt(m['false_refusals']):>9s} "
              f"{_fmt(m['misread']):>7s}")  # fmt: skip
    if a.show:
        for r in rows:
            if not r["correct"]:
                got = f"refused ({r['reason']})" if r["refused"] else r["reading"]
                print(f"  WRONG {r['instruction']!r}: expected {r['expected']}, got {got}")
    if a.json_out:
        out = Path(a.json_out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps({"overall": overall, "per_instruction": rows,
                                   "per_file": per_file}, indent=2) + "\n")  # fmt: skip
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
