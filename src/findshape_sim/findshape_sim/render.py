"""Pictures of a world: console text (ANSI colored or plain), top-down RGB frames, GIFs.

    print(render_ansi(world))                 # one world of a BatchedWorld, colored
    frame = render_rgb(world, tile=16)        # (H*16, W*16, 3) uint8
    frame = render_frame(world)               # what a person watches (below)
    write_gif(record_episode(env, seed=0), "episode.gif")

Each agent's view window is shaded with the core's geometry (the agent at the bottom centre
of its window, facing up); by default only the cells it can see, so cells hidden behind a
wall stay dark.

``render_frame`` is the annotated picture the sim publishes on ``render`` and the GIFs
show: at least 480 px wide by default (``frame_tile``), a header with the instruction, the
reading and the step, the wanted objects outlined in white and each agent's view window
outlined in that agent's color.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from functools import cache, lru_cache
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from .config import ConfigError
from .constants import (
    BALL,
    BLUE,
    BOX,
    CH_VISIBLE,
    COLOR_CODES,
    COLOR_NAMES,
    EMPTY,
    GREEN,
    RED,
    SHAPE_CODES,
    WALL,
    YELLOW,
)
from .core import BatchedWorld

# --- palettes --------------------------------------------------------------------------
OBJECT_RGB = {
    RED: (230, 50, 50),
    BLUE: (50, 100, 240),
    GREEN: (40, 190, 70),
    YELLOW: (240, 210, 40),
}
AGENT_RGB = (  # kept apart from the object colors; cycles past six agents
    (245, 245, 245),
    (180, 90, 250),
    (255, 150, 40),
    (60, 225, 225),
    (255, 120, 200),
    (150, 150, 150),
)
WALL_RGB = (110, 110, 110)
FLOOR_RGB = (0, 0, 0)
GRID_LINE_RGB = (45, 45, 45)
HIGHLIGHT = 0.28  # how far a seen cell is blended towards white
WANTED_RGB = (255, 255, 255)  # the outline of an object the task wants
HEADER_RGB = (28, 28, 34)
HEADER_TEXT_RGB = (240, 240, 240)
HEADER_DIM_RGB = (165, 165, 175)
MIN_FRAME_PX = 480  # render_frame's default width: large enough to read

HIGHLIGHT_MODES = ("visible", "window", "none")
ARROWS = "^>v<"  # UP, RIGHT, DOWN, LEFT
_ANSI_COLOR = {RED: "31", BLUE: "34", GREEN: "32", YELLOW: "33"}
_ANSI_BOX_BG = {RED: "41", BLUE: "44", GREEN: "42", YELLOW: "43"}
_ANSI_RESET = "\x1b[0m"
_ANSI_SEEN_BG = "\x1b[48;5;236m"
_ANSI_ESCAPE = re.compile(r"\x1b\[[0-9;]*m")
LEGEND = "r b g y = red/blue/green/yellow ball   R B G Y = box   ^>v< + index = agent   ## = wall"


# --- geometry --------------------------------------------------------------------------
@cache
def _window_offsets(view: int) -> tuple[np.ndarray, np.ndarray]:
    """(4, V, V) row and column offsets from an agent to each cell of its window, per
    heading: view row 0 is farthest ahead, the agent sits at (V-1, V//2)."""
    deltas = np.array([(-1, 0), (0, 1), (1, 0), (0, -1)])
    ahead = (view - 1 - np.arange(view))[:, None]
    side = (np.arange(view) - view // 2)[None, :]
    d_row = np.empty((4, view, view), dtype=np.int64)
    d_col = np.empty((4, view, view), dtype=np.int64)
    for d in range(4):
        fwd, right = deltas[d], deltas[(d + 1) % 4]
        d_row[d] = ahead * fwd[0] + side * right[0]
        d_col[d] = ahead * fwd[1] + side * right[1]
    return d_row, d_col


def view_mask(world: BatchedWorld, n: int = 0, mode: str = "visible") -> np.ndarray:
    """(H, W) bool: the grid cells inside some agent's window ("window"), or only those it can
    see ("visible", read from the world's current observation)."""
    if mode not in HIGHLIGHT_MODES:
        raise ConfigError(f"highlight={mode!r}; accepted: {', '.join(HIGHLIGHT_MODES)}")
    size = world.config.size
    mask = np.zeros((size, size), dtype=np.bool_)
    if mode == "none":
        return mask
    d_row, d_col = _window_offsets(world.config.view_size)
    for a in range(world.config.num_agents):
        d = world.heading[n, a]
        rows = world.pos[n, a, 0] + d_row[d]
        cols = world.pos[n, a, 1] + d_col[d]
        keep = (rows >= 0) & (rows < size) & (cols >= 0) & (cols < size)
        if mode == "visible":
            keep &= world.obs[n, a, :, :, CH_VISIBLE] != 0
        mask[rows[keep], cols[keep]] = True
    return mask


# --- text ------------------------------------------------------------------------------
def _header(world: BatchedWorld, n: int) -> str:
    task = world.world_tasks[n]
    mission = (task.instruction or task.describe()) if task is not None else "(no task)"
    return (
        f"{mission} | step {int(world.steps[n])}/{world.config.max_steps} | "
        f"targets left {int(world.remaining[n])}"
    )


def _agent_label(a: int) -> str:
    return "0123456789abcdefghijklmnopqrstuvwxyz"[a] if a < 36 else "*"


def render_ansi(world: BatchedWorld, n: int = 0, color: bool = True, legend: bool = False) -> str:
    """World ``n`` as console text, two characters a cell: balls as the lowercase initial of
    their color, boxes uppercase, agents as an arrow for their heading plus their index.
    ``color=False`` gives the same text without escape codes (see ``render_text``)."""
    grid, colors, occupant = world.grid[n], world.color[n], world.occupant[n]
    seen = view_mask(world, n) if color else None
    lines = [_header(world, n)]
    for r in range(grid.shape[0]):
        cells = []
        for c in range(grid.shape[1]):
            who, kind, hue = int(occupant[r, c]), int(grid[r, c]), int(colors[r, c])
            if who:
                text = ARROWS[world.heading[n, who - 1]] + _agent_label(who - 1)
                code = "1;97"
            elif kind == WALL:
                text, code = "##", "90"
            elif kind in (BALL, BOX):
                letter = COLOR_NAMES[hue][0] if hue else "?"
                text = (letter if kind == BALL else letter.upper()) + " "
                code = f"1;{_ANSI_COLOR.get(hue, '37')}"
                if kind == BOX:
                    code = f"1;30;{_ANSI_BOX_BG.get(hue, '47')}"
            else:
                text, code = ". ", "90" if kind == EMPTY else "37"
            if color:
                bg = _ANSI_SEEN_BG if seen[r, c] and kind != WALL else ""
                text = f"{bg}\x1b[{code}m{text}{_ANSI_RESET}"
            cells.append(text)
        lines.append("".join(cells))
    if legend:
        lines.append(LEGEND)
    return "\n".join(lines)


def render_text(world: BatchedWorld, n: int = 0, legend: bool = False) -> str:
    """``render_ansi`` without escape codes: plain ASCII."""
    return render_ansi(world, n, color=False, legend=legend)


def strip_ansi(text: str) -> str:
    return _ANSI_ESCAPE.sub("", text)


# --- sprites ---------------------------------------------------------------------------
class _Sprites:
    """Tiles for one tile size: ``cells[highlighted, type * 5 + color]`` and
    ``agents[palette index, heading]`` (agents are always on a seen cell)."""

    def __init__(self, tile: int) -> None:
        self.tile = tile
        plain = np.zeros((6 * 5, tile, tile, 3), dtype=np.uint8)
        plain[:] = FLOOR_RGB
        plain[:, 0, :] = GRID_LINE_RGB
        plain[:, :, 0] = GRID_LINE_RGB
        plain[WALL * 5 :][:5] = WALL_RGB
        for hue, rgb in OBJECT_RGB.items():
            plain[BALL * 5 + hue] = _draw(tile, "ball", rgb, plain[EMPTY * 5])
            plain[BOX * 5 + hue] = _draw(tile, "box", rgb, plain[EMPTY * 5])
        lit = _highlight(plain)
        self.cells = np.stack([plain, lit])
        self.agents = np.empty((len(AGENT_RGB), 4, tile, tile, 3), dtype=np.uint8)
        for i, rgb in enumerate(AGENT_RGB):
            up = _draw(tile, "agent", rgb, lit[EMPTY * 5])
            for d in range(4):  # clockwise from up
                self.agents[i, d] = np.rot90(up, k=-d)


def _highlight(tiles: np.ndarray) -> np.ndarray:
    t = tiles.astype(np.float32)
    return (t + (255.0 - t) * HIGHLIGHT).round().astype(np.uint8)


def _draw(tile: int, shape: str, rgb: tuple[int, int, int], background: np.ndarray) -> np.ndarray:
    """One antialiased sprite: drawn at 4x on a transparent layer, shrunk, laid on the tile."""
    big = tile * 4
    layer = Image.new("RGBA", (big, big), (0, 0, 0, 0))
    pen = ImageDraw.Draw(layer)
    edge = tuple(int(v * 0.55) for v in rgb)
    if shape == "ball":
        m = big * 0.18
        pen.ellipse((m, m, big - m, big - m), fill=rgb, outline=edge, width=max(1, big // 16))
    elif shape == "box":
        m = big * 0.2
        pen.rectangle((m, m, big - m, big - m), fill=rgb, outline=edge, width=max(1, big // 12))
    else:  # an agent facing up
        pen.polygon(
            [(big * 0.5, big * 0.12), (big * 0.86, big * 0.86), (big * 0.14, big * 0.86)],
            fill=rgb,
            outline=(20, 20, 20),
        )
    layer = layer.resize((tile, tile), Image.Resampling.BOX)  # area average: no ringing
    base = Image.fromarray(np.ascontiguousarray(background)).convert("RGBA")
    return np.asarray(Image.alpha_composite(base, layer).convert("RGB"))


@lru_cache(maxsize=8)
def _sprites(tile: int) -> _Sprites:
    return _Sprites(tile)


# --- images ----------------------------------------------------------------------------
def render_rgb(
    world: BatchedWorld, n: int = 0, tile: int = 16, highlight: str = "visible"
) -> np.ndarray:
    """World ``n`` top-down as an (H*tile, W*tile, 3) uint8 image: balls as circles, boxes as
    squares, agents as triangles pointing their heading, seen cells lightened
    (``highlight``: "visible", "window" or "none")."""
    if not isinstance(tile, (int, np.integer)) or tile < 4:
        raise ConfigError(f"tile={tile!r}: must be an integer >= 4 (pixels per cell)")
    sprites = _sprites(int(tile))
    size = world.config.size
    ids = world.grid[n].astype(np.intp) * 5 + world.color[n]
    lit = view_mask(world, n, highlight).view(np.uint8)
    tiles = sprites.cells[lit, ids]  # (H, W, t, t, 3)
    image = tiles.transpose(0, 2, 1, 3, 4).reshape(size * tile, size * tile, 3)
    for a in range(world.config.num_agents):
        r, c = int(world.pos[n, a, 0]), int(world.pos[n, a, 1])
        sprite = sprites.agents[a % len(AGENT_RGB), world.heading[n, a]]
        image[r * tile : (r + 1) * tile, c * tile : (c + 1) * tile] = sprite
    return image


def frame_tile(size: int, min_px: int = MIN_FRAME_PX) -> int:
    """The smallest tile (pixels per cell, 4..64) that makes a ``size``-cell grid at least
    ``min_px`` wide: 24 for the 20x20 world."""
    return int(min(64, max(4, -(-int(min_px) // max(1, int(size))))))


def wanted_mask(world: BatchedWorld, n: int = 0, kinds=None) -> np.ndarray:
    """(H, W) bool: the objects the task wants. ``kinds`` ([[colour, shape], ...], a status's
    or a reading's) names them; None: the world's own task."""
    grid, color = world.grid[n], world.color[n]
    table = np.zeros((len(COLOR_NAMES), 6), dtype=np.bool_)  # [color code, cell type]
    if kinds is None:
        task = world.world_tasks[n]
        if task is None:
            return np.zeros(grid.shape, dtype=np.bool_)
        for c in range(1, len(COLOR_NAMES)):
            for shape in (BALL, BOX):
                table[c, shape] = task.matches(c, shape)
    else:
        for colour, shape in kinds:
            table[COLOR_CODES[colour], SHAPE_CODES[shape]] = True
    return table[color, grid]  # walls and floor have no color: row 0 stays False


def window_boxes(world: BatchedWorld, n: int = 0) -> np.ndarray:
    """(A, 4) int: each agent's view window as (row_min, col_min, row_max, col_max), cells
    inclusive, before clipping to the grid."""
    d_row, d_col = _window_offsets(world.config.view_size)
    out = np.empty((world.config.num_agents, 4), dtype=np.int64)
    for a in range(world.config.num_agents):
        d = world.heading[n, a]
        r, c = int(world.pos[n, a, 0]), int(world.pos[n, a, 1])
        out[a] = (r + d_row[d].min(), c + d_col[d].min(), r + d_row[d].max(), c + d_col[d].max())
    return out


@cache
def _outline(tile: int) -> tuple[np.ndarray, np.ndarray]:
    """Pixel (rows, cols) within a tile of a square ring just inside it, for wanted objects."""
    width = max(2, tile // 10)
    ring = np.zeros((tile, tile), dtype=np.bool_)
    ring[1 : 1 + width, 1:] = ring[-width:, 1:] = True
    ring[1:, 1 : 1 + width] = ring[1:, -width:] = True
    return np.nonzero(ring)


@lru_cache(maxsize=8)
def _font(px: int):
    try:
        return ImageFont.load_default(size=px)  # Pillow's scalable font (needs FreeType)
    except (TypeError, ImportError, OSError):  # an old Pillow, or none: the bitmap one
        return ImageFont.load_default()


def _fit(text: str, font, width: float) -> str:
    """``text``, cut short with "..." where it is wider than ``width`` pixels."""
    if font.getlength(text) <= width:
        return text
    lo, hi = 0, len(text)  # the longest prefix that fits with the ellipsis: binary search
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if font.getlength(text[:mid] + "...") <= width:
            lo = mid
        else:
            hi = mid - 1
    return text[:lo] + "..."


def _font_px(width: int) -> int:
    return max(8, min(17, width // 32))


@lru_cache(maxsize=512)
def _text_strip(text: str, rgb: tuple[int, int, int], px: int, max_width: int) -> np.ndarray:
    """One piece of header text drawn on the header's background, at most ``max_width``
    wide (cut short with "..."). Cached: a frame's header is made of pieces that repeat
    (the instruction, "step 17/200", the legend), and drawing text costs ~60 us a glyph."""
    font = _font(px)
    text = _fit(text, font, max_width)
    height = px + max(2, px // 3)
    strip = Image.new(
        "RGB", (max(1, min(max_width, int(font.getlength(text)) + 1)), height), HEADER_RGB
    )
    ImageDraw.Draw(strip).text((0, 0), text, fill=rgb, font=font)
    return np.asarray(strip)


def _header_panel(lines: list[list[tuple[str, tuple[int, int, int]]]], width: int) -> np.ndarray:
    """Lines of text pieces, left to right, on a (h, width, 3) panel."""
    px = _font_px(width)
    pad, gap = max(2, px // 3), px
    height = px + max(2, px // 3)
    panel = np.empty((pad * 2 + height * len(lines), width, 3), dtype=np.uint8)
    panel[:] = HEADER_RGB
    for i, pieces in enumerate(lines):
        x, y = pad, pad + i * height
        for text, rgb in pieces:
            room = width - pad - x
            if room < px:
                break
            # cached by the line's full width (not what is left of it), cropped to fit
            strip = _text_strip(text, rgb, px, width - 2 * pad)[:, :room]
            panel[y : y + height, x : x + strip.shape[1]] = strip
            x += strip.shape[1] + gap
    return panel


def render_frame(
    world: BatchedWorld,
    n: int = 0,
    tile: int | None = None,
    kinds=None,
    instruction: str | None = None,
    reading: str | None = None,
    episode: int | None = None,
    highlight: str = "visible",
    header: bool = True,
) -> np.ndarray:
    """What a person watches: ``render_rgb`` with the wanted objects outlined in white
    (``kinds``, else the world's task), each agent's view window outlined in its color, and
    above it a header: the instruction, the reading (what the fleet understood, e.g.
    "collecting: red boxes, blue balls") and the episode, step and targets left.

    ``tile`` None: ``frame_tile`` (at least 480 px wide). (H, W, 3) uint8; the grid is the
    bottom ``size * tile`` rows. About 1 ms for the 20x20 world."""
    size = world.config.size
    tile = frame_tile(size) if tile is None else tile
    image = render_rgb(world, n, tile, highlight)
    rows, cols = np.nonzero(wanted_mask(world, n, kinds))
    if len(rows):
        ring_y, ring_x = _outline(tile)
        image[rows[:, None] * tile + ring_y, cols[:, None] * tile + ring_x] = WANTED_RGB
    width = max(2, tile // 8)
    edge = size * tile
    for a, (r0, c0, r1, c1) in enumerate(window_boxes(world, n)):
        rgb = AGENT_RGB[a % len(AGENT_RGB)]
        y0, x0 = max(0, r0 * tile), max(0, c0 * tile)
        y1, x1 = min(edge, (r1 + 1) * tile), min(edge, (c1 + 1) * tile)
        image[y0 : y0 + width, x0:x1] = rgb
        image[y1 - width : y1, x0:x1] = rgb
        image[y0:y1, x0 : x0 + width] = rgb
        image[y0:y1, x1 - width : x1] = rgb
    if not header:
        return image
    task = world.world_tasks[n]
    if instruction is None:
        instruction = task.instruction if task is not None else ""
    if reading is None:
        reading = ("collecting: " + task.describe()) if task is not None else ""
    counters = [] if episode is None else [(f"episode {episode}", HEADER_TEXT_RGB)]
    counters += [
        (f"step {int(world.steps[n])}/{world.config.max_steps}", HEADER_TEXT_RGB),
        (f"left {int(world.remaining[n])}", HEADER_TEXT_RGB),
        ("white: wanted, squares: views", HEADER_DIM_RGB),
    ]
    lines = [
        [(f"instruction: {instruction or '(none yet)'}", HEADER_TEXT_RGB)],
        [(f"reading: {reading or '(none)'}", HEADER_TEXT_RGB)],
        counters,
    ]
    return np.concatenate([_header_panel(lines, image.shape[1]), image], axis=0)


def write_gif(frames: Iterable[np.ndarray], path: str | Path, fps: float = 8.0) -> Path:
    """Write RGB frames (H, W, 3) uint8 as a looping GIF; returns the path."""
    images = [Image.fromarray(np.asarray(f, dtype=np.uint8)) for f in frames]
    if not images:
        raise ValueError("write_gif needs at least one frame")
    if fps <= 0:
        raise ValueError(f"fps={fps}: must be > 0")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    images[0].save(
        path,
        save_all=True,
        append_images=images[1:],
        duration=max(20, round(1000 / fps)),
        loop=0,
        optimize=False,
    )
    return path


def record_episode(
    env,
    policy: Callable[[dict], np.ndarray] | None = None,
    seed: int | None = None,
    options: dict | None = None,
    tile: int | None = None,
    highlight: str = "visible",
    annotate: bool = True,
) -> list[np.ndarray]:
    """Run one episode of a FindShapeEnv (or a wrapper of one) and return its frames, the
    reset state first. ``policy(obs) -> action``; random actions when None. Frames are
    ``render_frame``'s (header, wanted objects, views; ``tile`` None: at least 480 px wide),
    or with ``annotate=False`` plain ``render_rgb`` ones (``tile`` None: 16)."""
    base = env.unwrapped
    obs, _ = env.reset(seed=seed, options=options)
    if policy is None:
        env.action_space.seed(seed)

    def draw() -> np.ndarray:
        if annotate:
            return render_frame(base.world, 0, tile, highlight=highlight)
        return render_rgb(base.world, 0, 16 if tile is None else tile, highlight)

    frames = [draw()]
    done = False
    while not done:
        action = env.action_space.sample() if policy is None else policy(obs)
        obs, _, terminated, truncated, _ = env.step(action)
        frames.append(draw())
        done = terminated or truncated
    return frames
