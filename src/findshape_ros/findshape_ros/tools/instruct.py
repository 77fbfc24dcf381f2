"""Send one instruction to a running suite and show how it was read and played.

    python -m findshape_ros.tools.instruct "collect the red boxes and the blue balls"
    python -m findshape_ros.tools.instruct --namespace /fleet --no-confirm "balls"

Same as ``ros2 topic pub --once /fleet/instruction std_msgs/msg/String "{data: '...'}"``
(reliable, volatile, depth 10), but waits for a subscriber first and then for the answer.
Exit code 0 when the fleet took the instruction (the status names it, or it was already the
current one), 1 when the reader refused it (the reason is printed: it is also in the sim's
``status.refusal``), 2 when nothing answered.
"""

from __future__ import annotations

import argparse
import sys

from .. import ros_common as rc
from ..runner import init_node_process, node_args
from ..topics import DEFAULT_NAMESPACE, INSTRUCTION


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m findshape_ros.tools.instruct",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("instruction")
    parser.add_argument("--namespace", default=DEFAULT_NAMESPACE)
    parser.add_argument(
        "--wait",
        type=float,
        default=10.0,
        help="seconds to wait for a subscriber, then for the status",
    )
    parser.add_argument(
        "--no-confirm", action="store_true", help="publish and exit without waiting for the status"
    )
    args = parser.parse_args(node_args() if argv is None else argv)

    import rclpy

    from .client import FleetClient

    rclpy.init()
    client = FleetClient(namespace=args.namespace, node_name="instruct")
    try:
        topic = client.resolve_topic_name(INSTRUCTION.name)
        if not client.wait_for_subscribers(1, args.wait):
            print(
                f"no subscriber on {topic} after {args.wait:g} s; is the suite running "
                f"under {args.namespace}?",
                file=sys.stderr,
            )
            return 2
        before = client.status_count
        errors_before = (client.status or {}).get("error_count", 0)
        client.send_instruction(args.instruction)
        print(f"published on {topic}: {rc.clip_text(args.instruction)}")
        if args.no_confirm:
            client.spin_for(0.3)  # let reliable delivery finish before the process ends
            return 0
        wanted = rc.instruction_id(args.instruction)

        def answered():
            s = client.status
            if s is None:
                return None
            refusal = s.get("refusal") or {}
            if refusal.get("id") == wanted:
                return "refused"
            if s.get("instruction_id") == wanted:
                return "ok"
            if client.status_count == before:
                return None
            if s.get("error_count", 0) > errors_before and rc.clip_text(args.instruction, 30)[
                :30
            ] in (s.get("error") or ""):
                return "error"
            return None

        outcome = client.wait_for(answered, args.wait)
        if outcome == "ok":
            print(f"sim: {client.status['message']} (episode {client.status['episode']})")
            return 0
        if outcome == "refused":
            print(f"refused: {client.status['refusal']['reason']}", file=sys.stderr)
            return 1
        if outcome == "error":
            print(f"sim refused it: {client.status['error']}", file=sys.stderr)
            return 1
        print(f"no status from the sim within {args.wait:g} s", file=sys.stderr)
        return 2
    finally:
        client.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    init_node_process(main)
