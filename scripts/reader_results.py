#!/usr/bin/env python3
"""The reader's figures on the blind operator-language sets, alone and with the policy.

    python scripts/reader_results.py [--episodes 200] [--out docs/reader]   (make reader-results)

For every set: the reader alone (``evaluate_language.py``'s figures) and, for the sets with
targets, ``evaluate.py --policy default`` on the full world (``--episodes`` episodes, seed
0): success and precision scored against the file's targets while the policy acts on what
the reader read. Writes ``results.json`` and ``results.md`` (the table docs/reader.md and
the README quote) to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SEEN = {
    **{
        f"operator/{n}": "development: looked at while building the reader"
        for n in ("dev", "natural", "synonyms", "lists", "typos", "negation", "relative", "refuse")
    },
    "operator_b/negation": "blind until scored once (80.4% exact, 12.5% misread); then seen",
    "operator_b/mixed": "blind until scored once (82.1% exact, 3.8% misread); then seen",
    "operator_c/negation": "blind until scored once (85.1% exact, 6.0% misread); then seen",
    "operator_c/mixed": "blind until scored once (94.3% exact, 0.0% misread); then seen",
    "operator_d/negation": "blind until scored once (80.0% exact, 11.7% misread); then seen",
    "operator_d/mixed": "blind until scored once (95.8% exact, 3.3% misread); then seen",
    "operator_d/lists": "blind until scored once (95.0% exact, 2.5% misread); then seen",
    "operator_e/natural": "blind until scored once (90.0% exact, 7.5% misread); then seen",
    "operator_e/synonyms_typos": "blind until scored once (95.0% exact, 2.5% misread); then seen",
    "operator_e/negation": "blind until scored once (88.0% exact, 4.0% misread); then seen",
    "operator_e/lists": "blind until scored once (90.0% exact, 5.0% misread); then seen",
    "operator_e/refuse": "blind until scored once (100.0% refused, 0.0% misread); then seen",
    "operator_f/natural": "blind until scored once (80.0% exact, 7.5% misread); then seen",
    "operator_f/synonyms_typos": "blind until scored once (97.5% exact, 2.5% misread); then seen",
    "operator_f/negation": "blind until scored once (86.0% exact, 6.0% misread); then seen",
    "operator_f/lists": "blind until scored once (90.0% exact, 2.5% misread); then seen",
    "operator_f/refuse": "blind until scored once (90.0% refused, 10.0% misread); then seen",
    "operator_g/natural": "blind until scored once (90.0% exact, 0.0% misread); then seen",
    "operator_g/synonyms_typos": "blind until scored once (90.0% exact, 2.5% misread); then seen",
    "operator_g/negation": "blind until scored once (84.0% exact, 14.0% misread); then seen",
    "operator_g/lists": "blind until scored once (90.0% exact, 5.0% misread); then seen",
    "operator_g/refuse": "blind until scored once (95.0% refused, 5.0% misread); then seen",
    "operator_h/natural": "blind until scored once by an unshipped version (65.0% exact, "
    "5.0% misread); then seen",
    "operator_h/synonyms_typos": "blind until scored once by an unshipped version (92.5% exact, "
    "2.5% misread); then seen",
    "operator_h/negation": "blind until scored once by an unshipped version (70.0% exact, "
    "18.0% misread); then seen",
    "operator_h/lists": "blind until scored once by an unshipped version (85.0% exact, "
    "10.0% misread); then seen",
    "operator_h/refuse": "blind until scored once by an unshipped version (92.5% refused, "
    "7.5% misread); then seen",
    "operator_i/natural": "blind until scored once (92.5% exact, 0.0% misread); then seen",
    "operator_i/synonyms_typos": "blind until scored once (95.0% exact, 2.5% misread); then seen",
    "operator_i/negation": "blind until scored once (92.0% exact, 2.0% misread); then seen",
    "operator_i/lists": "blind until scored once (100.0% exact, 0.0% misread); then seen",
    "operator_i/refuse": "blind until scored once (97.5% refused, 2.5% misread); then seen",
    "operator_j/natural": "blind until scored once (87.5% exact, 0.0% misread); then seen",
    "operator_j/synonyms_typos": "blind until scored once (87.5% exact, 5.0% misread); then seen",
    "operator_j/negation": "blind until scored once (96.0% exact, 0.0% misread); then seen",
    "operator_j/lists": "blind until scored once (90.0% exact, 2.5% misread); then seen",
    "operator_j/refuse": "blind until scored once (100.0% refused, 0.0% misread); then seen",
    "operator_k/natural": "blind until scored once (70.0% exact, 7.5% misread); then seen",
    "operator_k/synonyms_typos": "blind until scored once (87.5% exact, 2.5% misread); then seen",
    "operator_k/negation": "blind until scored once (92.0% exact, 2.0% misread); then seen",
    "operator_k/lists": "blind until scored once (92.5% exact, 5.0% misread); then seen",
    "operator_k/refuse": "blind until scored once (100.0% refused, 0.0% misread); then seen",
    "operator_l/natural": "blind until scored once (77.5% exact, 2.5% misread); then seen",
    "operator_l/synonyms_typos": "blind until scored once (92.5% exact, 2.5% misread); then seen",
    "operator_l/negation": "blind until scored once (90.0% exact, 0.0% misread); then seen",
    "operator_l/lists": "blind until scored once (92.5% exact, 2.5% misread); then seen",
    "operator_l/refuse": "blind until scored once (95.0% refused, 5.0% misread); then seen",
    "operator_m/natural": "blind until scored once (75.6% exact, 4.5% misread); then seen",
    "operator_m/synonyms_typos": "blind until scored once (90.5% exact, 2.3% misread); then seen",
    "operator_m/negation": "blind until scored once (88.1% exact, 4.5% misread); then seen",
    "operator_m/lists": "blind until scored once (92.7% exact, 2.4% misread); then seen",
    "operator_m/refuse": "blind until scored once (97.5% refused, 2.5% misread); then seen",
    "operator_n/natural": "blind until scored once (92.9% exact, 2.4% misread); then seen",
    "operator_n/synonyms_typos": "blind until scored once (92.9% exact, 2.4% misread); then seen",
    "operator_n/negation": "blind until scored once (95.2% exact, 0.0% misread); then seen",
    "operator_n/lists": "blind until scored once (95.2% exact, 4.8% misread); then seen",
    "operator_n/refuse": "blind until scored once (100.0% refused, 0.0% misread); then seen",
    "operator_o/natural": "blind until scored once (92.9% exact, 0.0% misread); then seen",
    "operator_o/synonyms_typos": "blind until scored once (90.5% exact, 2.4% misread); then seen",
    "operator_o/negation": "blind until scored once (95.2% exact, 2.4% misread); then seen",
    "operator_o/lists": "blind until scored once (95.2% exact, 0.0% misread); then seen",
    "operator_o/refuse": "blind until scored once (97.5% refused, 2.5% misread); then seen",
    "operator_p/natural": "blind until scored once (78.6% exact, 4.8% misread); then seen",
    "operator_p/synonyms_typos": "blind until scored once (92.9% exact, 0.0% misread); then seen",
    "operator_p/negation": "blind until scored once (90.5% exact, 0.0% misread); then seen",
    "operator_p/lists": "blind until scored once (95.2% exact, 2.4% misread); then seen",
    "operator_p/refuse": "blind until scored once (97.5% refused, 2.5% misread); then seen",
    "operator_q/natural": "blind until scored once (100.0% exact, 0.0% misread); then seen",
    "operator_q/synonyms_typos": "blind until scored once (92.9% exact, 0.0% misread); then seen",
    "operator_q/negation": "blind until scored once (97.6% exact, 0.0% misread); then seen",
    "operator_q/lists": "blind until scored once (100.0% exact, 0.0% misread); then seen",
    "operator_q/refuse": "blind until scored once (97.5% refused, 2.5% misread); then seen",
    "paper": "our reconstruction of the paper's 20 sentences",
}


_FIRST = re.compile(r"scored once[^(]*\(([\d.]+)% (?:exact|refused), ([\d.]+)% misread\)")
_PARTS = ("natural", "synonyms_typos", "negation", "lists", "mixed", "refuse")


def first_scores() -> str:
    """Markdown: each blind set's first score (SEEN's notes), one row per set."""
    sets: dict[str, dict[str, str]] = {}
    for name, note in SEEN.items():
        if m := _FIRST.search(note):
            group, part = name.split("/")
            unshipped = " (unshipped version)" if "unshipped" in note else ""
            sets.setdefault(group + unshipped, {})[part] = f"{m[1]} / {m[2]}"
    parts = [p for p in _PARTS if any(p in row for row in sets.values())]
    lines = [
        "| blind set | " + " | ".join(p.replace("_", " and ") for p in parts) + " |",
        "|---|" + "---|" * len(parts),
    ]
    for group, row in sets.items():
        lines.append(f"| {group} | " + " | ".join(row.get(p, "–") for p in parts) + " |")
    return "\n".join(lines) + "\n"


def _run(args: list[str]) -> None:
    subprocess.run([sys.executable, *args], check=True, cwd=ROOT, stdout=subprocess.DEVNULL)


def render(doc: dict, out: Path) -> None:
    """results.md from the results document."""
    rows, overall = doc["sets"], doc["reader_overall"]

    def pct(x) -> str:
        return "–" if x is None else f"{100 * x:.1f}%"

    lines = [
        f"`python scripts/reader_results.py` ({doc['episodes']} episodes per set on the full "
        f"world, seed 0; load average {doc['loadavg'][0]:.1f}).",
        "",
        "| set | entries | exact match | refused when expected | false refusals | misread "
        "| policy success | policy precision | note |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        m, p = r["reader"], r.get("policy")
        lines.append(
            f"| {r['set']} | {m['entries']} | {pct(m['exact_match'])} | "
            f"{pct(m['refused_when_expected'])} | {pct(m['false_refusals'])} | "
            f"{pct(m['misread'])} | {pct(p['success_rate']) if p else '–'} | "
            f"{pct(p['precision']) if p else '–'} | {r['note']} |"
        )
    o = overall
    lines.append(f"| **all** | {o['entries']} | {pct(o['exact_match'])} | "
                 f"{pct(o['refused_when_expected'])} | {pct(o['false_refusals'])} | "
                 f"{pct(o['misread'])} | | | |")  # fmt: skip
    (out / "results.md").write_text("\n".join(lines) + "\n")
    (out / "first_scores.md").write_text(first_scores())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--episodes", type=int, default=200)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "reader")
    ap.add_argument("--sets", nargs="*", default=None, help="default: paper + operator sets")
    ap.add_argument("--render-only", action="store_true",
                    help="rewrite results.md from results.json, running nothing")  # fmt: skip
    a = ap.parse_args(argv)
    if a.render_only:
        doc = json.loads((a.out / "results.json").read_text())
        for r in doc["sets"]:
            r["note"] = SEEN.get(r["set"], "")
        render(doc, a.out)
        return 0
    os.environ.setdefault("OMP_WAIT_POLICY", "passive")
    sys.path.insert(0, str(ROOT / "src" / "findshape_sim"))
    from findshape_sim.instructions import OPERATOR_SETS, load_instructions

    sets = a.sets or ["paper", *OPERATOR_SETS]
    a.out.mkdir(parents=True, exist_ok=True)
    tmp = a.out / "tmp"
    tmp.mkdir(exist_ok=True)
    t0 = time.perf_counter()
    lang = tmp / "language.json"
    _run(["scripts/evaluate_language.py", "--json", str(lang), "--instructions", *sets])
    per_file = json.loads(lang.read_text())["per_file"]
    overall = json.loads(lang.read_text())["overall"]
    rows = []
    for name in sets:
        row = {"set": name, "reader": per_file[name], "note": SEEN.get(name, "")}
        if load_instructions(name).entries:
            out = tmp / (name.replace("/", "_") + ".json")
            _run(["scripts/evaluate.py", "--policy", "default", "--instructions", name,
                  "--episodes", str(a.episodes), "--seed", "0", "--json", str(out)])  # fmt: skip
            res = json.loads(out.read_text())
            row["policy"] = {**res["overall"], "reader_refused": len(res["reader_refused"])}
        rows.append(row)
        print(f"{name}: done ({time.perf_counter() - t0:.0f} s)", flush=True)
    doc = {"command": "python scripts/reader_results.py", "episodes": a.episodes,
           "reader_overall": overall, "sets": rows, "loadavg": os.getloadavg(),
           "wall_s": round(time.perf_counter() - t0, 1)}  # fmt: skip
    (a.out / "results.json").write_text(json.dumps(doc, indent=2) + "\n")

    render(doc, a.out)
    for f in tmp.iterdir():
        f.unlink()
    tmp.rmdir()
    print((a.out / "results.md").read_text())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
