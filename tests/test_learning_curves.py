"""scripts/learning_curves.py: runs' progress.csv on one figure; a folder that is no run is
one readable error."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
HEADER = "update,frames,agent_frames,stage,charts/agent_fps,charts/success_rate,charts/precision\n"


def _script():
    spec = importlib.util.spec_from_file_location(
        "learning_curves", ROOT / "scripts" / "learning_curves.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _run(folder: Path, success: list[float]) -> Path:
    folder.mkdir()
    rows = [f"{i},{i * 100},{i * 300},0,1000,{s},nan\n" for i, s in enumerate(success, 1)]
    (folder / "progress.csv").write_text(HEADER + "".join(rows))
    return folder


def test_two_runs_on_one_figure(tmp_path):
    a = _run(tmp_path / "a", [0.1, 0.5, 0.9])
    b = _run(tmp_path / "b", [0.2, 0.2, 0.4, 0.6])
    out = tmp_path / "fig.png"
    assert _script().main([f"{a}=first", str(b), "--out", str(out), "--smooth", "2"]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    run = _script().read_run(b)
    assert list(run["agent_frames"]) == [300, 600, 900, 1200]
    assert list(run["seconds"]) == [0.3, 0.6, 0.9, 1.2]


def test_a_folder_without_progress_is_one_error(tmp_path):
    with pytest.raises(SystemExit, match=r"progress\.csv not found"):
        _script().main([str(tmp_path), "--out", str(tmp_path / "x.png")])
