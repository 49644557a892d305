"""Walkers' own destinations: counter-based random waypoints, a pure function of (key, t, index).

What a walker aiming somewhere (the `yield` objective of learned obstacles) walks toward. The
rules, each tested in tests/core/test_waypoints.py:

1. Obstacle i holds one waypoint for `WAYPOINT_PERIOD` (P = 20) robot steps: during steps
   t = nP .. nP + P - 1 its waypoint is the n-th of its sequence (n = t // P), then it gets the
   next one, whether it reached the last or not.
2. The candidates are the cells that are not static obstacles and not the goal (where no obstacle
   may stand), in x-major order: (0, 0), (0, 1), ..., (0, H - 1), (1, 0), ... F of them.
3. The n-th waypoint of obstacle i is candidate floor(u * F), with u in [0, 1) the top 24 bits of
   `mix(key ^ mix(counter ^ WAYPOINT_SALT))` / 2^24 and counter = n * K + i + 1 (the obstacle
   noise's construction, `marl_nav.core.rng`, with its own salt, so the two streams are unrelated).
4. So a waypoint depends on the episode seed, the step and the obstacle's index, and on nothing
   else: not on the robot, not on where any obstacle stands (a waypoint may be a cell another
   obstacle or the robot holds; it is a destination, not a reservation), not on the other
   environments of a batch.

An obstacle observes its waypoint as its offset, ((wx - x) / W, (wy - y) / H), in (-1, 1)
(`waypoint_offsets`); the learned policies that read it get it appended to their observation.
"""

import numpy as np
from numba import njit

from marl_nav.core.rng import mix
from marl_nav.core.world import State

WAYPOINT_PERIOD = 20  # robot steps a waypoint is held (rule 1)
WAYPOINT_SALT = np.uint64(0x8CB92BA72F3D8DD7)  # rule 3: keeps this stream apart from the obstacle noise
_S40 = np.uint64(40)
_ONE = np.uint64(1)
_TO_UNIT = 2.0**-24


@njit(cache=True)
def _waypoint_kernel(walls, goal, key, t, n_obstacles, period, out):
    w, h = walls.shape[1], walls.shape[2]
    for b in range(walls.shape[0]):
        free = 0  # rule 2: F, the candidates of this environment
        for x in range(w):
            for y in range(h):
                if not walls[b, x, y] and not (x == goal[b, 0] and y == goal[b, 1]):
                    free += 1
        n = t[b] // period
        for i in range(n_obstacles):
            counter = np.uint64(n) * np.uint64(n_obstacles) + np.uint64(i) + _ONE
            u = np.float64(mix(key[b] ^ mix(counter ^ WAYPOINT_SALT)) >> _S40) * _TO_UNIT
            pick = min(int(u * free), free - 1)
            seen = 0
            for x in range(w):
                for y in range(h):
                    if not walls[b, x, y] and not (x == goal[b, 0] and y == goal[b, 1]):
                        if seen == pick:
                            out[b, i, 0], out[b, i, 1] = x, y
                        seen += 1


def waypoints(state: State, t: np.ndarray | None = None, period: int = WAYPOINT_PERIOD) -> np.ndarray:
    """(B, K, 2) int64: every obstacle's waypoint cell at step `t` (default `state.t`, the coming step)."""
    steps = state.t if t is None else t
    return waypoint_cells(state.walls, state.goal, state.key, steps, state.obstacles.shape[1], period)


def waypoint_cells(walls, goal, key, t, n_obstacles: int, period: int = WAYPOINT_PERIOD) -> np.ndarray:
    """`waypoints` from the arrays it reads: walls (B, W, H), goal (B, 2), key (B,), t (B,) or a scalar."""
    if period < 1:
        raise ValueError(f"waypoint period must be >= 1 robot step, got {period!r}")
    batch = len(walls)
    steps = np.ascontiguousarray(np.broadcast_to(np.asarray(t, dtype=np.int64), (batch,)))
    out = np.zeros((batch, n_obstacles, 2), dtype=np.int64)
    _waypoint_kernel(walls, goal, np.ascontiguousarray(key, dtype=np.uint64), steps, n_obstacles, period, out)
    return out


def waypoint_offsets(state: State, period: int = WAYPOINT_PERIOD) -> np.ndarray:
    """(B, K, 2) float32: each obstacle's waypoint relative to its cell, ((wx - x) / W, (wy - y) / H)."""
    size = np.array(state.walls.shape[1:], dtype=np.float32)
    return ((waypoints(state, period=period) - state.obstacles) / size).astype(np.float32)
