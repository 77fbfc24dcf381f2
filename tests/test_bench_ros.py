"""Smoke test of scripts/bench_ros.py: tiny durations, the tiny-encoder checkpoint, the JSON
schema and clean node exits; the bars are not checked (that is the benchmark's job)."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from findshape_policy.untrained import make_untrained_checkpoint

ROOT = Path(__file__).resolve().parents[1]
FLEET_KEYS = {
    "obs_to_action_ms_median",
    "obs_to_action_ms_p99",
    "obs_to_action_paced_ms_median",
    "obs_to_action_paced_steps_per_s",
    "lockstep_steps_per_s",
    "instruction_to_gate_ms_median",
}


def test_bench_ros_smoke(tmp_path):
    ck = make_untrained_checkpoint(tmp_path / "ck")
    out = tmp_path / "bench.json"
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "bench_ros.py"),
        "--json",
        str(out),
        "--seconds",
        "0.7",
        "--instructions",
        "2",
        "--pingpong-rounds",
        "20",
        "--checkpoint",
        str(ck),
        "--soak",
        "1.5",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=170, cwd=ROOT)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = json.loads(out.read_text())
    assert results["pingpong_ms_median"] > 0 and results["pingpong_events_ms_median"] > 0
    assert results["pingpong_paced_ms_median"] > 0
    for fleet in ("agents_3", "agents_30"):
        r = results[fleet]
        assert set(r) >= FLEET_KEYS, (fleet, sorted(r))
        assert all(math.isfinite(r[k]) and r[k] > 0 for k in FLEET_KEYS), (fleet, r)
        assert r["exit_codes"] == {"sim": 0, "language": 0, "policy": 0}, r["exit_codes"]
    assert results["agents_30"]["latency_agents_probed"] == [0, 15, 29]
    soak = results["agents_3"]["soak"]
    assert set(soak["rss_mb"]) == {"sim", "language", "policy", "bench"}
    assert all(len(v) >= 2 and min(v) > 10 for v in soak["rss_mb"].values()), soak
    assert math.isfinite(soak["max_growth_mb"]) and "soak" not in results["agents_30"]
    assert any(line.startswith(("PASS", "FAIL")) for line in results["bars"])
    assert "agents_3:" in proc.stdout and "Traceback" not in proc.stderr
