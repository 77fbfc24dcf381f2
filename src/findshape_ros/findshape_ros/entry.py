"""Console scripts of the nodes (``ros2 run findshape_ros sim_node``): this module is light,
so SIGINT/SIGTERM are quiet (exit 0) from the first moment, before the node's module and its
heavy imports load (``runner.run_node_module``)."""

from __future__ import annotations

from findshape_ros.runner import run_node_module


def sim_node() -> None:
    run_node_module("sim_node")


def language_node() -> None:
    run_node_module("language_node")


def policy_node() -> None:
    run_node_module("policy_node")


def collect_node() -> None:
    run_node_module("collect_node")
