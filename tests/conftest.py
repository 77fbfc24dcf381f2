"""Test-wide settings: isolated DDS traffic, few threads (the machine has 2 cores)."""

import os
import random

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
# pytest-xdist (make test runs `-n 2`): the workers inherit the controller's domain; each
# gets one of its own (domains 1-100), so two workers' node suites never discover each other
_worker = os.environ.get("PYTEST_XDIST_WORKER", "")
if _worker.startswith("gw") and _worker[2:].isdigit():
    _base = int(os.environ["ROS_DOMAIN_ID"])
    os.environ["ROS_DOMAIN_ID"] = str(1 + (_base - 1 + int(_worker[2:])) % 100)
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
os.environ.setdefault("OMP_WAIT_POLICY", "passive")


@pytest.fixture(scope="module", autouse=True)
def _no_node_outlives_its_module():
    """A test that fails before stopping its node processes must not leave them running
    (they would load the machine for every later test): kill what a module left."""
    yield
    try:
        from rosfleet_util import NodeProcess
    except ImportError:
        return
    for proc in list(NodeProcess.started):
        if proc.alive():
            proc.proc.kill()
            proc.proc.wait(10)
    NodeProcess.started.clear()
