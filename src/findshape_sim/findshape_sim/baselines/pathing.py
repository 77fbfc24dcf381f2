"""Fleet planning shared by the explorer and the oracle, compiled with numba.

Both baselines reduce a world to four (H, W) masks and let ``plan_fleet`` choose every
agent's action:

    free       cells an agent may stand on (known empty for the explorer)
    unknown    cells not yet seen: passable in plans (optimism), and what frontiers border
    goal       cells holding an object to collect
    clearable  objects the fleet may pick up to open a way when no goal can be reached

Per world and step: a breadth-first search over poses (row, col, heading; a turn and a
forward step both cost one action) from each agent, other agents being obstacles; a greedy
assignment of agents to goal objects (cheapest agent-object pair first, one agent per
object); agents left over head for the nearest frontier pose (a known free cell facing an
unknown one) that no other agent has claimed nearby. Agents then act in index order, as the
world applies them, so an agent waits rather than step into a cell an earlier agent just
entered. A forward step that failed last time is followed, now and then, by a random turn;
idle agents that cannot reach any remaining goal walk at random, so nobody blocks a passage
for good.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..constants import FORWARD, PICKUP, STILL, TURN_LEFT, TURN_RIGHT

_D_ROW = np.array([-1, 0, 1, 0], dtype=np.int64)
_D_COL = np.array([0, 1, 0, -1], dtype=np.int64)
_BIG = 1 << 30

SPREAD_RADIUS = 3  # frontier cells this close (Chebyshev) to a claimed one are taken
UNSTICK_PROBABILITY = 0.5  # chance of a random turn after a failed forward step


@njit(cache=True)
def pose_bfs(passable, r0, c0, h0, dist, first, queue):
    """Breadth-first search over poses from (r0, c0, h0) through ``passable`` cells.

    Fills ``dist`` (H, W, 4) with the number of actions to reach each pose (-1: never)
    and ``first`` (H, W, 4) with the first action of one shortest way there."""
    height, width = passable.shape
    dist[:] = -1
    dist[r0, c0, h0] = 0
    first[r0, c0, h0] = STILL
    queue[0] = (r0 * width + c0) * 4 + h0
    head, tail = 0, 1
    while head < tail:
        s = queue[head]
        head += 1
        h = s % 4
        c = (s // 4) % width
        r = s // (4 * width)
        d = dist[r, c, h]
        for move in range(3):
            nr, nc, nh = r, c, h
            if move == 0:
                nr = r + _D_ROW[h]
                nc = c + _D_COL[h]
                if nr < 0 or nc < 0 or nr >= height or nc >= width or not passable[nr, nc]:
                    continue
                act = FORWARD
            elif move == 1:
                nh = (h + 3) % 4
                act = TURN_LEFT
            else:
                nh = (h + 1) % 4
                act = TURN_RIGHT
            if dist[nr, nc, nh] >= 0:
                continue
            dist[nr, nc, nh] = d + 1
            first[nr, nc, nh] = act if d == 0 else first[r, c, h]
            queue[tail] = (nr * width + nc) * 4 + nh
            tail += 1


@njit(cache=True)
def _reachable_goal(free, goal, pos):
    """Whether some goal object borders a cell the fleet can walk to, ignoring agents."""
    height, width = free.shape
    seen = np.zeros((height, width), dtype=np.bool_)
    queue = np.empty(height * width, dtype=np.int64)
    tail = 0
    for a in range(pos.shape[0]):
        r, c = pos[a, 0], pos[a, 1]
        if not seen[r, c]:
            seen[r, c] = True
            queue[tail] = r * width + c
            tail += 1
    head = 0
    while head < tail:
        s = queue[head]
        head += 1
        r, c = s // width, s % width
        for h in range(4):
            nr, nc = r + _D_ROW[h], c + _D_COL[h]
            if nr < 0 or nc < 0 or nr >= height or nc >= width:
                continue
            if goal[nr, nc]:
                return True
            if free[nr, nc] and not seen[nr, nc]:
                seen[nr, nc] = True
                queue[tail] = nr * width + nc
                tail += 1
    return False


@njit(cache=True)
def _goal_cost(dist, r, c):
    """Fewest actions to a pose facing cell (r, c), and that pose's heading (-1: none)."""
    height, width = dist.shape[0], dist.shape[1]
    best, best_h = _BIG, -1
    for h in range(4):
        sr, sc = r - _D_ROW[h], c - _D_COL[h]
        if 0 <= sr < height and 0 <= sc < width:
            d = dist[sr, sc, h]
            if 0 <= d < best:
                best, best_h = d, h
    return best, best_h


@njit(cache=True)
def _plan_world(free, unknown, goal, clearable, pos, heading, failed, u, actions):
    n_agents = pos.shape[0]
    height, width = free.shape
    fallback = False
    if clearable.any() and goal.any() and not _reachable_goal(free, goal, pos):
        fallback = True  # every goal is walled in: allow clearing other objects
    passable = free | unknown
    if fallback:
        passable = passable | clearable
    dist = np.empty((n_agents, height, width, 4), dtype=np.int32)
    first = np.empty((n_agents, height, width, 4), dtype=np.int8)
    queue = np.empty(height * width * 4, dtype=np.int64)
    for a in range(n_agents):
        for b in range(n_agents):
            if b != a:
                passable[pos[b, 0], pos[b, 1]] = False
        pose_bfs(passable, pos[a, 0], pos[a, 1], heading[a], dist[a], first[a], queue)
        for b in range(n_agents):
            if b != a:
                passable[pos[b, 0], pos[b, 1]] = True
    for b in range(n_agents):  # agents stand on free cells; restore them all
        passable[pos[b, 0], pos[b, 1]] = True

    # greedy assignment of agents to goal objects
    cells = np.argwhere(goal)
    n_goals = cells.shape[0]
    cost = np.full((n_agents, n_goals), _BIG, dtype=np.int64)
    face = np.full((n_agents, n_goals), -1, dtype=np.int64)
    for a in range(n_agents):
        for g in range(n_goals):
            cost[a, g], face[a, g] = _goal_cost(dist[a], cells[g, 0], cells[g, 1])
    goal_r = np.full(n_agents, -1, dtype=np.int64)  # chosen pose per agent
    goal_c = np.full(n_agents, -1, dtype=np.int64)
    goal_h = np.full(n_agents, -1, dtype=np.int64)
    to_pick = np.zeros(n_agents, dtype=np.bool_)
    agent_done = np.zeros(n_agents, dtype=np.bool_)
    goal_done = np.zeros(n_goals, dtype=np.bool_)
    for _ in range(min(n_agents, n_goals)):
        best, ba, bg = _BIG, -1, -1
        for a in range(n_agents):
            if agent_done[a]:
                continue
            for g in range(n_goals):
                if not goal_done[g] and cost[a, g] < best:
                    best, ba, bg = cost[a, g], a, g
        if ba < 0:
            break
        agent_done[ba] = True
        goal_done[bg] = True
        h = face[ba, bg]
        goal_r[ba] = cells[bg, 0] - _D_ROW[h]
        goal_c[ba] = cells[bg, 1] - _D_COL[h]
        goal_h[ba] = h
        to_pick[ba] = True
    stranded = n_goals > 0 and not goal_done.all()  # a goal no free agent can reach

    # the others explore: nearest frontier pose not claimed by an earlier agent
    claimed_r = np.full(n_agents, -100, dtype=np.int64)
    claimed_c = np.full(n_agents, -100, dtype=np.int64)
    n_claimed = 0
    for a in range(n_agents):
        if agent_done[a]:
            continue
        best, best_free = _BIG, _BIG
        br, bc, bh, fr, fc, fh = -1, -1, -1, -1, -1, -1
        for r in range(height):
            for c in range(width):
                if not free[r, c]:
                    continue
                for h in range(4):
                    d = dist[a, r, c, h]
                    if d < 0 or d >= best:
                        continue
                    ur, uc = r + _D_ROW[h], c + _D_COL[h]
                    if ur < 0 or uc < 0 or ur >= height or uc >= width or not unknown[ur, uc]:
                        continue
                    taken = False
                    for k in range(n_claimed):
                        if (
                            abs(claimed_r[k] - r) <= SPREAD_RADIUS
                            and abs(claimed_c[k] - c) <= SPREAD_RADIUS
                        ):
                            taken = True
                    if taken:
                        if d < best_free:
                            best_free, fr, fc, fh = d, r, c, h
                    else:
                        best, br, bc, bh = d, r, c, h
        if br < 0 and fr >= 0:
            br, bc, bh = fr, fc, fh
        if br >= 0:
            goal_r[a], goal_c[a], goal_h[a] = br, bc, bh
            claimed_r[n_claimed], claimed_c[n_claimed] = br, bc
            n_claimed += 1

    # act in index order, as the world applies the actions
    new_r = pos[:, 0].copy()
    new_c = pos[:, 1].copy()
    for a in range(n_agents):
        r, c, h = pos[a, 0], pos[a, 1], heading[a]
        fr, fc = r + _D_ROW[h], c + _D_COL[h]
        if failed[a] and u[a, 0] < UNSTICK_PROBABILITY:
            act = TURN_LEFT if u[a, 1] < 0.5 else TURN_RIGHT
        elif goal_h[a] < 0:
            act = STILL
            if stranded:  # idle and unable to help: wander, out of the others' way
                if u[a, 0] < 0.5 and free[fr, fc]:
                    act = FORWARD
                else:
                    act = TURN_LEFT if u[a, 1] < 0.5 else TURN_RIGHT
        elif to_pick[a] and r == goal_r[a] and c == goal_c[a] and h == goal_h[a]:
            act = PICKUP
        else:
            act = first[a, goal_r[a], goal_c[a], goal_h[a]]
        if act == FORWARD:
            if fallback and clearable[fr, fc]:
                act = PICKUP  # open the way
            else:
                for b in range(n_agents):
                    if b != a and new_r[b] == fr and new_c[b] == fc:
                        act = STILL  # someone is (now) there: wait
                if act == FORWARD and free[fr, fc]:
                    new_r[a], new_c[a] = fr, fc
        actions[a] = act


@njit(cache=True)
def plan_fleet(free, unknown, goal, clearable, pos, heading, failed, u, actions):
    """Choose every agent's action in every world.

    free, unknown, goal, clearable: (N, H, W) bool; pos (N, A, 2); heading (N, A);
    failed (N, A) bool: the agent's last forward step did not move it; u (N, A, 2)
    uniforms in [0, 1); actions (N, A) int64, written."""
    for n in range(free.shape[0]):
        _plan_world(
            free[n],
            unknown[n],
            goal[n],
            clearable[n],
            pos[n],
            heading[n],
            failed[n],
            u[n],
            actions[n],
        )
