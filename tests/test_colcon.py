"""``colcon build`` of src/ (into a temporary build/install base) succeeds, installs the three
libraries and puts each node and tool of ``findshape_ros`` where ``ros2 run findshape_ros
<name>`` looks for it. Runs in CI (``make test``): ~15 s.

The interface package (ament_cmake) is left out of this build: ``make setup`` builds it
with the same CMakeLists.txt (scripts/build_interfaces.py), and compiling it again here
would cost a minute or more of CI; ``make colcon`` builds all five. Here colcon only has to
find it, with its build type and dependencies."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
COLCON = Path(sys.executable).parent / "colcon"
INTERFACES = "findshape_interfaces"
ROS = "findshape_ros"
PACKAGES = ("findshape_sim", "findshape_language", "findshape_policy", ROS)
# every console script of findshape_ros (its setup.py): what `ros2 run findshape_ros` offers
EXECUTABLES = ("sim_node", "language_node", "policy_node", "collect_node", "instruct", "echo",
               "bag_to_gif", "bag")  # fmt: skip


@pytest.fixture(scope="module")
def install(tmp_path_factory) -> Path:
    if not COLCON.exists():
        pytest.skip(f"{COLCON} not installed (make setup installs colcon-common-extensions)")
    base = tmp_path_factory.mktemp("colcon")
    cmd = [
        str(COLCON),
        "--log-base",
        str(base / "log"),
        "build",
        "--base-paths",
        "src",
        "--build-base",
        str(base / "build"),
        "--install-base",
        str(base / "install"),
        "--event-handlers",
        "console_direct-",
        "--packages-ignore",
        INTERFACES,
    ]
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE="1")
    out = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    assert f"{len(PACKAGES)} packages finished" in out.stdout, out.stdout[-2000:]
    return base / "install"


def _site(install: Path, package: str) -> Path:
    return next((install / package / "lib").glob("python3*/site-packages"))


@pytest.mark.parametrize("name", EXECUTABLES)
def test_each_node_and_tool_is_where_ros2_run_looks(install, name):
    node = install / ROS / "lib" / ROS / name
    assert node.is_file() and os.access(node, os.X_OK), sorted(install.rglob("lib/*/*"))


@pytest.mark.parametrize("package", PACKAGES)
def test_each_package_is_installed(install, package):
    marker = install / package / "share" / "ament_index" / "resource_index" / "packages"
    assert (marker / package).is_file()
    assert (install / package / "share" / package / "package.xml").is_file()
    assert (_site(install, package) / package / "__init__.py").is_file()
    if package != ROS:  # the libraries install no executables: no rclpy in them
        assert not list((install / package / "lib").glob(f"{package}/*"))


def test_every_instruction_set_is_installed(install):
    """The data files a non-editable install carries: every instruction set (operator_f was
    left out of setup.py's package_data, so an installed evaluation could not find it)."""
    data = ROOT / "src" / "findshape_sim" / "findshape_sim" / "data"
    installed = _site(install, "findshape_sim") / "findshape_sim" / "data"
    shipped = sorted(p.relative_to(data) for p in data.rglob("*.json"))
    assert shipped
    assert [p for p in shipped if not (installed / p).is_file()] == []


def test_installed_sim_node_runs(install):
    """The installed entry point starts the node from the installed package (a bad
    parameter makes it stop at once with one line: no DDS traffic needed)."""
    sites = [str(_site(install, p)) for p in PACKAGES]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([*sites, os.environ.get("PYTHONPATH", "")]))
    node = install / ROS / "lib" / ROS / "sim_node"
    out = subprocess.run(
        [str(node), "--ros-args", "-p", "step_mode:=bogus"],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        cwd="/",
    )
    assert out.returncode == 2, out.stdout + out.stderr
    assert "step_mode='bogus'" in out.stderr and "Traceback" not in out.stderr
    # and the tools it ships with are installed too
    site = _site(install, ROS)
    assert (site / ROS / "tools" / "instruct.py").is_file()
    assert (site / ROS / "bag.py").is_file()
    assert (site / ROS / "data" / "fastdds_localhost.xml").is_file()


def test_colcon_finds_the_interface_package():
    """colcon (and catkin_pkg's strict package.xml check) takes the interface package as an
    ament_cmake package, ordered before findshape_ros, whose collect node needs it."""
    if not COLCON.exists():
        pytest.skip(f"{COLCON} not installed")

    def colcon_list(*args: str) -> list[str]:
        out = subprocess.run([str(COLCON), "--log-base", os.devnull, "list", "--base-paths",
                              "src", *args], cwd=ROOT, capture_output=True, text=True,
                             timeout=120)  # fmt: skip
        assert out.returncode == 0, out.stderr
        return out.stdout.splitlines()

    types = dict(line.split("\t")[::2] for line in colcon_list())
    assert types[INTERFACES] == "(ros.ament_cmake)", types
    order = colcon_list("--topological-order", "--names-only")
    assert order.index(INTERFACES) < order.index(ROS), order
    assert order[-1] == ROS, order  # on top: every library comes before it
