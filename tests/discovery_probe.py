"""A ROS participant that reports which namespaces' topics it discovers (run as a process,
with the discovery settings under test in its environment).

    python tests/discovery_probe.py --seconds 30 --grace 3 --until /ns_b -- /ns_a /ns_b

Prints one JSON object: ``{namespace: seconds until its first topic showed, or null}``.
Stops ``--grace`` seconds after every ``--until`` namespace showed, or after ``--seconds``.
"""

from __future__ import annotations

import argparse
import json
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--seconds", type=float, default=30.0)
    p.add_argument("--grace", type=float, default=3.0)
    p.add_argument("--until", action="append", default=[])
    p.add_argument("namespaces", nargs="+")
    args = p.parse_args()
    rclpy.init()
    node = Node("discovery_probe")
    exe = SingleThreadedExecutor()
    exe.add_node(node)
    t0 = time.monotonic()
    seen: dict[str, float | None] = dict.fromkeys(args.namespaces)
    done_at = None
    try:
        while time.monotonic() - t0 < args.seconds:
            exe.spin_once(timeout_sec=0.05)
            topics = [name for name, _ in node.get_topic_names_and_types()]
            now = time.monotonic() - t0
            for ns in args.namespaces:
                if seen[ns] is None and any(t.startswith(ns + "/") for t in topics):
                    seen[ns] = round(now, 2)
            if done_at is None and all(seen[ns] is not None for ns in args.until):
                done_at = now
            if done_at is not None and now - done_at >= args.grace:
                break
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    print(json.dumps(seen), flush=True)


if __name__ == "__main__":
    main()
