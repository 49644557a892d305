"""Observations, always built from the positions at the end of the step."""

import numpy as np
from numba import njit

from marl_nav.core.lidar import beam_reading, mark
from marl_nav.core.rng import noise_value
from marl_nav.core.world import Params, State

# numba's cache keys these kernels on this file alone: after editing the jitted helpers they call
# (lidar.py, rng.py), clear marl_nav/core/__pycache__ or stale machine code keeps running.

ROBOT_OBS_DIM = 8  # paper eq. 1
DIAGONALS = ((1, 1), (-1, 1), (1, -1), (-1, -1))  # the optional entries 8..11: up-right, up-left, down-right, down-left
_DIAGONALS = np.array(DIAGONALS, dtype=np.int64)  # a compile-time constant of the kernel


def robot_obs_dim(params: Params) -> int:
    """Length of the robot's observation: 8 (eq. 1), or 12 with `params.diagonals`."""
    return ROBOT_OBS_DIM + (len(DIAGONALS) if params.diagonals else 0)


def obstacle_obs_dim(params: Params) -> int:
    """Length of one obstacle's observation: 8 + speed."""
    return 8 + params.speed


@njit(cache=True)
def _observe_kernel(
    walls, goal, robot, obstacles, key, t, lidar_range, speed, robot_obs, obstacle_obs, with_obstacles, diagonals
):
    w, h = walls.shape[1], walls.shape[2]
    n = obstacles.shape[1]
    occupied = np.zeros((w, h), dtype=np.bool_)
    for b in range(walls.shape[0]):
        mark(occupied, obstacles[b], True)
        rx, ry = robot[b, 0], robot[b, 1]
        robot_obs[b, 0], robot_obs[b, 1] = rx / w, ry / h
        robot_obs[b, 2], robot_obs[b, 3] = goal[b, 0] / w, goal[b, 1] / h
        for beam in range(4):
            robot_obs[b, 4 + beam] = beam_reading(walls[b], occupied, rx, ry, beam, lidar_range)
        if diagonals:  # 1.0 where a dynamic obstacle stands on the diagonal cell (off the grid: 0.0)
            for j in range(_DIAGONALS.shape[0]):
                x, y = rx + _DIAGONALS[j, 0], ry + _DIAGONALS[j, 1]
                robot_obs[b, 8 + j] = 1.0 if (0 <= x < w and 0 <= y < h and occupied[x, y]) else 0.0
        if with_obstacles:
            for i in range(n):  # indexed in full, not through a per-obstacle view: ~12% faster
                x, y = obstacles[b, i, 0], obstacles[b, i, 1]
                obstacle_obs[b, i, 0], obstacle_obs[b, i, 1] = x / w, y / h
                for beam in range(4):
                    obstacle_obs[b, i, 2 + beam] = beam_reading(walls[b], occupied, x, y, beam, lidar_range)
                obstacle_obs[b, i, 6], obstacle_obs[b, i, 7] = (rx - x) / w, (ry - y) / h
                for j in range(speed):
                    obstacle_obs[b, i, 8 + j] = noise_value(key[b], t[b], i * speed + j, n * speed)
        mark(occupied, obstacles[b], False)


def observe(params: Params, state: State, obstacles: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Robot observations (B, 8) and, if asked, obstacle observations (B, K, 8 + k), float32.

    Robot (paper eq. 1): [xr/W, yr/H, xg/W, yg/H, L_front, L_back, L_right, L_left]. With
    `params.diagonals` (beyond the paper) 4 more entries, (B, 12): 1.0 where a dynamic obstacle
    stands on the cell up-right, up-left, down-right, down-left of the robot (`DIAGONALS`), else
    0.0: the cells from which a walker can step into the robot's next cell unseen by the beams.
    Obstacle i: [x/W, y/H, L_front, L_back, L_right, L_left, (xr-x)/W, (yr-y)/H, u_1..u_k], where
    u are the episode's uniform noise for this obstacle's k sub-moves of the coming step (what a
    scripted stochastic behaviour consumes; it never depends on the robot). Every LiDAR sees static
    obstacles, dynamic obstacles and the border, not the robot (obstacles get its relative position).
    """
    batch = state.batch_size
    robot_obs = np.empty((batch, robot_obs_dim(params)), dtype=np.float32)
    shape = (batch, params.n_obstacles, obstacle_obs_dim(params)) if obstacles else (batch, 0, 0)
    obstacle_obs = np.empty(shape, dtype=np.float32)
    _observe_kernel(
        state.walls, state.goal, state.robot, state.obstacles, state.key, state.t,
        params.lidar_range, params.speed, robot_obs, obstacle_obs, obstacles, params.diagonals,
    )  # fmt: skip
    return robot_obs, (obstacle_obs if obstacles else None)
