"""Rendering: console text, RGB frames (geometry, sprites, view shading), GIFs, speed."""

from __future__ import annotations

import time

import numpy as np
import pytest
from PIL import Image

from findshape_sim import BatchedWorld, ConfigError, Target, Task, WorldConfig
from findshape_sim.constants import BALL, BLUE, BOX, EMPTY, LEFT, RED, UP, WALL
from findshape_sim.env import FindShapeEnv
from findshape_sim.render import (
    AGENT_RGB,
    FLOOR_RGB,
    OBJECT_RGB,
    WALL_RGB,
    record_episode,
    render_ansi,
    render_rgb,
    render_text,
    strip_ansi,
    view_mask,
    write_gif,
)

RED_BOXES = Task((Target.from_names("red", "box"),), "collect the red boxes")
TILE = 16


def small_world() -> BatchedWorld:
    """A 9x9 world, set by hand: a wall across row 4; below it agent 0 at (6, 4) facing up,
    agent 1 at (7, 7) facing left and a red box at (5, 6); behind it a blue ball at (2, 4)."""
    config = WorldConfig(size=9, num_agents=2, num_balls=1, num_boxes=1)
    world = BatchedWorld(1, config, [RED_BOXES], seed=0, auto_reset=False)
    world.reset()
    world.grid[0, 1:-1, 1:-1] = EMPTY
    world.color[0] = 0
    world.occupant[0] = 0
    world.grid[0, 5, 6], world.color[0, 5, 6] = BOX, RED
    world.grid[0, 2, 4], world.color[0, 2, 4] = BALL, BLUE
    world.grid[0, 4, :] = WALL
    for a, (r, c, heading) in enumerate([(6, 4, UP), (7, 7, LEFT)]):
        world.pos[0, a], world.heading[0, a] = (r, c), heading
        world.occupant[0, r, c] = a + 1
    world.remaining[0] = 1
    world._observe_kernel(
        world.grid, world.color, world.occupant, world.pos, world.heading, np.array([0]), world.obs
    )
    return world


def tile_at(image: np.ndarray, r: int, c: int) -> np.ndarray:
    return image[r * TILE : (r + 1) * TILE, c * TILE : (c + 1) * TILE]


# --- text ------------------------------------------------------------------------------
def test_text_grid_shows_walls_objects_and_agents():
    lines = render_text(small_world()).splitlines()
    header, rows = lines[0], lines[1:]
    assert header.startswith("collect the red boxes") and "targets left 1" in header
    assert len(rows) == 9 and all(len(row) == 18 for row in rows)
    cell = lambda r, c: rows[r][2 * c : 2 * c + 2]  # noqa: E731
    assert cell(0, 0) == "##" and cell(4, 3) == "##" and cell(3, 3) == ". "
    assert cell(5, 6) == "R " and cell(2, 4) == "b "
    assert cell(6, 4) == "^0" and cell(7, 7) == "<1"


def test_plain_text_has_no_escape_codes_and_equals_stripped_ansi():
    world = small_world()
    plain, colored = render_text(world, legend=True), render_ansi(world, legend=True)
    assert "\x1b" not in plain and plain.isascii()
    assert "\x1b[" in colored and strip_ansi(colored) == plain
    assert "\x1b[1;30;41mR " in colored  # a red box: black letter on red


# --- images ----------------------------------------------------------------------------
def test_rgb_frame_shape_and_sprites():
    image = render_rgb(small_world(), tile=TILE, highlight="none")
    assert image.shape == (9 * TILE, 9 * TILE, 3) and image.dtype == np.uint8
    centre = TILE // 2
    assert tuple(tile_at(image, 0, 0)[centre, centre]) == WALL_RGB
    assert tuple(tile_at(image, 3, 6)[centre, centre]) == FLOOR_RGB
    box, ball = tile_at(image, 5, 6), tile_at(image, 2, 4)
    assert tuple(box[centre, centre]) == OBJECT_RGB[RED]
    assert tuple(ball[centre, centre]) == OBJECT_RGB[BLUE]
    assert tuple(box[5, 5]) == OBJECT_RGB[RED]
    assert tuple(box[3, 3]) != FLOOR_RGB  # a square reaches into the corners of its tile...
    assert tuple(ball[3, 3]) == FLOOR_RGB  # ...a circle does not
    for a, (r, c) in enumerate([(6, 4), (7, 7)]):
        assert tuple(tile_at(image, r, c)[centre, centre]) == AGENT_RGB[a]


def agent_colored(sprite: np.ndarray, a: int) -> np.ndarray:
    return np.all(sprite == AGENT_RGB[a], axis=-1)


def test_agent_triangles_point_their_heading():
    image = render_rgb(small_world(), tile=TILE)
    up = agent_colored(tile_at(image, 6, 4), 0)  # narrow at the top, wide at the bottom
    assert 0 < up[TILE // 4].sum() < up[3 * TILE // 4].sum()
    left = agent_colored(tile_at(image, 7, 7), 1)  # narrow at the left, wide at the right
    assert 0 < left[:, TILE // 4].sum() < left[:, 3 * TILE // 4].sum()


def test_view_windows_use_the_core_geometry():
    world = small_world()
    # Agent 0 at (6, 4) facing up: rows 0..6, columns 1..7. Agent 1 at (7, 7) facing left:
    # columns 7..1 ahead, rows 4..10 across (its right is up), clipped to the grid.
    expected = np.zeros((9, 9), dtype=bool)
    expected[0:7, 1:8] = True
    expected[4:9, 1:8] = True
    assert np.array_equal(view_mask(world, mode="window"), expected)
    hidden_by_the_wall = expected.copy()
    hidden_by_the_wall[0:4] = False
    assert np.array_equal(view_mask(world, mode="visible"), hidden_by_the_wall)
    assert not view_mask(world, mode="none").any()


def test_seen_cells_are_lightened_and_hidden_ones_not():
    world = small_world()
    centre = TILE // 2
    visible, window = render_rgb(world, tile=TILE), render_rgb(world, tile=TILE, highlight="window")
    seen, hidden, outside = (6, 2), (2, 2), (3, 0)
    assert tuple(tile_at(visible, *seen)[centre, centre]) > FLOOR_RGB
    assert tuple(tile_at(visible, *hidden)[centre, centre]) == FLOOR_RGB
    assert tuple(tile_at(window, *hidden)[centre, centre]) > FLOOR_RGB
    assert tuple(tile_at(window, *outside)[centre, centre]) == WALL_RGB
    lit_wall = tile_at(visible, 4, 2)[centre, centre]
    assert tuple(lit_wall) > WALL_RGB


def test_render_is_fast():
    world = BatchedWorld(1, WorldConfig(), [RED_BOXES], seed=0)
    world.reset()
    render_rgb(world)  # builds the sprites once
    start = time.perf_counter()
    for _ in range(50):
        render_rgb(world)
    per_frame = (time.perf_counter() - start) / 50
    assert per_frame < 0.02, f"{per_frame * 1e3:.2f} ms per 20x20 frame at tile 16"


def test_bad_render_arguments():
    world = small_world()
    with pytest.raises(ConfigError, match="tile=2"):
        render_rgb(world, tile=2)
    with pytest.raises(ConfigError, match="highlight='all'"):
        render_rgb(world, highlight="all")


# --- episodes and GIFs -----------------------------------------------------------------
def test_record_episode_and_write_gif(tmp_path):
    env = FindShapeEnv(
        size=6, num_agents=2, num_balls=2, num_boxes=2, max_steps=12, instructions=[RED_BOXES]
    )
    frames = record_episode(env, seed=0, tile=8)
    # annotated (render_frame): the 48 px grid under a header with the instruction
    height = frames[0].shape[0]
    assert 2 <= len(frames) <= 13 and frames[0].shape[1:] == (48, 3) and height > 48
    assert not np.array_equal(frames[0], frames[-1]) or len(frames) == 2
    plain = record_episode(env, seed=0, tile=8, annotate=False)
    assert plain[0].shape == (48, 48, 3) and len(plain) == len(frames)
    path = write_gif(frames, tmp_path / "sub" / "episode.gif", fps=10)
    with Image.open(path) as gif:  # Pillow merges repeated frames, adding up their time
        assert 2 <= gif.n_frames <= len(frames) and gif.size == (48, height)
        durations = []
        for i in range(gif.n_frames):
            gif.seek(i)
            durations.append(gif.info["duration"])
    assert sum(durations) == 100 * len(frames)
    with pytest.raises(ValueError, match="at least one frame"):
        write_gif([], tmp_path / "empty.gif")


def test_recorded_frames_are_large_enough_to_read():
    """The GIFs were 240 px wide: record_episode's frames are at least 480 px by default."""
    env = FindShapeEnv(max_steps=3, instructions=[RED_BOXES])
    frames = record_episode(env, seed=0)
    assert frames[0].shape[1] == 480 and frames[0].shape[0] > 480
