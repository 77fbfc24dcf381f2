#!/usr/bin/env python3
"""Build the interface package src/findshape_interfaces into this venv, with pip-only ROS 2.

    .venv/bin/python scripts/build_interfaces.py           # what `make setup` runs
    .venv/bin/python scripts/build_interfaces.py --force   # rebuild even if up to date
    .venv/bin/python scripts/build_interfaces.py --colcon build --base-paths src ...

A full ROS 2 install needs none of this: ``colcon build`` builds the package as any other.
With the ROS 2 wheels (``ros-jazzy-*`` on PyPI) this script does what a sourced ROS install
would (measured facts: ../shared/notes/ros-interfaces-from-pip.md):

- the wheels' CMake export files hard-code the wheel builder's Python and NumPy include
  folders (``/opt/python/cp311-cp311/...``); CMake refuses an imported target that names a
  folder that does not exist, so those paths are rewritten to this interpreter's (once;
  nothing else in the files changes);
- ``AMENT_PREFIX_PATH`` and ``CMAKE_PREFIX_PATH`` name the venv (where the wheels install
  their ``share/<pkg>/cmake``) and CMake is given this interpreter (``Python3_EXECUTABLE``);
- the package is configured in ``build/findshape_interfaces`` and installed into the venv's
  own prefix, laid out as the wheels are: its libraries in ``<venv>/lib`` (which the wheels'
  ``ros_wheels_bootstrapper`` puts on ``LD_LIBRARY_PATH`` as every venv Python starts, so
  rclpy's typesupport loading finds them with no variable set by the user), its Python
  package in the venv's site-packages, its ``share/`` and ament index entry in ``<venv>/share``.

Idempotent: a hash of the package's sources (and this script) is kept in
``<venv>/share/findshape_interfaces/build_hash``; when it matches and the package imports,
nothing is done. Quiet on success (one line when it builds); on failure the tail of the
build log and exit 1.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "findshape_interfaces"
SOURCE = ROOT / "src" / PACKAGE
BUILD = ROOT / "build" / PACKAGE
# the wheel builder's folders (manylinux image), as the wheels' CMake files name them
_BUILDER_INCLUDE = re.compile(r"/opt/python/cp3\d+-cp3\d+/include/python3\.\d+")
_BUILDER_NUMPY = re.compile(
    r"/opt/python/cp3\d+-cp3\d+/lib/python3\.\d+/site-packages/numpy/_core/include"
)
IMPORT_CHECK = (
    "from findshape_interfaces.action import Collect; "
    "from findshape_interfaces.msg import FleetStatus; "
    "from rclpy.type_support import check_for_type_support as c; "
    "c(Collect); c(FleetStatus)"
)


class BuildError(RuntimeError):
    pass


def source_hash() -> str:
    h = hashlib.sha256()
    for path in sorted(p for p in SOURCE.rglob("*") if p.is_file()):
        h.update(str(path.relative_to(SOURCE)).encode())
        h.update(path.read_bytes())
    h.update(Path(__file__).read_bytes())
    h.update(sys.version.encode())
    return h.hexdigest()[:16]


def hash_file(prefix: Path) -> Path:
    return prefix / "share" / PACKAGE / "build_hash"


# ------------------------------------------------------------------------- the wheels' CMake
def patch_cmake_exports(prefix: Path) -> list[Path]:
    """Rewrite the wheel builder's include folders in ``<prefix>/share/*/cmake/*.cmake`` to
    this interpreter's; returns the files changed (none the second time)."""
    import numpy

    include = sysconfig.get_paths()["include"]
    numpy_include = numpy.get_include()
    if not (Path(include) / "Python.h").is_file():
        raise BuildError(
            f"no Python.h in {include}: this Python has no development headers "
            "(install them, e.g. the python3-dev package)"
        )
    changed = []
    for path in sorted((prefix / "share").glob("*/cmake/*.cmake")):
        text = path.read_text(errors="surrogateescape")
        if "/opt/python/" not in text:
            continue
        new = _BUILDER_NUMPY.sub(numpy_include, _BUILDER_INCLUDE.sub(include, text))
        if new != text:
            path.write_text(new, errors="surrogateescape")
            changed.append(path)
    return changed


def build_env(prefix: Path, environ: dict[str, str] | None = None) -> dict[str, str]:
    """The environment a sourced ROS install would give CMake: the venv as the prefix."""
    env = dict(os.environ if environ is None else environ)
    for var in ("AMENT_PREFIX_PATH", "CMAKE_PREFIX_PATH"):
        parts = [
            str(prefix),
            *[p for p in env.get(var, "").split(os.pathsep) if p and p != str(prefix)],
        ]
        env[var] = os.pathsep.join(parts)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    return env


def cmake_args(python: str = sys.executable) -> list[str]:
    return [
        f"-DPython3_EXECUTABLE={python}",
        f"-DPYTHON_EXECUTABLE={python}",
        "-DBUILD_TESTING=OFF",
        "-DCMAKE_BUILD_TYPE=Release",
    ]


# ------------------------------------------------------------------------- build
def _run(cmd: list[str], env: dict[str, str], log) -> None:
    log.write(f"$ {' '.join(cmd)}\n")
    log.flush()
    out = subprocess.run(cmd, env=env, stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
    if out.returncode != 0:
        raise BuildError(f"{Path(cmd[0]).name} {cmd[1]} failed (exit {out.returncode})")


def imports(python: str = sys.executable) -> tuple[bool, str]:
    """Does a fresh interpreter import the package and find its type support, with no
    variable of ours set? (The wheels' bootstrapper sets the library path itself.)"""
    env = {
        k: v
        for k, v in os.environ.items()
        if k
        not in (
            "LD_LIBRARY_PATH",
            "_ROS_WHEELS_BOOTSTRAP_COMPLETE",
            "PYTHONPATH",
            "AMENT_PREFIX_PATH",
            "CMAKE_PREFIX_PATH",
        )
    }
    out = subprocess.run(
        [python, "-c", IMPORT_CHECK], env=env, capture_output=True, text=True, cwd="/"
    )
    return out.returncode == 0, (out.stdout + out.stderr).strip()


def up_to_date(prefix: Path) -> bool:
    f = hash_file(prefix)
    return f.is_file() and f.read_text().strip() == source_hash() and imports()[0]


def build(prefix: Path, jobs: int, verbose: bool = False) -> float:
    """Configure, build and install into ``prefix``; returns the seconds it took."""
    cmake = shutil.which("cmake")
    if cmake is None:
        raise BuildError(
            "cmake not found (the interface package needs cmake >= 3.8, a C and a C++ compiler)"
        )
    t0 = time.monotonic()
    patch_cmake_exports(prefix)
    env = build_env(prefix)
    if BUILD.exists():
        shutil.rmtree(BUILD)  # a clean configure: the cache may name another prefix
    BUILD.mkdir(parents=True)
    log_path = BUILD / "build.log"
    with open(log_path, "w") as log:
        try:
            _run(
                [
                    cmake,
                    "-S",
                    str(SOURCE),
                    "-B",
                    str(BUILD),
                    f"-DCMAKE_INSTALL_PREFIX={prefix}",
                    *cmake_args(),
                ],
                env,
                log,
            )
            _run([cmake, "--build", str(BUILD), "--parallel", str(jobs)], env, log)
            _run([cmake, "--install", str(BUILD)], env, log)
        except BuildError as e:
            log.flush()
            tail = log_path.read_text(errors="replace").splitlines()[-40:]
            raise BuildError(f"{e}; the end of {log_path}:\n" + "\n".join(tail)) from None
    if verbose:
        print(log_path.read_text(errors="replace"))
    ok, detail = imports()
    if not ok:
        raise BuildError(f"built and installed into {prefix}, but it does not import:\n{detail}")
    hash_file(prefix).write_text(source_hash() + "\n")
    return time.monotonic() - t0


def run_colcon(args: list[str], prefix: Path) -> int:
    """``colcon ARGS`` with the environment and CMake arguments of a pip-only ROS install
    (``make colcon``): the interface package builds as the ament_python ones do."""
    patch_cmake_exports(prefix)
    colcon = Path(sys.executable).parent / "colcon"
    cmd = [str(colcon) if colcon.exists() else "colcon", *args]
    if "build" in args:
        cmd += ["--cmake-args", *cmake_args()]
    return subprocess.run(cmd, env=build_env(prefix), cwd=ROOT).returncode


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--force", action="store_true", help="rebuild even if up to date")
    p.add_argument(
        "--check",
        action="store_true",
        help="only say whether the installed package is up to date (exit 0) or not (1)",
    )
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--verbose", action="store_true", help="print the build log")
    p.add_argument(
        "--colcon",
        nargs=argparse.REMAINDER,
        metavar="ARGS",
        help="run colcon ARGS with the pip-only ROS environment instead",
    )
    args = p.parse_args(argv)
    prefix = Path(sys.prefix)
    if sys.prefix == sys.base_prefix:
        print(
            f"error: run this with the venv's Python (.venv/bin/python), not {sys.executable}",
            file=sys.stderr,
        )
        return 2
    try:
        if args.colcon is not None:
            return run_colcon(args.colcon, prefix)
        if args.check:
            return 0 if up_to_date(prefix) else 1
        if not args.force and up_to_date(prefix):
            return 0
        seconds = build(prefix, max(1, args.jobs), args.verbose)
    except BuildError as e:
        print(f"error: {PACKAGE}: {e}", file=sys.stderr)
        return 1
    print(f"{PACKAGE} built and installed into {prefix} in {seconds:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
