"""scripts/pick_checkpoint.py: the shipped checkpoint is chosen from training statistics."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HEADER = "update,stage,charts/success_rate,charts/precision\n"


def _snapshot(folder: Path, update: int) -> None:
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"progress": {"updates": update}}))
    (folder / "model.safetensors").write_bytes(b"weights %d" % update)


def _pick(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "pick_checkpoint.py"), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_best_last_stage_snapshot_is_chosen_and_copied(tmp_path: Path) -> None:
    run = tmp_path / "run"
    run.mkdir()
    # Update 1 scores best but is from an earlier stage; 2 beats 3 (the final checkpoint).
    (run / "progress.csv").write_text(HEADER + "1,0,1.0,1.0\n2,1,0.9,0.8\n3,1,0.9,0.5\n")
    _snapshot(run / "snapshots" / "update_000001", 1)
    _snapshot(run / "snapshots" / "update_000002", 2)
    _snapshot(run / "checkpoint", 3)
    proc = _pick(str(run), "--copy", str(tmp_path / "out"))
    assert proc.returncode == 0, proc.stderr
    assert "chosen: " + str(run / "snapshots" / "update_000002") in proc.stdout
    assert (tmp_path / "out" / "model.safetensors").read_bytes() == b"weights 2"


def test_a_run_without_statistics_is_one_line_error(tmp_path: Path) -> None:
    proc = _pick(str(tmp_path / "missing"))
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "progress.csv" in proc.stderr
