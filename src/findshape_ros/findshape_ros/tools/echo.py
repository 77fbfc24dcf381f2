"""Print a suite's traffic, decoded (``ros2 topic echo`` for FindShape's layouts).

    python -m findshape_ros.tools.echo status                  # one line per status
    python -m findshape_ros.tools.echo actions --num-agents 3  # agent, action, stamp
    python -m findshape_ros.tools.echo observations --count 5  # stamp and a summary
    python -m findshape_ros.tools.echo gating                  # shape, labels, instruction id

Ctrl-C stops it (exit 0); ``--count N`` stops after N messages.
"""

from __future__ import annotations

import argparse

import numpy as np

from findshape_sim.constants import CH_TYPE, OBJECT_NAMES

from .. import ros_common as rc
from ..runner import init_node_process, node_args, run_node
from ..topics import (
    ACTION,
    DEFAULT_NAMESPACE,
    GATING,
    INSTRUCTION,
    OBSERVATION,
    STATUS,
    STATUS_QUEUE,
    subscription,
)

WHAT = ("status", "actions", "observations", "gating", "instruction")


class EchoNode:
    """The subscriptions, on a plain node (see ``main``); ``done`` after ``count`` lines."""

    def __init__(self, node, what: str, num_agents: int, count: int, raw: bool) -> None:
        self.node, self.count, self.raw, self.seen, self.done = node, count, raw, 0, False
        if what == "status":
            subscription(node, STATUS, self.status, depth=STATUS_QUEUE)
        elif what == "instruction":
            subscription(node, INSTRUCTION, lambda m: self.show(f"instruction {m.data!r}"))
        elif what == "gating":
            subscription(node, GATING, self.gating)
        for i in range(num_agents):
            if what == "actions":
                subscription(node, ACTION, lambda m, i=i: self.show(f"agent_{i} {m.data}"), i)
            elif what == "observations":
                subscription(node, OBSERVATION, lambda m, i=i: self.obs(i, m), i)

    def show(self, line: str) -> None:
        if self.done:
            return
        print(line, flush=True)
        self.seen += 1
        self.done = bool(self.count) and self.seen >= self.count

    def status(self, msg) -> None:
        if self.raw:
            self.show(msg.data)
            return
        try:
            s = rc.parse_status(msg.data)
        except rc.StatusError as e:
            self.show(f"malformed status: {e}")
            return
        err = f"  error: {s['error']}" if s.get("error") else ""
        self.show(
            f"[{s['state']}] ep {s['episode']} step {s['step']}/{s['max_steps']} "
            f"collected {s['collected']} left {s['targets_left']} "
            f"{s['message']!r}{err}"
        )

    def obs(self, agent: int, msg) -> None:
        try:
            arr, stamp = rc.msg_to_obs(msg)
        except rc.LayoutError as e:
            self.show(f"agent_{agent} bad observation: {e}")
            return
        kinds = np.bincount(arr[..., CH_TYPE].ravel(), minlength=len(OBJECT_NAMES))
        seen = ", ".join(f"{OBJECT_NAMES[k]} {n}" for k, n in enumerate(kinds) if n and k > 1)
        self.show(f"agent_{agent} @{stamp} {arr.shape}: {seen or 'nothing'}")

    def gating(self, msg) -> None:
        arr, labels, stamp = rc.msg_to_gating(msg)
        self.show(
            f"gating {dict(zip(labels, arr.shape, strict=True))} instruction_id={stamp} "
            f"mean {float(arr.mean()) if arr.size else 0:.3f}"
        )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m findshape_ros.tools.echo",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("what", choices=WHAT)
    parser.add_argument("--namespace", default=DEFAULT_NAMESPACE)
    parser.add_argument("--num-agents", type=int, default=3)
    parser.add_argument("--count", type=int, default=0, help="stop after N messages")
    parser.add_argument("--raw", action="store_true", help="status: print the JSON as is")
    args = parser.parse_args(node_args() if argv is None else argv)

    echo: EchoNode | None = None

    def make():
        nonlocal echo
        from rclpy.node import Node

        node = Node("echo", namespace=args.namespace)
        echo = EchoNode(node, args.what, args.num_agents, args.count, args.raw)
        return node

    return run_node(make, until=lambda: echo is not None and echo.done)


if __name__ == "__main__":
    init_node_process(main)
