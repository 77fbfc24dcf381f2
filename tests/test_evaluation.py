"""evaluate(): balance, determinism, batch independence, metrics, JSON; scripts/evaluate.py."""

from __future__ import annotations

import importlib.util
import json
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

from findshape_sim.baselines import make_baseline
from findshape_sim.config import WorldConfig
from findshape_sim.constants import STILL
from findshape_sim.core import BatchedWorld
from findshape_sim.evaluation import EvalResult, evaluate
from findshape_sim.tasks import Target, Task

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "evaluate.py"
TASKS = [
    Task((Target.from_names("red", "box"),), "collect the red boxes"),
    Task((Target.from_names("yellow", "na"),), "find all yellow objects"),
    Task(
        (Target.from_names("blue", "ball"), Target.from_names("green", "box")),
        "get the blue balls and the green boxes",
    ),
]
METRIC_KEYS = {"success_rate", "precision", "mean_steps", "mean_team_reward", "episodes"}


class StillActor:
    """Never moves; records each world's layout at start."""

    name = "still"

    def __init__(self) -> None:
        self.layouts: list[np.ndarray] = []

    def start(self, world) -> None:
        self.layouts += list(world.grid.copy() * 8 + world.color)

    def act(self, obs, world) -> np.ndarray:
        return np.full(obs.shape[:2], STILL, dtype=np.int64)

    def restart(self, worlds, world) -> None:
        pass


def test_balanced_first_episodes_and_none_metrics() -> None:
    config = WorldConfig(max_steps=5)
    result = evaluate(StillActor(), TASKS, episodes=7, seed=0, config=config)
    assert [e["entry"] for e in result.episodes] == [0, 1, 2, 0, 1, 2, 0]
    assert [e["world"] for e in result.episodes] == list(range(7))
    assert [m.episodes for _, _, m in result.per_instruction] == [3, 2, 2]
    assert all(e["steps"] == 5 and not e["success"] for e in result.episodes)
    o = result.overall
    assert (o.success_rate, o.precision, o.mean_steps, o.episodes) == (0.0, 0.0, None, 7)
    assert [text for text, _, _ in result.per_instruction] == [t.instruction for t in TASKS]


def test_layouts_do_not_depend_on_the_batch() -> None:
    whole, chunked = StillActor(), StillActor()
    config = WorldConfig(max_steps=2)
    evaluate(whole, TASKS, episodes=10, seed=5, config=config)
    evaluate(chunked, TASKS, episodes=10, seed=5, config=config, batch=3)
    assert len(chunked.layouts) == 10
    assert all(np.array_equal(a, b) for a, b in zip(whole.layouts, chunked.layouts, strict=True))
    plain = BatchedWorld(10, seed=5)  # episode i is world i of BatchedWorld(seed=seed)
    for k in range(10):
        plain.set_task(k, TASKS[k % len(TASKS)], reset=False)
    plain.reset()
    assert np.array_equal(np.stack(whole.layouts), plain.grid * 8 + plain.color)
    other = StillActor()
    evaluate(other, TASKS, episodes=10, seed=6, config=config)
    assert not np.array_equal(whole.layouts[0], other.layouts[0])


def test_deterministic_under_a_seed() -> None:
    for name in ("random", "explorer"):
        actor = make_baseline(name, seed=2)
        a = evaluate(actor, TASKS, episodes=12, seed=3).to_json()
        b = evaluate(actor, TASKS, episodes=12, seed=3).to_json()  # same actor, again
        assert a == b
    c = evaluate(make_baseline("random", seed=2), TASKS, episodes=12, seed=4).to_json()
    assert c != a


def check_schema(doc: dict) -> None:
    assert set(doc) - {"skipped_refusal_entries", "reader_refused"} == {
        "overall",
        "per_instruction",
        "policy",
        "instructions",
        "seed",
        "config",
    }
    assert set(doc["overall"]) == METRIC_KEYS
    for row in doc["per_instruction"]:
        assert set(row) == METRIC_KEYS | {"instruction", "targets"}
        assert all(set(t) == {"shape", "color"} for t in row["targets"])
        assert 0.0 <= row["success_rate"] <= 1.0 and 0.0 <= row["precision"] <= 1.0
    assert sum(r["episodes"] for r in doc["per_instruction"]) == doc["overall"]["episodes"]
    assert doc["config"]["size"] == 20 and "rewards" in doc["config"]


def test_json_schema() -> None:
    result = evaluate(make_baseline("oracle"), TASKS, episodes=6, seed=1)
    assert isinstance(result, EvalResult)
    doc = json.loads(json.dumps(result.to_json()))  # plain JSON types only
    check_schema(doc)
    assert doc["policy"] == "oracle" and doc["seed"] == 1 and doc["instructions"] == "tasks"
    assert doc["per_instruction"][2]["targets"] == [
        {"shape": "ball", "color": "blue"},
        {"shape": "box", "color": "green"},
    ]
    assert doc["overall"]["success_rate"] == 1.0
    table = result.format_table()
    assert "overall" in table and "get the blue balls and the green boxes" in table


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="episodes"):
        evaluate(StillActor(), TASKS, episodes=0)
    with pytest.raises(ValueError, match="batch"):
        evaluate(StillActor(), TASKS, episodes=3, batch=0)


# ------------------------------------------------------------------------- the script
def load_script():
    spec = importlib.util.spec_from_file_location("evaluate_script", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_main(capsys, *argv: str) -> tuple[int, str, str]:
    try:
        rc = load_script().main(list(argv))
    except SystemExit as stop:  # argparse
        rc = stop.code
    out, err = capsys.readouterr()
    return rc, out, err


def write_instructions(path: Path, entries) -> Path:
    path.write_text(json.dumps(entries), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--episodes", "many"], "--episodes"),
        (["--no-such-flag"], "--no-such-flag"),
        (["--instructions", "/nonexistent/set.json"], "/nonexistent/set.json"),
        (["--view_size", "4"], "view_size"),
        (["--episodes", "0"], "--episodes"),
    ],
)
def test_script_rejects_bad_input_in_one_line(capsys, argv, needle) -> None:
    rc, out, err = run_main(capsys, *argv)
    assert rc == 2 and out == ""
    assert err.count("\n") == 1 and needle in err and err.startswith("evaluate.py: error:")


def test_script_rejects_malformed_files(capsys, tmp_path) -> None:
    broken = tmp_path / "broken.json"
    broken.write_text("[{", encoding="utf-8")
    wrong = write_instructions(
        tmp_path / "wrong.json", [{"instruction": "get the red boxes", "targets": "red"}]
    )
    for path in (broken, wrong):
        rc, _, err = run_main(capsys, "--instructions", str(path), "--episodes", "2")
        assert rc == 2 and err.count("\n") == 1 and path.name in err


def test_script_writes_json(capsys, tmp_path) -> None:
    source = write_instructions(
        tmp_path / "mine.json",
        [
            {"instruction": "collect the red boxes", "targets": [{"shape": "box", "color": "red"}]},
            {"instruction": "find the balls", "targets": [{"shape": "ball", "color": "na"}]},
        ],
    )
    out_path = tmp_path / "deep" / "eval.json"
    rc, out, err = run_main(
        capsys,
        "--policy",
        "oracle",
        "--instructions",
        str(source),
        "--episodes",
        "4",
        "--seed",
        "3",
        "--json",
        str(out_path),
        "--max_steps",
        "150",
    )
    assert rc == 0, err
    assert "overall" in out and "find the balls" in out
    doc = json.loads(out_path.read_text())
    check_schema(doc)
    assert doc["policy"] == "oracle" and doc["instructions"] == "mine"
    assert doc["config"]["max_steps"] == 150 and doc["overall"]["episodes"] == 4


def test_script_bad_flag_is_one_line_without_traceback() -> None:
    proc = subprocess.run(
        [sys.executable, str(SCRIPT), "--episodes", "many"],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=ROOT,
    )
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr


def test_script_policy_that_cannot_load_is_one_line(capsys, monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "findshape_policy.actor", None)  # not written yet
    rc, out, err = run_main(capsys, "--policy", "runs/x", "--episodes", "2")
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "load_actor" in err and "runs/x" in err

    def load_actor(path, **_):
        raise FileNotFoundError(f"no checkpoint at {path}")

    fake = types.ModuleType("findshape_policy.actor")
    fake.load_actor = load_actor
    monkeypatch.setitem(sys.modules, "findshape_policy.actor", fake)
    rc, out, err = run_main(capsys, "--policy", "/nonexistent/ckpt", "--episodes", "2")
    assert rc == 2 and out == "" and err.count("\n") == 1
    assert "no checkpoint at /nonexistent/ckpt" in err
