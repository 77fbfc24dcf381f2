"""Turn the ``render`` frames of a recorded bag into a GIF.

    python -m findshape_ros.tools.bag_to_gif out/demo/bag out/demo/replay.gif --fps 8

Reads the bag with ``rosbags`` (no ROS needed). ``--topic`` picks the image topic (default:
the only ``sensor_msgs/msg/Image`` topic in the bag); ``--every N`` keeps one frame in N.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np


def bag_frames(
    bag: str | Path, topic: str | None = None, every: int = 1, limit: int = 2000
) -> list[np.ndarray]:
    from rosbags.rosbag2 import Reader

    from ..bag import read_bag
    from ..ros_common import image_to_rgb

    if topic is None:
        with Reader(bag) as reader:
            images = sorted(
                {c.topic for c in reader.connections if c.msgtype == "sensor_msgs/msg/Image"}
            )
        if not images:
            raise ValueError(f"{bag} holds no sensor_msgs/msg/Image topic")
        topic = images[0]
    frames = []
    for k, (_, _, msg) in enumerate(read_bag(bag, [topic])):
        if k % every == 0:
            frames.append(image_to_rgb(msg))
            if len(frames) >= limit:
                break
    return frames


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m findshape_ros.tools.bag_to_gif",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("bag")
    parser.add_argument("gif")
    parser.add_argument("--topic", default=None)
    parser.add_argument("--fps", type=float, default=8.0)
    parser.add_argument("--every", type=int, default=1)
    args = parser.parse_args(argv)
    from findshape_sim.render import write_gif

    try:
        frames = bag_frames(args.bag, args.topic, max(1, args.every))
        if not frames:
            raise ValueError(f"no frames on {args.topic or 'the image topic'} in {args.bag}")
    except (ValueError, FileNotFoundError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except Exception as e:  # rosbags' reader errors: say which bag
        print(f"error: cannot read {args.bag}: {e}", file=sys.stderr)
        return 1
    path = write_gif(frames, args.gif, args.fps)
    print(f"wrote {path} ({len(frames)} frames)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
