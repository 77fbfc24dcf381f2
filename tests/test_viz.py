"""The scene for ROS viewers, in frame ``map``: the occupancy grid is the walls, the markers
are the world's objects (by shape and color), the wanted ones, the agents with their heading
and their view windows; the diagnostics helper; the annotated frame a person watches."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from test_render import small_world

from findshape_ros import viz
from findshape_ros.diagnostics import OK, WARN, diagnostic_status, status_to_dict
from findshape_sim import BatchedWorld, Target, Task, WorldConfig
from findshape_sim.constants import BALL, BLUE, BOX, DOWN, LEFT, RED, RIGHT, UP, WALL
from findshape_sim.render import (
    AGENT_RGB,
    OBJECT_RGB,
    WANTED_RGB,
    frame_tile,
    render_frame,
    wanted_mask,
    window_boxes,
)

pytest.importorskip("visualization_msgs.msg")
from visualization_msgs.msg import Marker

RED_BOXES_AND_BLUE_BALLS = Task(
    (Target.from_names("red", "box"), Target.from_names("blue", "ball")),
    "collect the red boxes and the blue balls",
)


def big_world(seed: int = 0, steps: int = 0) -> BatchedWorld:
    world = BatchedWorld(1, WorldConfig(), [RED_BOXES_AND_BLUE_BALLS], seed=seed, auto_reset=False)
    world.reset()
    rng = np.random.default_rng(seed)
    for _ in range(steps):
        world.step(rng.integers(1, 5, (1, 3)))
    return world


def by_ns(markers, ns: str) -> list:
    return [m for m in markers.markers if m.ns == ns]


# --- frame and occupancy grid ----------------------------------------------------------
def test_cell_centres_and_the_occupancy_grid_share_frame_map():
    world = small_world()  # 9x9, a wall across row 4
    size = world.config.size
    assert viz.cell_center(0, 0, size) == (0.5, 8.5)  # top-left cell: top of the map
    assert viz.cell_center(size - 1, 0, size) == (0.5, 0.5)  # bottom-left: at the origin
    grid = viz.occupancy_grid(world)
    assert grid.header.frame_id == "map" == viz.FRAME_ID
    assert (grid.info.width, grid.info.height, grid.info.resolution) == (9, 9, 1.0)
    assert grid.info.origin.position.x == grid.info.origin.position.y == 0.0
    data = np.array(grid.data, dtype=np.int8).reshape(9, 9)  # [y, x]
    for r in range(size):
        for c in range(size):
            x, y = viz.cell_center(r, c, size)
            assert data[int(y), int(x)] == (100 if world.grid[0, r, c] == WALL else 0)
    assert set(np.unique(data)) == {0, 100}


# --- markers ---------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1])
def test_markers_are_the_world(seed):
    world = big_world(seed, steps=25)
    size = world.config.size
    kinds = [["red", "box"], ["blue", "ball"]]
    stamp = viz.sim_time(25, 100_000_000)
    markers = viz.scene_markers(world, 0, kinds, stamp, caption="collecting: red boxes")
    assert markers.markers[0].action == Marker.DELETEALL  # every message is the whole scene
    assert all(m.header.frame_id == "map" for m in markers.markers)
    assert all(
        (m.header.stamp.sec, m.header.stamp.nanosec) == (2, 500_000_000)
        for m in markers.markers[1:]
    )
    grid, color = world.grid[0], world.color[0]
    objects = by_ns(markers, "objects")
    rows, _cols = np.nonzero((grid == BALL) | (grid == BOX))
    assert len(objects) == len(rows) > 0  # one marker per object on the grid
    for m in objects:
        x, y = m.pose.position.x, m.pose.position.y
        r, c = int(size - y), int(x)  # frame map -> (row, col)
        assert viz.cell_center(r, c, size) == (x, y)
        shape, hue = grid[r, c], color[r, c]
        assert m.type == (Marker.SPHERE if shape == BALL else Marker.CUBE)
        rgb = tuple(round(v * 255) for v in (m.color.r, m.color.g, m.color.b))
        assert rgb == OBJECT_RGB[hue]
    wanted = by_ns(markers, "wanted")
    assert len(wanted) == int(wanted_mask(world, 0, kinds).sum()) == int(world.remaining[0])
    assert {(m.pose.position.x, m.pose.position.y) for m in wanted} <= {
        (m.pose.position.x, m.pose.position.y) for m in objects
    }
    arrows, views = by_ns(markers, "agents"), by_ns(markers, "views")
    assert [m.type for m in arrows] == [Marker.ARROW] * 3
    assert [m.type for m in views] == [Marker.LINE_STRIP] * 3
    yaw = {UP: math.pi / 2, RIGHT: 0.0, DOWN: -math.pi / 2, LEFT: math.pi}
    boxes = window_boxes(world)
    for a in range(3):
        r, c = world.pos[0, a]
        x, y = viz.cell_center(r, c, size)
        q = arrows[a].pose.orientation
        assert math.isclose(
            2 * math.atan2(q.z, q.w) % (2 * math.pi),
            yaw[world.heading[0, a]] % (2 * math.pi),
            abs_tol=1e-9,
        )
        # the arrow runs through the agent's cell centre, along its heading
        tip_x = arrows[a].pose.position.x + arrows[a].scale.x * math.cos(yaw[world.heading[0, a]])
        tip_y = arrows[a].pose.position.y + arrows[a].scale.x * math.sin(yaw[world.heading[0, a]])
        assert math.isclose((arrows[a].pose.position.x + tip_x) / 2, x, abs_tol=0.11)
        assert math.isclose((arrows[a].pose.position.y + tip_y) / 2, y, abs_tol=0.11)
        # the view square: the agent's window (clipped to the grid), closed
        pts = [(p.x, p.y) for p in views[a].points]
        assert len(pts) == 5 and pts[0] == pts[-1]
        r0, c0, r1, c1 = boxes[a]
        xs, ys = {p[0] for p in pts}, {p[1] for p in pts}
        assert xs == {max(0, c0), min(size, c1 + 1)}
        assert ys == {size - min(size, r1 + 1), size - max(0, r0)}
        assert min(xs) <= x <= max(xs) and min(ys) <= y <= max(ys)
    assert by_ns(markers, "caption")[0].text == "collecting: red boxes"


def test_markers_follow_the_worlds_task_without_kinds():
    world = small_world()  # the task: red boxes; one red box, one blue ball
    markers = viz.scene_markers(world)
    assert len(by_ns(markers, "objects")) == 2
    (ring,) = by_ns(markers, "wanted")
    assert (ring.pose.position.x, ring.pose.position.y) == viz.cell_center(5, 6, 9)


# --- diagnostics -----------------------------------------------------------------------
def test_diagnostic_status_from_key_figures():
    status = diagnostic_status(
        "/fleet/sim", WARN, "stalled", {"steps/s": 312.456, "episode": 4, "ok": True, "gate": None}
    )
    assert status.level == bytes([WARN]) and status.hardware_id == "findshape_fleet"
    assert status_to_dict(status) == {
        "name": "/fleet/sim",
        "level": WARN,
        "message": "stalled",
        "values": {"steps/s": "312", "episode": "4", "ok": "true", "gate": ""},
    }
    assert status_to_dict(diagnostic_status("x", OK, "", {"age": 0.12345}))["values"] == {
        "age": "0.123"
    }


# --- the annotated frame ---------------------------------------------------------------
def test_frame_is_large_with_header_wanted_outlines_and_views():
    world = big_world(0, steps=10)
    frame = render_frame(world, reading="collecting: red boxes, blue balls", episode=2)
    tile = frame_tile(20)
    assert tile == 24 and frame.shape[1] == 480 and frame.shape[0] > 480
    header = frame.shape[0] - 480
    grid = frame[header:]
    assert (frame[:header] != frame[0, 0]).any(axis=-1).sum() > 500  # text was drawn
    rows, cols = np.nonzero(wanted_mask(world))
    assert len(rows) == world.remaining[0] > 0
    mid, inner = tile // 2, tile - 2
    for r, c in zip(rows, cols, strict=True):  # a white ring just inside the tile
        cell = grid[r * tile : (r + 1) * tile, c * tile : (c + 1) * tile]
        sides = [cell[2, mid], cell[inner, mid], cell[mid, 2], cell[mid, inner]]
        # (a view square drawn over a cell on its edge covers up to two of the sides)
        assert sum(tuple(p) == WANTED_RGB for p in sides) >= 2, (r, c)
    for a, (r0, c0, r1, c1) in enumerate(window_boxes(world)):
        y0, x0 = max(0, r0) * tile, max(0, c0) * tile
        y1, x1 = min(20, r1 + 1) * tile - 1, min(20, c1 + 1) * tile - 1
        corners = [(y0, x0), (y0, x1), (y1, x0), (y1, x1)]
        colored = [tuple(grid[y, x]) == AGENT_RGB[a] for y, x in corners]
        assert sum(colored) >= 2, (a, colored)  # a later agent's square may cover some
    plain = render_frame(world, header=False)
    assert plain.shape == (480, 480, 3)


def test_frame_outlines_only_what_is_wanted():
    world = small_world()  # red box at (5, 6) wanted, blue ball at (2, 4) not
    tile = 16
    image = render_frame(world, tile=tile, header=False, highlight="none")
    box = image[5 * tile : 6 * tile, 6 * tile : 7 * tile]
    ball = image[2 * tile : 3 * tile, 4 * tile : 5 * tile]
    assert tuple(box[2, tile // 2]) == WANTED_RGB and tuple(ball[2, tile // 2]) != WANTED_RGB
    blue = render_frame(world, tile=tile, header=False, highlight="none", kinds=[["blue", "ball"]])
    ball = blue[2 * tile : 3 * tile, 4 * tile : 5 * tile]
    assert tuple(ball[2, tile // 2]) == WANTED_RGB
    assert world.color[0, 5, 6] == RED and world.color[0, 2, 4] == BLUE


def test_frame_is_fast():
    world = big_world(0)
    render_frame(world, episode=0)  # sprites and header text once
    start = time.perf_counter()
    for i in range(50):
        world.step(np.full((1, 3), 1 + i % 3))
        render_frame(world, episode=0, reading="collecting: red boxes, blue balls")
    per_frame = (time.perf_counter() - start) / 50
    assert per_frame < 0.025, f"{per_frame * 1e3:.2f} ms per annotated 480 px frame"
