"""Numba kernels: one world step and the egocentric observations, for many worlds at once.

State layout (N worlds, A agents, H = W = size):
    grid (N, H, W) uint8    EMPTY / WALL / BALL / BOX (agents are not stored here)
    color (N, H, W) uint8   color code of a ball or box, else 0
    occupant (N, H, W) int16  1 + index of the agent standing there, else 0
    pos (N, A, 2) int16     (row, col) of each agent
    heading (N, A) uint8    UP / RIGHT / DOWN / LEFT
    targets (N, T, 2) int8  (color, shape) rows, ANY = 0, unused rows -1
"""

from __future__ import annotations

import os
import types

import numba
import numpy as np
from numba import njit, prange

from .constants import (
    AGENT,
    BALL,
    BOX,
    CH_AGENT_DIR,
    CH_AGENT_ID,
    CH_COLOR,
    CH_SELF,
    CH_TYPE,
    CH_VISIBLE,
    EMPTY,
    FORWARD,
    PICKUP,
    TURN_LEFT,
    TURN_RIGHT,
    WALL,
)

# numba's default OpenMP layer spins idle workers; on a small machine shared with torch, other
# processes or ROS executors that stalls everyone (a parallel step took 20 ms instead of 2 ms
# under load). The workqueue layer sleeps. An explicit NUMBA_THREADING_LAYER still wins.
if "NUMBA_THREADING_LAYER" not in os.environ:
    numba.config.THREADING_LAYER = "workqueue"

# Reward vector indices (config.RewardConfig.as_array).
R_TARGET, R_PARTIAL, R_OTHER, R_MOVE, R_BUMP, R_EMPTY_PICKUP, R_TURN, R_STILL = range(8)

# What a pickup took (written to ``picked`` per agent per step).
PICKED_NOTHING, PICKED_TARGET, PICKED_PARTIAL, PICKED_OTHER = 0, 1, 2, 3

_D_ROW = np.array([-1, 0, 1, 0], dtype=np.int64)
_D_COL = np.array([0, 1, 0, -1], dtype=np.int64)


@njit(cache=True, inline="always")
def view_to_world(r0, c0, d, i, j, view):
    """World cell (row, col) of view cell (i, j) for an agent at (r0, c0) heading d. View row
    0 is farthest ahead; the viewer sits at (view-1, view//2) facing up; view column j lies
    j - view//2 cells to its right."""
    ahead = view - 1 - i
    side = j - view // 2
    right = (d + 1) % 4
    return (
        r0 + ahead * _D_ROW[d] + side * _D_ROW[right],
        c0 + ahead * _D_COL[d] + side * _D_COL[right],
    )


@njit(cache=True, inline="always")
def classify(targets, n, color, shape):
    """PICKED_TARGET if (color, shape) matches a target, PICKED_PARTIAL if only its color or
    only its shape matches some target, else PICKED_OTHER."""
    partial = False
    for k in range(targets.shape[1]):
        tc = targets[n, k, 0]
        ts = targets[n, k, 1]
        if tc < 0:
            break
        color_ok = tc == 0 or tc == color
        shape_ok = ts == 0 or ts == shape
        if color_ok and shape_ok:
            return PICKED_TARGET
        if (tc != 0 and tc == color) or (ts != 0 and ts == shape):
            partial = True
    return PICKED_PARTIAL if partial else PICKED_OTHER


@njit(cache=True, inline="always")
def _act(n, a, act, grid, color, occupant, pos, heading, targets, remaining, rw, rewards, picked):
    d = heading[n, a]
    r = pos[n, a, 0]
    c = pos[n, a, 1]
    kind = PICKED_NOTHING
    reward = rw[R_STILL]
    if act == TURN_LEFT:
        heading[n, a] = (d + 3) % 4
        reward = rw[R_TURN]
    elif act == TURN_RIGHT:
        heading[n, a] = (d + 1) % 4
        reward = rw[R_TURN]
    elif act == FORWARD:
        fr = r + _D_ROW[d]
        fc = c + _D_COL[d]
        if grid[n, fr, fc] == EMPTY and occupant[n, fr, fc] == 0:
            occupant[n, r, c] = 0
            occupant[n, fr, fc] = a + 1
            pos[n, a, 0] = fr
            pos[n, a, 1] = fc
            reward = rw[R_MOVE]
        else:
            reward = rw[R_BUMP]
    elif act == PICKUP:
        fr = r + _D_ROW[d]
        fc = c + _D_COL[d]
        shape = grid[n, fr, fc]
        if shape == BALL or shape == BOX:  # noqa: SIM109 (numba-friendly)
            kind = classify(targets, n, color[n, fr, fc], shape)
            grid[n, fr, fc] = EMPTY
            color[n, fr, fc] = 0
            if kind == PICKED_TARGET:
                remaining[n] -= 1
                reward = rw[R_TARGET]
            elif kind == PICKED_PARTIAL:
                reward = rw[R_PARTIAL]
            else:
                reward = rw[R_OTHER]
        else:
            reward = rw[R_EMPTY_PICKUP]
    rewards[n, a] = reward
    picked[n, a] = kind


@njit(cache=True)
def first_bad_action(actions, num_actions):
    """Flat index of the first action outside 0..num_actions-1, or -1."""
    flat = actions.ravel()
    for i in range(flat.shape[0]):
        if flat[i] < 0 or flat[i] >= num_actions:
            return i
    return -1


@njit(cache=True, inline="always")
def _observe_world(n, grid, color, occupant, pos, heading, obs, seen, clear):
    """Fill obs[n] (A, V, V, C). View row 0 is farthest ahead; the agent sits at
    (V-1, V//2) facing up. Walls block sight: a cell is visible when reached from the agent
    through see-through cells, sweeping rows outwards from the agent, as Minigrid does."""
    n_agents = pos.shape[1]
    view = obs.shape[2]
    n_ch = obs.shape[4]
    half = view // 2
    height = grid.shape[1]
    width = grid.shape[2]
    for a in range(n_agents):
        d = heading[n, a]
        r0 = pos[n, a, 0]
        c0 = pos[n, a, 1]
        fwd_r = _D_ROW[d]
        fwd_c = _D_COL[d]
        right_r = _D_ROW[(d + 1) % 4]
        right_c = _D_COL[(d + 1) % 4]
        for i in range(view):
            ahead = view - 1 - i
            for j in range(view):
                rr = r0 + ahead * fwd_r + (j - half) * right_r
                cc = c0 + ahead * fwd_c + (j - half) * right_c
                clear[i, j] = 0 <= rr < height and 0 <= cc < width and grid[n, rr, cc] != WALL
                seen[i, j] = False
        seen[view - 1, half] = True
        for i in range(view - 1, -1, -1):
            for j in range(view - 1):
                if seen[i, j] and clear[i, j]:
                    seen[i, j + 1] = True
                    if i > 0:
                        seen[i - 1, j + 1] = True
                        seen[i - 1, j] = True
            for j in range(view - 1, 0, -1):
                if seen[i, j] and clear[i, j]:
                    seen[i, j - 1] = True
                    if i > 0:
                        seen[i - 1, j - 1] = True
                        seen[i - 1, j] = True
        for i in range(view):
            ahead = view - 1 - i
            for j in range(view):
                for ch in range(n_ch):
                    obs[n, a, i, j, ch] = 0
                if not seen[i, j]:
                    continue
                obs[n, a, i, j, CH_VISIBLE] = 1
                rr = r0 + ahead * fwd_r + (j - half) * right_r
                cc = c0 + ahead * fwd_c + (j - half) * right_c
                if not (0 <= rr < height and 0 <= cc < width):
                    obs[n, a, i, j, CH_TYPE] = WALL
                    continue
                who = occupant[n, rr, cc]
                if who > 0:
                    obs[n, a, i, j, CH_TYPE] = AGENT
                    obs[n, a, i, j, CH_AGENT_DIR] = 1 + (heading[n, who - 1] + 4 - d) % 4
                    obs[n, a, i, j, CH_AGENT_ID] = who
                    if who - 1 == a:
                        obs[n, a, i, j, CH_SELF] = 1
                else:
                    obs[n, a, i, j, CH_TYPE] = grid[n, rr, cc]
                    obs[n, a, i, j, CH_COLOR] = color[n, rr, cc]


def _advance(
    grid,
    color,
    occupant,
    pos,
    heading,
    targets,
    remaining,
    steps,
    max_steps,
    actions,
    rw,
    rewards,
    picked,
    episode_return,
    episode_pickups,
    episode_target_pickups,
    terminated,
    truncated,
    obs,
):
    """Apply one action per agent in every world, update episode counters and end flags,
    and observe. Agents act in index order within a step: agent 0 first, so it wins a
    contested cell or object and later agents see its result. Returns how many ended."""
    n_worlds, n_agents = actions.shape
    view = obs.shape[2]
    for n in prange(n_worlds):
        seen = np.empty((view, view), dtype=np.bool_)
        clear = np.empty((view, view), dtype=np.bool_)
        steps[n] += 1
        team = 0.0
        for a in range(n_agents):
            _act(
                n,
                a,
                actions[n, a],
                grid,
                color,
                occupant,
                pos,
                heading,
                targets,
                remaining,
                rw,
                rewards,
                picked,
            )
            team += rewards[n, a]
            if picked[n, a] != PICKED_NOTHING:
                episode_pickups[n] += 1
                if picked[n, a] == PICKED_TARGET:
                    episode_target_pickups[n] += 1
        episode_return[n] += team
        terminated[n] = remaining[n] <= 0
        truncated[n] = (not terminated[n]) and steps[n] >= max_steps
        _observe_world(n, grid, color, occupant, pos, heading, obs, seen, clear)
    ended = 0
    for n in range(n_worlds):
        if terminated[n] or truncated[n]:
            ended += 1
    return ended


def _observe(grid, color, occupant, pos, heading, worlds, obs):
    """Observe the worlds listed in ``worlds`` (indices)."""
    view = obs.shape[2]
    for k in prange(worlds.shape[0]):
        seen = np.empty((view, view), dtype=np.bool_)
        clear = np.empty((view, view), dtype=np.bool_)
        _observe_world(worlds[k], grid, color, occupant, pos, heading, obs, seen, clear)


def _reset(
    grid,
    color,
    occupant,
    pos,
    heading,
    targets,
    remaining,
    steps,
    worlds,
    task_rows,
    uniforms,
    num_balls,
    num_boxes,
):
    """Lay out each listed world anew from its row of uniforms in [0, 1): agents and
    objects on distinct interior cells, random colors and headings; then make every target
    match at least one object by recoloring objects no earlier target relies on (one pass
    over the targets, so it always ends). ``task_rows[k]`` holds world k's targets."""
    n_agents = pos.shape[1]
    size = grid.shape[1]
    n_obj = num_balls + num_boxes
    inner = size - 2
    n_cells = inner * inner
    n_targets = task_rows.shape[1]
    for k in prange(worlds.shape[0]):
        n = worlds[k]
        u = uniforms[k]
        cells = np.arange(n_cells)
        used = n_agents + n_obj
        for i in range(used):  # partial Fisher-Yates
            j = i + int(u[i] * (n_cells - i))
            t = cells[i]
            cells[i] = cells[j]
            cells[j] = t
        ui = used
        obj_color = np.empty(n_obj, dtype=np.uint8)
        obj_shape = np.empty(n_obj, dtype=np.uint8)
        for o in range(n_obj):
            obj_shape[o] = BALL if o < num_balls else BOX
            obj_color[o] = 1 + int(u[ui] * 4)
            ui += 1
        reserved = np.zeros(n_obj, dtype=np.bool_)
        for t in range(n_targets):
            tc = task_rows[k, t, 0]
            ts = task_rows[k, t, 1]
            if tc < 0:
                break
            match_free = -1
            match_any = -1
            n_cand = 0
            for o in range(n_obj):
                shape_ok = ts == 0 or obj_shape[o] == ts
                if shape_ok and (tc == 0 or obj_color[o] == tc):
                    if match_any < 0:
                        match_any = o
                    if match_free < 0 and not reserved[o]:
                        match_free = o
                if shape_ok and not reserved[o]:
                    n_cand += 1
            if match_any >= 0:
                reserved[match_free if match_free >= 0 else match_any] = True
            elif n_cand > 0:
                pick = int(u[ui] * n_cand)
                for o in range(n_obj):
                    if (ts == 0 or obj_shape[o] == ts) and not reserved[o]:
                        if pick == 0:
                            if tc != 0:
                                obj_color[o] = tc
                            reserved[o] = True
                            break
                        pick -= 1
            ui += 1
        for r in range(size):
            for c in range(size):
                wall = r == 0 or c == 0 or r == size - 1 or c == size - 1
                grid[n, r, c] = WALL if wall else EMPTY
                color[n, r, c] = 0
                occupant[n, r, c] = 0
        for a in range(n_agents):
            r = 1 + cells[a] // inner
            c = 1 + cells[a] % inner
            pos[n, a, 0] = r
            pos[n, a, 1] = c
            occupant[n, r, c] = a + 1
            heading[n, a] = int(u[ui] * 4)
            ui += 1
        left = 0
        for o in range(n_obj):
            cell = cells[n_agents + o]
            r = 1 + cell // inner
            c = 1 + cell % inner
            grid[n, r, c] = obj_shape[o]
            color[n, r, c] = obj_color[o]
            if classify(task_rows, k, obj_color[o], obj_shape[o]) == PICKED_TARGET:
                left += 1
        for t in range(n_targets):
            targets[n, t, 0] = task_rows[k, t, 0]
            targets[n, t, 1] = task_rows[k, t, 1]
        remaining[n] = left
        steps[n] = 0


def uniforms_per_reset(num_agents: int, num_objects: int, max_targets: int) -> int:
    """How many uniforms ``_reset`` reads per world."""
    return 2 * num_agents + 2 * num_objects + max_targets


def _compile(func, parallel: bool):
    """Compile ``func`` serially or with prange threads. Each variant gets its own name,
    since numba's on-disk cache is keyed by name and would hand one variant the other's code."""
    suffix = "parallel" if parallel else "serial"
    variant = types.FunctionType(func.__code__, func.__globals__, f"{func.__name__}_{suffix}")
    variant.__qualname__ = f"{func.__qualname__}_{suffix}"
    variant.__doc__ = func.__doc__
    return njit(cache=True, parallel=parallel)(variant)


advance_serial = _compile(_advance, parallel=False)
advance_parallel = _compile(_advance, parallel=True)
observe_serial = _compile(_observe, parallel=False)
observe_parallel = _compile(_observe, parallel=True)
reset_serial = _compile(_reset, parallel=False)
reset_parallel = _compile(_reset, parallel=True)
