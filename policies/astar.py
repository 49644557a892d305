"""A* replanning: the shortest path on the known static map, re-planned every step around what is sensed.

Each step the planner:
1. senses the dynamic obstacles within its sensing radius (Euclidean distance from the robot,
   default the scenario's LiDAR range R; `full_knowledge=True` senses all of them);
2. marks as blocked every sensed obstacle's cell and every cell it can reach during the coming
   step (k sub-moves at speed k, around walls, the goal excepted: obstacles never enter it);
3. runs A* (the scenario's moves: 4-connected, or 8-connected with `actions` 8 and 9, by the core's
   move rule, so no corner cutting; unit costs; Manhattan heuristic, Chebyshev with diagonals)
   from the robot to the goal on the static map with those cells blocked, and takes the first move
   of the path (a shortest path never waits).

Fallback when no such path exists (the sensed obstacles wall the robot off): among the actions that
are no static collision (wait included, when the scenario has it: the robot's own cell is a
candidate like the others), prefer those to cells no sensed obstacle can reach this step,
then the fewest obstacles able to reach the cell, then the shortest static-map distance to the
goal (the plan on the static map only), then the action order. So the robot keeps making
progress on the static map whenever a move is safe, and takes the least exposed move otherwise.

It uses from the core state: the static map, the goal, its own cell and the sensed obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_nav import core
from marl_nav.core import ROBOT_DELTAS
from marl_nav.policies.planner import Planner
from marl_nav.policies.reach import RobotMoves, has_diagonals, move_table


def sensed_obstacles(state: core.State, radius: float) -> np.ndarray:
    """(M, 2) cells of the dynamic obstacles within Euclidean `radius` of the robot (environment 0)."""
    obstacles = state.obstacles[0]
    obstacles = obstacles[obstacles[:, 0] >= 0]  # absent walkers (core.ABSENT) are nowhere
    if not np.isfinite(radius):
        return obstacles.copy()
    d2 = ((obstacles - state.robot[0]) ** 2).sum(axis=1)
    return obstacles[d2 <= radius * radius]


def sensing_radius(scenario, sensing_radius: float | None, full_knowledge: bool) -> float:
    """The radius a planner senses within: infinite with full knowledge, else the given one or R."""
    if full_knowledge:
        return float("inf")
    radius = float(scenario.lidar_range if sensing_radius is None else sensing_radius)
    if radius < 0:
        raise ValueError(f"sensing_radius must be >= 0 (cells), got {sensing_radius!r}")
    return radius


@njit(cache=True)
def _bfs(passable, x0, y0, limit, dist, queue):
    """Fills `dist` (W, H), preset to -1, with 4-connected step counts from (x0, y0) through
    `passable` cells, up to `limit` steps; returns how many cells it reached (listed in `queue`)."""
    w, h = passable.shape
    dist[x0, y0] = 0
    queue[0, 0], queue[0, 1] = x0, y0
    head, tail = 0, 1
    while head < tail:
        x, y = queue[head, 0], queue[head, 1]
        head += 1
        if dist[x, y] == limit:
            continue
        for a in range(4):
            nx, ny = x + ROBOT_DELTAS[a, 0], y + ROBOT_DELTAS[a, 1]
            if 0 <= nx < w and 0 <= ny < h and passable[nx, ny] and dist[nx, ny] < 0:
                dist[nx, ny] = dist[x, y] + 1
                queue[tail, 0], queue[tail, 1] = nx, ny
                tail += 1
    return tail


@njit(cache=True)
def _reach_kernel(passable, cells, k, counts):
    dist = np.full(passable.shape, -1, dtype=np.int64)
    queue = np.empty((passable.size, 2), dtype=np.int64)
    for i in range(cells.shape[0]):
        reached = _bfs(passable, cells[i, 0], cells[i, 1], k, dist, queue)
        for j in range(reached):  # count and clear only what this obstacle reached
            counts[queue[j, 0], queue[j, 1]] += 1
            dist[queue[j, 0], queue[j, 1]] = -1


def reach_counts(walls: np.ndarray, goal, cells: np.ndarray, k: int) -> np.ndarray:
    """(W, H) int: how many of the obstacles at `cells` can occupy each cell within k sub-moves.

    An obstacle's sub-move cannot enter a wall, leave the grid or enter the goal (core rules);
    other obstacles are ignored (they may move away), so this over-approximates, as it should.
    """
    passable = ~walls
    passable[goal[0], goal[1]] = False
    counts = np.zeros(walls.shape, dtype=np.int64)
    _reach_kernel(passable, np.ascontiguousarray(cells, dtype=np.int64).reshape(-1, 2), int(k), counts)
    return counts


@njit(cache=True)
def _heap_push(keys, nodes, size, key, node):
    i = size
    keys[i], nodes[i] = key, node
    while i > 0:
        parent = (i - 1) // 2
        if keys[parent] <= keys[i]:
            break
        keys[parent], keys[i] = keys[i], keys[parent]
        nodes[parent], nodes[i] = nodes[i], nodes[parent]
        i = parent
    return size + 1


@njit(cache=True)
def _heap_pop(keys, nodes, size):
    key, node = keys[0], nodes[0]
    size -= 1
    keys[0], nodes[0] = keys[size], nodes[size]
    i = 0
    while True:
        left, smallest = 2 * i + 1, i
        if left < size and keys[left] < keys[smallest]:
            smallest = left
        if left + 1 < size and keys[left + 1] < keys[smallest]:
            smallest = left + 1
        if smallest == i:
            break
        keys[smallest], keys[i] = keys[i], keys[smallest]
        nodes[smallest], nodes[i] = nodes[i], nodes[smallest]
        i = smallest
    return key, node, size


@njit(cache=True)
def _astar_kernel(blocked, table, diagonal, sx, sy, gx, gy, actions):
    """Writes the path's actions into `actions`; returns its length, or -1 if there is none.
    table: (A, W * H) the robot's moves on the static map (`policies.reach.move_table`)."""
    w, h = blocked.shape
    n = w * h
    a_count = table.shape[0]
    best = np.full(n, n + 1, dtype=np.int64)  # g of each cell (n + 1: not reached)
    parent = np.full(n, -1, dtype=np.int64)  # action that entered the cell
    came = np.full(n, -1, dtype=np.int64)  # the cell it entered from
    keys = np.empty(a_count * n + 1, dtype=np.int64)
    nodes = np.empty(a_count * n + 1, dtype=np.int64)
    # one int64 orders the queue: f ascending, then g descending (deeper first), then insertion
    g_bits, counter_bits = 18, 20
    best[sx * h + sy] = 0
    size = _heap_push(
        keys,
        nodes,
        0,
        (_heuristic(sx, sy, gx, gy, diagonal) << (g_bits + counter_bits)) | (n << counter_bits),
        sx * h + sy,
    )
    counter = 0
    while size > 0:
        key, node, size = _heap_pop(keys, nodes, size)
        x, y = node // h, node % h
        g = n - ((key >> counter_bits) & ((1 << g_bits) - 1))
        if g > best[node]:
            continue  # a stale entry
        if x == gx and y == gy:
            length = g
            for i in range(length - 1, -1, -1):
                actions[i] = parent[node]
                node = came[node]
            return length
        for a in range(a_count):
            target = table[a, node]
            if target < 0 or target == node:  # a static collision, or wait (no use on a static map)
                continue
            nx, ny = target // h, target % h
            if not blocked[nx, ny] and g + 1 < best[target]:
                best[target] = g + 1
                parent[target] = a
                came[target] = node
                counter += 1
                f = g + 1 + _heuristic(nx, ny, gx, gy, diagonal)
                key = (f << (g_bits + counter_bits)) | ((n - g - 1) << counter_bits) | counter
                size = _heap_push(keys, nodes, size, key, target)
    return -1


@njit(cache=True, inline="always")
def _heuristic(x, y, gx, gy, diagonal):
    """Moves to the goal on an open grid: Manhattan, or Chebyshev with diagonal moves (admissible, consistent)."""
    dx, dy = abs(x - gx), abs(y - gy)
    return max(dx, dy) if diagonal else dx + dy


def astar(
    blocked: np.ndarray, start, goal, table: np.ndarray | None = None, diagonal: bool | None = None
) -> list[int] | None:
    """Actions of a shortest path from `start` to `goal` avoiding `blocked` (W, H), or None.

    `table` (A, W * H) gives the robot's moves on the static map (`policies.reach.move_table`:
    the scenario's action set and the core's corner rule), default the 4 moves of the paper;
    `diagonal` whether it has diagonal moves (default: read off the table).
    Unit step costs and the Manhattan heuristic (Chebyshev with diagonal moves; admissible and
    consistent, so the path is shortest). Ties in f prefer the deeper node, then the earlier
    insertion, so it is deterministic. The start cell itself is never treated as blocked. Grids up
    to 256 x 256 cells.
    """
    blocked = np.ascontiguousarray(blocked, dtype=np.bool_)
    if table is None:
        table = move_table(np.zeros_like(blocked))  # the paper's 4 moves; `blocked` holds the walls
    actions = np.empty(blocked.size, dtype=np.int64)
    if diagonal is None:
        diagonal = has_diagonals(table, blocked.shape[1])
    length = _astar_kernel(blocked, table, diagonal, int(start[0]), int(start[1]), int(goal[0]), int(goal[1]), actions)
    return None if length < 0 else [int(a) for a in actions[:length]]


@dataclass(frozen=True)
class AStarConfig:
    """Settings of the A* replanner."""

    sensing_radius: float | None = None  # cells (Euclidean); None: the scenario's LiDAR range R
    full_knowledge: bool = False  # sense every dynamic obstacle wherever it is


class AStarPlanner(Planner):
    """A* on the static map, replanned each step with sensed obstacles and their next-step reach blocked."""

    name = "astar"

    def __init__(self, sensing_radius: float | None = None, full_knowledge: bool = False):
        self.config = AStarConfig(sensing_radius=sensing_radius, full_knowledge=full_knowledge)
        self.last_fallback = False  # whether the last action came from the fallback (for inspection)

    def reset(self, scenario, state, seed: int) -> None:
        self.radius = sensing_radius(scenario, self.config.sensing_radius, self.config.full_knowledge)
        self.speed = int(state.speed[0]) or scenario.speed  # this episode's k (a speed range draws it)
        self.walls = state.walls[0].copy()
        self.goal = state.goal[0].copy()
        self.moves = RobotMoves.on(self.walls, scenario.actions)
        self.static_distance = self.moves.distances(self.goal)

    def sense(self, observation, state) -> np.ndarray:
        """(M, 2) cells of the dynamic obstacles this planner senses now (step 1 of the module docstring)."""
        return sensed_obstacles(state, self.radius)

    def act(self, observation, state) -> int:
        robot = state.robot[0]
        counts = reach_counts(self.walls, self.goal, self.sense(observation, state), self.speed)
        path = astar(self.walls | (counts > 0), robot, self.goal, self.moves.table, self.moves.diagonal)
        self.last_fallback = not path
        if path:
            return path[0]
        moves = self.moves.legal(robot)
        if not moves:
            return int(core.Action.RIGHT)  # walled in on all sides: every move collides
        far = self.static_distance.size  # an unreachable cell ranks after every reachable one

        def rank(move):
            action, (x, y) = move
            dist = self.static_distance[x, y]
            return (counts[x, y] > 0, counts[x, y], far if dist < 0 else dist, action)

        return min(moves, key=rank)[0]
