"""A script's ``main`` called in the test process: what a test of a script's arguments,
output and exit code checks, without a fresh Python (its torch import alone costs 3-5 s of
CPU, more under load). Tests of how a script behaves as a process (signals, a one-line
error with no traceback on bad flags, imports without ROS) still spawn it."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
# As when a script runs: its folder is on the path (scripts import study.py).
if str(ROOT / "scripts") not in sys.path:
    sys.path.append(str(ROOT / "scripts"))


def load_script(name: str) -> ModuleType:
    """``scripts/<name>.py`` as a module (its ``__main__`` block does not run)."""
    spec = importlib.util.spec_from_file_location(f"script_{name}", ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run_script(
    name: str, argv: list[str], capsys, module: ModuleType | None = None
) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``scripts/<name>.py argv`` run in this process
    (``module``: that script as ``load_script`` gave it, e.g. with something patched)."""
    capsys.readouterr()  # what came before is not this run's
    try:
        code = (module or load_script(name)).main(list(argv))
    except SystemExit as e:  # argparse's errors
        code = e.code if isinstance(e.code, int) else 1
    out = capsys.readouterr()
    return int(code or 0), out.out, out.err
