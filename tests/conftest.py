"""Test-wide settings: isolated DDS traffic, few threads (the machine has 2 cores)."""

import os
import random

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(1, 100)))
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
os.environ.setdefault("OMP_WAIT_POLICY", "passive")

import pytest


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
