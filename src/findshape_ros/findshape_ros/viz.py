"""The world as a scene for ROS viewers (RViz, Foxglove): an occupancy grid and markers, in
one frame, ``map``.

Frame ``map`` (docs/ros.md, "Frame and time"): metres, z up, the origin at the grid's
bottom-left corner (the outer corner of the bottom-left border wall); one cell is ``CELL``
= 1 m. Cell (row, col) of the world, row 0 at the top as in every picture, covers
x in [col, col + 1] and y in [size - 1 - row, size - row]; its centre is
``cell_center(row, col, size)`` = (col + 0.5, size - 0.5 - row). Headings: up (row - 1) is
+y, right is +x, down is -y, left is -x.

- ``occupancy_grid``: nav_msgs/OccupancyGrid, walls 100 and every other cell 0 (objects
  and agents move or vanish; the walls are fixed for an episode), resolution 1 m, origin
  (0, 0): grid cell (x=i, y=j) of the message is world cell (row size-1-j, col i).
- ``scene_markers``: visualization_msgs/MarkerArray, led by a DELETEALL so that every
  message is the whole scene (a viewer that joins late or misses one still shows exactly
  the world, and picked objects vanish): objects (namespace ``objects``: spheres for balls,
  cubes for boxes, in their colors), wanted objects (``wanted``: a flat white ring under
  each object the task asks for), agents (``agents``: an arrow along the heading, in the
  agent's color from ``render.AGENT_RGB``), each agent's view window (``views``: a
  LINE_STRIP around its V x V cells, clipped to the grid) and a caption (``caption``: the
  reading and the step, above the grid).
"""

from __future__ import annotations

import math

import numpy as np

from findshape_sim.constants import BALL, BOX, DOWN, LEFT, RIGHT, UP, WALL

from .topics import FRAME_ID

CELL = 1.0  # metres per cell
_YAW = {UP: math.pi / 2, RIGHT: 0.0, DOWN: -math.pi / 2, LEFT: math.pi}
OBJECT_Z = 0.3
MARKER_NAMESPACES = ("objects", "wanted", "agents", "views", "caption")
__all__ = [
    "CELL",
    "FRAME_ID",
    "MARKER_NAMESPACES",
    "cell_center",
    "occupancy_grid",
    "scene_markers",
    "sim_time",
]


def cell_center(row: int, col: int, size: int) -> tuple[float, float]:
    """The centre of world cell (row, col) in frame ``map``, metres."""
    return (col + 0.5) * CELL, (size - 0.5 - row) * CELL


def sim_time(steps: int, step_ns: int):
    """builtin_interfaces/Time of ``steps`` sim steps of ``step_ns`` nanoseconds each."""
    from builtin_interfaces.msg import Time

    ns = int(steps) * int(step_ns)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def occupancy_grid(world, n: int = 0, stamp=None):
    """World ``n``'s walls as a nav_msgs/OccupancyGrid in frame ``map`` (module doc)."""
    from nav_msgs.msg import OccupancyGrid

    size = world.config.size
    msg = OccupancyGrid()
    msg.header.frame_id = FRAME_ID
    if stamp is not None:
        msg.header.stamp = stamp
        msg.info.map_load_time = stamp
    msg.info.resolution = float(CELL)
    msg.info.width = msg.info.height = size
    msg.info.origin.orientation.w = 1.0
    cells = np.where(world.grid[n] == WALL, 100, 0).astype(np.int8)
    msg.data = cells[::-1].tobytes()  # message row j is world row size-1-j
    return msg


def _rgba(rgb, alpha: float = 1.0):
    from std_msgs.msg import ColorRGBA

    return ColorRGBA(r=rgb[0] / 255.0, g=rgb[1] / 255.0, b=rgb[2] / 255.0, a=float(alpha))


def _yaw_quaternion(pose, yaw: float) -> None:
    pose.orientation.z = math.sin(yaw / 2)
    pose.orientation.w = math.cos(yaw / 2)


def scene_markers(world, n: int = 0, kinds=None, stamp=None, caption: str = ""):
    """World ``n`` as a visualization_msgs/MarkerArray in frame ``map`` (module doc).
    ``kinds``: [[colour, shape], ...] the task wants (the status's ``kinds``; None: the
    world's own task)."""
    from geometry_msgs.msg import Point
    from visualization_msgs.msg import Marker, MarkerArray

    from findshape_sim.render import AGENT_RGB, OBJECT_RGB, wanted_mask, window_boxes

    size = world.config.size
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = FRAME_ID
    markers = [clear]

    def marker(ns: str, ident: int, kind: int) -> Marker:
        m = Marker(ns=ns, id=ident, type=kind, action=Marker.ADD)
        m.header.frame_id = FRAME_ID
        if stamp is not None:
            m.header.stamp = stamp
        m.pose.orientation.w = 1.0
        return m

    grid, color = world.grid[n], world.color[n]
    wanted = wanted_mask(world, n, kinds)
    rows, cols = np.nonzero((grid == BALL) | (grid == BOX))
    for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
        shape, hue = int(grid[r, c]), int(color[r, c])
        x, y = cell_center(r, c, size)
        ident = r * size + c
        m = marker("objects", ident, Marker.SPHERE if shape == BALL else Marker.CUBE)
        m.pose.position.x, m.pose.position.y, m.pose.position.z = x, y, OBJECT_Z
        side = 0.6 if shape == BALL else 0.55
        m.scale.x = m.scale.y = m.scale.z = side * CELL
        m.color = _rgba(OBJECT_RGB.get(hue, (200, 200, 200)))
        markers.append(m)
        if wanted[r, c]:
            ring = marker("wanted", ident, Marker.CYLINDER)
            ring.pose.position.x, ring.pose.position.y, ring.pose.position.z = x, y, 0.02
            ring.scale.x = ring.scale.y = 0.95 * CELL
            ring.scale.z = 0.04
            ring.color = _rgba((255, 255, 255), 0.55)
            markers.append(ring)
    boxes = window_boxes(world, n)
    for a in range(world.config.num_agents):
        rgb = AGENT_RGB[a % len(AGENT_RGB)]
        r, c = int(world.pos[n, a, 0]), int(world.pos[n, a, 1])
        x, y = cell_center(r, c, size)
        arrow = marker("agents", a, Marker.ARROW)
        # an arrow's pose is its tail: start half a cell behind the centre
        yaw = _YAW[int(world.heading[n, a])]
        arrow.pose.position.x = x - 0.4 * CELL * math.cos(yaw)
        arrow.pose.position.y = y - 0.4 * CELL * math.sin(yaw)
        arrow.pose.position.z = OBJECT_Z
        _yaw_quaternion(arrow.pose, yaw)
        arrow.scale.x, arrow.scale.y, arrow.scale.z = 0.8 * CELL, 0.3 * CELL, 0.3 * CELL
        arrow.color = _rgba(rgb)
        markers.append(arrow)
        r0, c0, r1, c1 = (int(v) for v in boxes[a])
        x0, x1 = max(0, c0) * CELL, min(size, c1 + 1) * CELL
        y0, y1 = (size - min(size, r1 + 1)) * CELL, (size - max(0, r0)) * CELL
        view = marker("views", a, Marker.LINE_STRIP)
        view.scale.x = 0.06 * CELL  # line width
        view.color = _rgba(rgb, 0.9)
        view.points = [
            Point(x=px, y=py, z=0.05)
            for px, py in ((x0, y0), (x1, y0), (x1, y1), (x0, y1), (x0, y0))
        ]
        markers.append(view)
    if caption:
        text = marker("caption", 0, Marker.TEXT_VIEW_FACING)
        text.pose.position.x, text.pose.position.y = size * CELL / 2, (size + 0.8) * CELL
        text.pose.position.z = 0.5
        text.scale.z = 0.8 * CELL  # text height
        text.color = _rgba((255, 255, 255))
        text.text = caption
        markers.append(text)
    out.markers = markers
    return out
