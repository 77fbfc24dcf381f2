"""Names and codes shared by the world, its observations and every API around it.

Every code is a small integer so that a world fits in uint8 arrays. Zero always means
"nothing": no object seen, no color, no agent. That keeps red (1) distinct from "no color".
"""

from __future__ import annotations

# --- cell contents (observation channel 0) ---------------------------------------------
UNSEEN = 0  # outside the view or hidden behind a wall
EMPTY = 1
WALL = 2
BALL = 3
BOX = 4
AGENT = 5
OBJECT_NAMES = ("unseen", "empty", "wall", "ball", "box", "agent")

# --- colors (observation channel 1) ----------------------------------------------------
NO_COLOR = 0
RED = 1
BLUE = 2
GREEN = 3
YELLOW = 4
COLOR_NAMES = ("none", "red", "blue", "green", "yellow")
COLORS = ("red", "blue", "green", "yellow")
COLOR_CODES = {name: code for code, name in enumerate(COLOR_NAMES) if code}

# --- shapes a target can name ----------------------------------------------------------
SHAPES = ("ball", "box")
SHAPE_CODES = {"ball": BALL, "box": BOX}
ANY = 0  # a target's color or shape that matches everything ("na" in the instruction files)

# --- directions, clockwise from "up" (north); row grows downwards ----------------------
UP, RIGHT, DOWN, LEFT = 0, 1, 2, 3
DIRECTION_NAMES = ("up", "right", "down", "left")
DIRECTION_DELTAS = ((-1, 0), (0, 1), (1, 0), (0, -1))  # (d_row, d_col)

# --- actions ---------------------------------------------------------------------------
STILL = 0
TURN_LEFT = 1
TURN_RIGHT = 2
FORWARD = 3
PICKUP = 4
ACTION_NAMES = ("still", "left", "right", "forward", "pickup")
NUM_ACTIONS = len(ACTION_NAMES)
ACTION_CODES = {name: code for code, name in enumerate(ACTION_NAMES)}

# --- observation channels --------------------------------------------------------------
# Each cell of an agent's (view, view, 6) window holds:
CH_TYPE = 0  # UNSEEN/EMPTY/WALL/BALL/BOX/AGENT
CH_COLOR = 1  # NO_COLOR or a color code, for balls and boxes
CH_AGENT_DIR = 2  # for an agent cell: 1 + its heading relative to the viewer (1 = same way)
CH_SELF = 3  # 1 on the viewer's own cell (bottom centre)
CH_AGENT_ID = 4  # for an agent cell: 1 + that agent's index in the fleet
CH_VISIBLE = 5  # 1 where the cell is in line of sight, 0 where it is hidden or outside
NUM_CHANNELS = 6
CHANNEL_NAMES = ("type", "color", "agent_dir", "self", "agent_id", "visible")
