"""Smoke test of scripts/bench_env.py: tiny durations, the JSON schema, no bars checked."""

from __future__ import annotations

import importlib.util
import json
import math
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "bench_env.py"

REQUIRED_KEYS = {
    "multigrid_agent_steps_per_s",
    "batched_best_agent_steps_per_s",
    "batched_best_n",
    "batched_agent_steps_per_s",
    "single_gym_agent_steps_per_s",
    "ratio_batched_vs_multigrid",
    "ratio_single_vs_multigrid",
    "machine",
}


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_env", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    sys.modules["bench_env"] = module  # dataclasses look their module up there
    try:
        spec.loader.exec_module(module)
        yield module
    finally:
        sys.modules.pop("bench_env", None)


def _positive(x) -> bool:
    return isinstance(x, float) and math.isfinite(x) and x > 0


def test_measure_batched_core(bench):
    # N below core.PARALLEL_THRESHOLD: serial kernels only, so a cold numba cache stays cheap.
    r = bench.measure_batched(2, seconds=0.05, repeats=2)
    assert _positive(r["best"])
    assert len(r["repeats"]) == 2
    assert r["agents_per_step"] == 2 * 3  # worlds x agents


def test_json_schema_core_only(bench, tmp_path):
    out = tmp_path / "bench.json"
    quick = ["--seconds", "0.05", "--repeats", "1", "--ns", "1", "4"]
    rc = bench.main([*quick, "--no-gym", "--no-multigrid", "--json", str(out)])
    assert rc == 0
    result = json.loads(out.read_text())
    assert result.keys() >= REQUIRED_KEYS
    assert set(result["batched_agent_steps_per_s"]) == {"1", "4"}
    assert all(_positive(v) for v in result["batched_agent_steps_per_s"].values())
    assert set(result["batched_kernels"]) == {"1", "4"}
    assert set(result["batched_kernels"].values()) <= {"serial", "parallel"}
    assert result["batched_best_n"] in (1, 4)
    assert result["batched_best_agent_steps_per_s"] == max(
        result["batched_agent_steps_per_s"].values()
    )
    assert result["multigrid_agent_steps_per_s"] is None
    assert result["single_gym_agent_steps_per_s"] is None
    assert result["ratio_batched_vs_multigrid"] is None
    machine = result["machine"]
    for key in ("cores", "numba_threads", "load_average_before", "load_average_after"):
        assert key in machine


def test_single_gym_env(bench):
    why = bench.gym_available()
    if why is not None:
        pytest.skip(f"{bench.GYM_ID} not available: {why}")
    r = bench.measure_single_gym(seconds=0.05, repeats=1)
    assert _positive(r["best"])


def test_multigrid_equivalent(bench):
    pytest.importorskip("multigrid")
    env = bench.make_multigrid_env(seed=0)
    assert (env.width, env.height, env.num_agents, env.max_steps) == (20, 20, 3, 200)
    kinds = [obj.type.value for obj in env.grid.grid if obj is not None]
    assert kinds.count("ball") == 10 and kinds.count("box") == 10
    obs, *_ = env.step(dict.fromkeys(range(3), 6))
    assert obs[0]["image"].shape == (7, 7, 3)
    r = bench.measure_multigrid(seconds=0.05, repeats=1)
    assert _positive(r["best"])
    result = bench.run_bench(seconds=0.05, repeats=1, ns=(1,), gym=False, multigrid=True)
    assert _positive(result["multigrid_agent_steps_per_s"])
    assert _positive(result["ratio_batched_vs_multigrid"])
