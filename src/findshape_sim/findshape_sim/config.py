"""World and reward parameters, validated in one place."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np


class ConfigError(ValueError):
    """A world or reward parameter that is out of range; the message names it and the range."""


@dataclass(frozen=True)
class RewardConfig:
    """Per-agent rewards. The defaults are the paper's; training may pass others."""

    target_pickup: float = 1000.0  # picked up an object matching a target (color AND shape)
    partial_pickup: float = 100.0  # matches only the color or only the shape of some target
    other_pickup: float = 0.0  # matches nothing asked for
    move: float = 1.0  # a forward step that changed the agent's cell
    bump: float = -1.0  # forward into a wall, an object or another agent
    empty_pickup: float = -1.0  # pickup with nothing to pick up in front
    turn: float = 0.0
    still: float = 0.0

    def as_array(self) -> np.ndarray:
        """The values in the order the step kernel reads them (see ``_kernels.R_*``)."""
        return np.array(
            [
                self.target_pickup,
                self.partial_pickup,
                self.other_pickup,
                self.move,
                self.bump,
                self.empty_pickup,
                self.turn,
                self.still,
            ],
            dtype=np.float32,
        )

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class WorldConfig:
    """The paper's world by default: 20x20 with a wall border, 3 agents, 10 balls, 10 boxes."""

    size: int = 20  # side of the square grid, border walls included
    num_agents: int = 3
    num_balls: int = 10
    num_boxes: int = 10
    view_size: int = 7  # odd; the agent sits at the bottom centre of its window
    max_steps: int = 200
    rewards: RewardConfig = field(default_factory=RewardConfig)

    def __post_init__(self) -> None:
        def need(ok: bool, message: str) -> None:
            if not ok:
                raise ConfigError(message)

        for name in ("size", "num_agents", "num_balls", "num_boxes", "view_size", "max_steps"):
            value = getattr(self, name)
            need(
                isinstance(value, (int, np.integer)) and not isinstance(value, bool),
                f"{name}={value!r} is not an integer",
            )
        need(self.size >= 4, f"size={self.size} is too small: need at least 4 (walls plus room)")
        need(self.size <= 255, f"size={self.size} is too large: at most 255")
        need(self.num_agents >= 1, f"num_agents={self.num_agents}: need at least 1")
        need(self.num_agents <= 254, f"num_agents={self.num_agents}: at most 254")
        need(self.num_balls >= 0, f"num_balls={self.num_balls}: must be >= 0")
        need(self.num_boxes >= 0, f"num_boxes={self.num_boxes}: must be >= 0")
        need(self.num_balls + self.num_boxes >= 1, "num_balls + num_boxes must be >= 1")
        need(
            self.view_size >= 3 and self.view_size % 2 == 1,
            f"view_size={self.view_size}: must be odd and >= 3 (e.g. 5, 7, 9)",
        )
        need(self.view_size <= 31, f"view_size={self.view_size}: at most 31")
        need(self.max_steps >= 1, f"max_steps={self.max_steps}: must be >= 1")
        interior = (self.size - 2) ** 2
        wanted = self.num_agents + self.num_balls + self.num_boxes
        need(
            wanted <= interior,
            f"a {self.size}x{self.size} grid has {interior} free cells inside its walls, too few "
            f"for {self.num_agents} agents + {self.num_balls} balls + {self.num_boxes} boxes "
            f"= {wanted}",
        )
        need(isinstance(self.rewards, RewardConfig), "rewards must be a RewardConfig")

    @property
    def num_objects(self) -> int:
        return self.num_balls + self.num_boxes

    def to_dict(self) -> dict:
        return asdict(self)
