#!/usr/bin/env python3
"""Train the FindShape fleet policy.

python scripts/train.py --frames 2000000 --out runs/quick
torchrun --nproc_per_node 2 scripts/train.py --frames 2000000 --out runs/ddp
"""

from __future__ import annotations

import os
import sys

# Before torch loads OpenMP: idle worker threads sleep instead of spinning, which matters on
# a small machine shared with the world kernels or other jobs.
os.environ.setdefault("OMP_WAIT_POLICY", "passive")


def main(argv: list[str] | None = None) -> int:
    from findshape_policy.cli import parse_train_args

    cfg = parse_train_args(argv)
    from findshape_policy.checkpoint import CheckpointError
    from findshape_policy.train import train
    from findshape_sim.config import ConfigError
    from findshape_sim.instructions import InstructionFileError

    try:
        path = train(cfg)
    except (CheckpointError, ConfigError, InstructionFileError, FileNotFoundError) as exc:
        sys.stderr.write(f"train.py: error: {exc}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("train.py: interrupted; the last checkpoint is kept (--resume true)\n")
        return 130
    print(f"checkpoint: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
