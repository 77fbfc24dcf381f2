#!/usr/bin/env python3
"""Choose a run's checkpoint to ship, from the run's own training statistics.

    python scripts/pick_checkpoint.py RUN [--copy DEST]

Among the snapshots (and the final checkpoint) written in the run's last curriculum stage (the
full world), picks the one whose training episodes, at that update, had the highest success x
precision (``progress.csv``: the last 400 finished episodes). No evaluation split is looked
at. Prints the choice; ``--copy`` copies its weights and config to DEST (for example
src/findshape_policy/findshape_policy/data/default).
"""

from __future__ import annotations

import argparse
import csv
import json
import shutil
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("--copy", default=None)
    args = p.parse_args(argv)
    run = Path(args.run)
    try:
        rows = {int(r["update"]): r for r in csv.DictReader((run / "progress.csv").open())}
    except (OSError, KeyError, ValueError) as exc:
        print(
            f"pick_checkpoint.py: error: cannot read {run / 'progress.csv'}: {exc}", file=sys.stderr
        )
        return 2
    last_stage = max(int(r["stage"]) for r in rows.values())
    candidates = [*sorted(run.glob("snapshots/update_*")), run / "checkpoint"]
    scored = []
    for folder in candidates:
        config = folder / "config.json"
        if not config.exists():
            continue
        update = json.loads(config.read_text())["progress"]["updates"]
        row = rows.get(update)
        if row is None or int(row["stage"]) != last_stage:
            continue
        score = float(row["charts/success_rate"]) * float(row["charts/precision"])
        scored.append((score, update, folder, row))
    if not scored:
        print(
            f"pick_checkpoint.py: error: no checkpoint of {run} from its last stage",
            file=sys.stderr,
        )
        return 2
    for score, update, folder, row in sorted(scored, key=lambda s: s[1]):
        print(
            f"update {update:6d}  success {float(row['charts/success_rate']):.3f}  "
            f"precision {float(row['charts/precision']):.3f}  score {score:.3f}  {folder}"
        )
    score, update, folder, row = max(scored, key=lambda s: (s[0], s[1]))
    print(f"chosen: {folder} (update {update}, score {score:.3f})")
    if args.copy:
        dest = Path(args.copy)
        dest.mkdir(parents=True, exist_ok=True)
        for name in ("model.safetensors", "config.json"):
            shutil.copy2(folder / name, dest / name)
        print(f"copied to {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
