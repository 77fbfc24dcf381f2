"""The libraries import and read without ROS: an RL user's ``pip install`` and
``gymnasium.make`` never need rclpy, and the reader runs without it. All ROS code is in
``findshape_ros``, on top: no library mentions rclpy or imports it."""

from __future__ import annotations

import subprocess
import sys
import textwrap

HIDE_ROS = textwrap.dedent(
    """
    import importlib.abc, sys

    ROS = ("rclpy", "rosidl_runtime_py", "rcl_interfaces", "builtin_interfaces", "findshape_ros",
           "findshape_interfaces", "rosbags", "mcap")

    class NoRos(importlib.abc.MetaPathFinder):
        def find_spec(self, name, path=None, target=None):
            if name.split(".")[0] in ROS or name.split(".")[0].endswith("_msgs"):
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


def test_every_library_module_imports_without_ros():
    out = _run("""
        import importlib, pkgutil
        for package in ("findshape_sim", "findshape_language", "findshape_policy"):
            root = importlib.import_module(package)
            for info in pkgutil.walk_packages(root.__path__, package + "."):
                importlib.import_module(info.name)
        assert "rclpy" not in sys.modules
        print("ok")
    """)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr[-2000:]


def test_no_library_holds_ros_code():
    """``grep -rl rclpy`` over the three libraries finds nothing, and none imports the ROS
    package above it."""
    import re
    from pathlib import Path

    src = Path(__file__).resolve().parents[1] / "src"
    found = []
    for package in ("findshape_sim", "findshape_language", "findshape_policy"):
        for path in (src / package).rglob("*"):
            if path.suffix not in (".py", ".xml", ".cfg") or not path.is_file():
                continue
            text = path.read_text(errors="replace")
            if "rclpy" in text or re.search(r"^\s*(from|import) findshape_ros\b", text, re.M):
                found.append(str(path.relative_to(src)))
    assert not found, f"ROS code in a library: {found}"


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
