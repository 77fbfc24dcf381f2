"""The libraries import and read without ROS: an RL user's ``pip install`` and
``gymnasium.make`` never need rclpy, and the reader runs without it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

HIDE_ROS = textwrap.dedent(
    """
    import importlib.abc, sys

    class NoRos(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ("rclpy", "rosidl_runtime_py", "std_msgs", "rcl_interfaces"):
                raise ModuleNotFoundError(f"No module named {name!r} (hidden by the test)")
            return None

    sys.meta_path.insert(0, NoRos())
    """
)


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", HIDE_ROS + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=240)  # fmt: skip


def test_libraries_import_without_rclpy():
    out = _run("""
        import findshape_sim, findshape_language, findshape_policy
        import gymnasium
        env = gymnasium.make("FindShape20x20-v0")
        env.reset(seed=0)
        from findshape_sim.reading import Reading
        from findshape_language import compose, corpus, lexicon
        from findshape_policy import model
        assert "rclpy" not in sys.modules
        print("ok")
    """)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_the_reader_reads_without_rclpy():
    out = _run("""
        from findshape_language.reader import load_reader
        print(load_reader().read("grab the red boxes").words)
        assert "rclpy" not in sys.modules
    """)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("collecting: red boxes")


def test_architecture_page_names_only_modules_that_exist():
    import re
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "architecture.md").read_text()
    named = set(re.findall(r"`((?:findshape_\w+|scripts)/[\w/]+\.py)", text))
    assert len(named) >= 20
    missing = []
    for rel in named:
        package = rel.split("/")[0]
        path = root / rel if package == "scripts" else root / "src" / package / rel
        if not path.is_file():
            missing.append(rel)
    assert not missing, f"docs/architecture.md names modules that do not exist: {missing}"
