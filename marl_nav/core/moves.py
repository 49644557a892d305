"""The robot's move rule (env-spec section 3), written once: the step kernel, the observation's
goal field and every planner use it.

`robot_move_jit` is the compiled rule; `robot_move` (one move), `move_table` (every cell and
action) and `goal_distances` (the static shortest-path distance to the goal under these moves)
are its Python faces. They take the batch's `Params` (marl_nav.core.world, which imports this
module, so no type hint names it here) for its action set.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from marl_nav.core.constants import ACTION_SETS, Outcome, action_deltas, describe_actions

_RUNNING, _SUCCESS = np.int8(Outcome.RUNNING), np.int8(Outcome.SUCCESS)
_STATIC, _OFF_GRID = np.int8(Outcome.COLLISION_STATIC), np.int8(Outcome.COLLISION_OFF_GRID)
DELTAS = {n: action_deltas(n) for n in ACTION_SETS}  # read-only (n, 2) tables the kernels index


@njit(cache=True, inline="always")
def robot_move_jit(walls, b, gx, gy, x, y, dx, dy):
    """The robot's move from (x, y) by (dx, dy) in environment b of `walls` (B, W, H) with the goal
    (gx, gy), static rules only: (new x, new y, outcome int8), outcome RUNNING, SUCCESS,
    COLLISION_OFF_GRID or COLLISION_STATIC (then the robot stays on (x, y)). `robot_move` is the
    Python face."""
    nx, ny = x + dx, y + dy
    outcome = _RUNNING
    if nx < 0 or nx >= walls.shape[1] or ny < 0 or ny >= walls.shape[2]:
        outcome, nx, ny = _OFF_GRID, x, y
    elif walls[b, nx, ny]:
        outcome, nx, ny = _STATIC, x, y  # a wall
    elif dx != 0 and dy != 0 and (walls[b, nx, y] or walls[b, x, ny]):
        # a diagonal past a wall on a side cell (no corner cutting); a branch of its own: folded
        # into the wall test above, it made the step kernel ~7% slower
        outcome, nx, ny = _STATIC, x, y
    elif nx == gx and ny == gy:
        outcome = _SUCCESS
    return nx, ny, outcome


def robot_move(params, walls: np.ndarray, goal, cell, action: int) -> tuple[tuple[int, int], Outcome]:
    """Where the robot's `action` takes it from `cell` on `walls` (W, H), by the static rules of
    `core.step` (rule 1): ((x, y), outcome) with outcome RUNNING (moved, or waited), SUCCESS (onto
    `goal`), COLLISION_OFF_GRID or COLLISION_STATIC (a wall, or a diagonal past a wall on either
    side cell; the robot stays on `cell`). Dynamic obstacles are not considered. Planners call this
    (or `move_table`) so that they apply exactly the kernel's rule."""
    n = params.actions
    if not 0 <= int(action) < n:
        raise ValueError(f"robot action {action!r} is invalid; allowed: {describe_actions(n)}")
    dx, dy = DELTAS[n][int(action)]
    walls = np.ascontiguousarray(walls, dtype=np.bool_)
    x, y, outcome = robot_move_jit(walls[None], 0, int(goal[0]), int(goal[1]), int(cell[0]), int(cell[1]), dx, dy)
    return (int(x), int(y)), Outcome(int(outcome))


@njit(cache=True)
def _table_kernel(walls, goal, deltas, cells, outcomes):
    for b in range(walls.shape[0]):
        for x in range(walls.shape[1]):
            for y in range(walls.shape[2]):
                for a in range(deltas.shape[0]):
                    nx, ny, outcome = robot_move_jit(walls, b, goal[b, 0], goal[b, 1], x, y, deltas[a, 0], deltas[a, 1])
                    cells[b, x, y, a, 0], cells[b, x, y, a, 1] = nx, ny
                    outcomes[b, x, y, a] = outcome


def move_table(params, walls: np.ndarray, goal) -> tuple[np.ndarray, np.ndarray]:
    """`robot_move` for every cell and action at once: (cells (..., W, H, n, 2) int64, outcomes
    (..., W, H, n) int8), for `walls` (W, H) and `goal` (2,), or a batch (B, W, H) and (B, 2).
    Wall cells get entries too (as if the robot stood there); callers ignore them."""
    walls = np.asarray(walls, dtype=np.bool_)
    single = walls.ndim == 2
    walls = np.ascontiguousarray(walls.reshape(-1, *walls.shape[-2:]))
    goal = np.ascontiguousarray(np.asarray(goal, dtype=np.int64).reshape(-1, 2))
    batch, w, h = walls.shape
    n = params.actions
    cells = np.empty((batch, w, h, n, 2), dtype=np.int64)
    outcomes = np.empty((batch, w, h, n), dtype=np.int8)
    _table_kernel(walls, goal, DELTAS[n], cells, outcomes)
    return (cells[0], outcomes[0]) if single else (cells, outcomes)


@njit(cache=True)
def _distance_kernel(walls, goal, deltas, dist, queue):
    # breadth-first from the goal: the moves are symmetric (a move and its reverse have the same
    # target-or-side walls), so the distance from c to the goal is the distance from the goal to c
    w, h = walls.shape[1], walls.shape[2]
    for b in range(walls.shape[0]):
        gx, gy = goal[b, 0], goal[b, 1]
        for x in range(w):
            for y in range(h):
                dist[b, x, y] = -1
        dist[b, gx, gy] = 0
        queue[0] = gx * h + gy
        head, tail = 0, 1
        while head < tail:
            x, y = queue[head] // h, queue[head] % h
            head += 1
            for a in range(deltas.shape[0]):
                nx, ny, outcome = robot_move_jit(walls, b, -1, -1, x, y, deltas[a, 0], deltas[a, 1])
                if outcome == _RUNNING and dist[b, nx, ny] < 0:
                    dist[b, nx, ny] = dist[b, x, y] + 1
                    queue[tail] = nx * h + ny
                    tail += 1


def goal_distances(params, walls: np.ndarray, goal) -> np.ndarray:
    """(B, W, H) int32: the fewest robot moves (of the `params.actions` set, by `robot_move`'s rule,
    dynamic obstacles ignored) from each cell to the goal; -1 on walls and cells with no path.
    `walls` (B, W, H), `goal` (B, 2)."""
    return distances_to(walls, goal, params.actions)


def distances_to(walls: np.ndarray, goal, actions: int = 4) -> np.ndarray:
    """`goal_distances` for an action set given by its size (4: the 4-connected moves)."""
    walls = np.ascontiguousarray(walls, dtype=np.bool_)
    goal = np.ascontiguousarray(np.asarray(goal, dtype=np.int64).reshape(-1, 2))
    dist = np.empty(walls.shape, dtype=np.int32)
    _distance_kernel(walls, goal, DELTAS[actions], dist, np.empty(walls.shape[1] * walls.shape[2], np.int64))
    return dist
