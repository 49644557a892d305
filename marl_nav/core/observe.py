"""Observations, always built from the positions at the end of the step (env-spec section 10)."""

import numpy as np
from numba import njit

from marl_nav.core.constants import FORECAST_FEATURES, FORECAST_OFFSETS, LOCAL_CHANNELS, LOCAL_FEATURES, MAX_SPEED
from marl_nav.core.dynamics import env_speed
from marl_nav.core.lidar import beam_reading, mark
from marl_nav.core.rng import LIDAR_SALT, MAP_SALT, noise_entry, sensor_draw
from marl_nav.core.world import Params, State

# numba's cache keys these kernels on this file alone: after editing the jitted helpers they call
# (lidar.py, rng.py), clear marl_nav/core/__pycache__ or stale machine code keeps running.

ROBOT_OBS_DIM = 8  # paper eq. 1
DIAGONALS = ((1, 1), (-1, 1), (1, -1), (-1, -1))  # the optional entries 8..11: up-right, up-left, down-right, down-left
_DIAGONALS = np.array(DIAGONALS, dtype=np.int64)  # a compile-time constant of the kernel
_ROBOT_MODES = {"local": 0, "paper": 1, "diagonals": 2}  # kernel codes


def local_channels(params: Params) -> tuple[str, ...]:
    """Names of the local window's channels, in order (3, or 4 with `observe_goal_field`)."""
    return LOCAL_CHANNELS if params.observe_goal_field else LOCAL_CHANNELS[:3]


def local_features(params: Params) -> tuple[str, ...]:
    """Names of the local observation's entries after the window: 4, 5 with `observe_speed`, then
    the 10 `FORECAST_FEATURES` with `observe_forecast`."""
    names = LOCAL_FEATURES if params.observe_speed else LOCAL_FEATURES[:4]
    return names + (FORECAST_FEATURES if params.observe_forecast else ())


def window_side(params: Params) -> int:
    """2R + 1, the local window's side in cells (R = `params.window_radius`)."""
    return 2 * params.window_radius + 1


def robot_obs_dim(params: Params) -> int:
    """Length of the robot's observation: 8 (eq. 1), 12 ("diagonals"), or C (2R+1)^2 + F ("local")."""
    if params.observation == "local":
        return len(local_channels(params)) * window_side(params) ** 2 + len(local_features(params))
    return ROBOT_OBS_DIM + (len(DIAGONALS) if params.diagonals else 0)


def robot_obs_low(params: Params) -> float:
    """The lower bound of every robot observation entry: 0 ("paper", "diagonals") or -1 ("local")."""
    return -1.0 if params.observation == "local" else 0.0


def split_local(params: Params, robot_obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Views of a local observation (..., D): the window (..., C, 2R+1, 2R+1), indexed
    [channel, x offset + R, y offset + R], and the features (..., F)."""
    c, side = len(local_channels(params)), window_side(params)
    window = robot_obs[..., : c * side * side].reshape(*robot_obs.shape[:-1], c, side, side)
    return window, robot_obs[..., c * side * side :]


def obstacle_obs_dim(params: Params) -> int:
    """Length of one obstacle's observation: 8 + speed."""
    return 8 + params.speed


@njit(cache=True)
def _observe_kernel(
    walls,
    goal,
    robot,
    obstacles,
    key,
    t,
    speeds,
    lidar_range,
    speed,
    robot_obs,
    obstacle_obs,
    with_obstacles,
    robot_mode,
    lidar_noise,
):
    w, h = walls.shape[1], walls.shape[2]
    n = obstacles.shape[1]
    occupied = np.zeros((w, h), dtype=np.bool_)
    for b in range(walls.shape[0]):
        mark(occupied, obstacles, b, True)
        rx, ry = robot[b, 0], robot[b, 1]
        if robot_mode > 0:  # eq. 1, and the diagonal cells with mode 2
            robot_obs[b, 0], robot_obs[b, 1] = rx / w, ry / h
            robot_obs[b, 2], robot_obs[b, 3] = goal[b, 0] / w, goal[b, 1] / h
            for beam in range(4):
                robot_obs[b, 4 + beam] = beam_reading(walls[b], occupied, rx, ry, beam, lidar_range)
                if lidar_noise > 0.0:  # replaced by a uniform valid reading d / R, d in 1..R
                    u, v = sensor_draw(key[b], t[b], beam, 4, LIDAR_SALT)
                    if u < lidar_noise:
                        robot_obs[b, 4 + beam] = np.float32((1 + ((v * lidar_range) >> 24)) / lidar_range)
        if robot_mode == 2:  # 1.0 where a dynamic obstacle stands on the diagonal cell (off the grid: 0.0)
            for j in range(_DIAGONALS.shape[0]):
                x, y = rx + _DIAGONALS[j, 0], ry + _DIAGONALS[j, 1]
                robot_obs[b, 8 + j] = 1.0 if (0 <= x < w and 0 <= y < h and occupied[x, y]) else 0.0
        if with_obstacles:
            present = 0  # walkers on the grid, for the noise lanes
            for i in range(n):  # indexed in full, not through a per-obstacle view: ~12% faster
                x, y = obstacles[b, i, 0], obstacles[b, i, 1]
                if x < 0:  # absent (core.ABSENT): all zeros
                    for e in range(8):
                        obstacle_obs[b, i, e] = 0.0
                    continue
                present += 1
                obstacle_obs[b, i, 0], obstacle_obs[b, i, 1] = x / w, y / h
                for beam in range(4):
                    obstacle_obs[b, i, 2 + beam] = beam_reading(walls[b], occupied, x, y, beam, lidar_range)
                obstacle_obs[b, i, 6], obstacle_obs[b, i, 7] = (rx - x) / w, (ry - y) / h
            k = env_speed(speeds, b, speed)
            for i in range(n):
                for j in range(speed):
                    obstacle_obs[b, i, 8 + j] = noise_entry(key[b], t[b], present, k, i, j)
        mark(occupied, obstacles, b, False)


# FORECAST_OFFSETS as two arrays (right, left, up, down: also a walker's four sub-moves; here)
_FORECAST_DX = np.array([dx for dx, _ in FORECAST_OFFSETS], dtype=np.int64)
_FORECAST_DY = np.array([dy for _, dy in FORECAST_OFFSETS], dtype=np.int64)


@njit(cache=True)
def _forecast(row, side, k, base, mass, moved):
    """Write the walker forecast (`observe`) of one window, `row` an observation whose static and
    walker layers are built, into row[base : base + 10]; `mass`, `moved` (side, side) scratch."""
    cells, r = side * side, side // 2
    if not row[cells : 2 * cells].any():  # no walker in the window: every forecast is 1 - exp(0) = 0
        row[base : base + 10] = 0.0
        return
    for a in range(5):
        tx, ty = r + _FORECAST_DX[a], r + _FORECAST_DY[a]
        for i in range(side):
            for j in range(side):
                mass[i, j] = row[cells + i * side + j]
        hit = mass[tx, ty]  # a walker on the cell now: s = 0
        mass[tx, ty] = 0.0
        first = hit
        for s in range(1, 2 * k + 1):
            moved[:, :] = 0.0
            for i in range(side):
                for j in range(side):
                    m = mass[i, j]
                    if m == 0.0:
                        continue
                    q = 0.25 * m
                    for d in range(4):
                        x, y = i + _FORECAST_DX[d], j + _FORECAST_DY[d]
                        if 0 <= x < side and 0 <= y < side:
                            if row[x * side + y] > 0.5:
                                moved[i, j] += q  # into a static or off-grid cell: it stays
                            else:
                                moved[x, y] += q
                        # out of the window: out of the forecast
            hit += moved[tx, ty]  # first visits only: what reached the cell leaves the walk
            moved[tx, ty] = 0.0
            mass, moved = moved, mass
            if s == k:
                first = hit
        row[base + a] = 1.0 - np.exp(-first)
        row[base + 5 + a] = 1.0 - np.exp(-hit)


@njit(cache=True)
def _local_kernel(
    walls, goal, robot, obstacles, previous, distance, key, t, speeds, radius, speed, goal_field, speed_entry,
    forecast, map_noise, out,
):  # fmt: skip
    w, h = walls.shape[1], walls.shape[2]
    side = 2 * radius + 1
    cells = side * side
    now = np.zeros((w, h), dtype=np.bool_)
    before = np.zeros((w, h), dtype=np.bool_)
    mass = np.zeros((side, side))
    moved = np.zeros((side, side))
    features = (4 if goal_field else 3) * cells
    for b in range(walls.shape[0]):
        mark(now, obstacles, b, True)
        mark(before, previous, b, True)
        rx, ry = robot[b, 0], robot[b, 1]
        here = distance[b, rx, ry]
        # the earlier layer is what the sensor read one step earlier: its noise is that step's
        t_now, t_before = t[b], max(t[b] - 1, 0)
        for i in range(side):
            x = rx + i - radius
            for j in range(side):
                y = ry + j - radius
                c = i * side + j
                on = 0 <= x < w and 0 <= y < h
                free = on and not walls[b, x, y]
                out[b, c] = 0.0 if free else 1.0
                walker = now[x, y] if on else False
                walker_before = before[x, y] if on else False
                if free and map_noise > 0.0:
                    if sensor_draw(key[b], t_now, x * h + y, w * h, MAP_SALT)[0] < map_noise:
                        walker = not walker
                    if sensor_draw(key[b], t_before, x * h + y, w * h, MAP_SALT)[0] < map_noise:
                        walker_before = not walker_before
                out[b, cells + c] = 1.0 if walker else 0.0
                out[b, 2 * cells + c] = 1.0 if walker_before else 0.0
                if goal_field:
                    d = distance[b, x, y] if free else -1
                    out[b, 3 * cells + c] = 1.0 if d < 0 else min(max((d - here) / (2 * radius), -1.0), 1.0)
        out[b, features], out[b, features + 1] = (goal[b, 0] - rx) / w, (goal[b, 1] - ry) / h
        out[b, features + 2], out[b, features + 3] = rx / w, ry / h
        if speed_entry:
            out[b, features + 4] = env_speed(speeds, b, speed) / MAX_SPEED
        if forecast:
            _forecast(out[b], side, env_speed(speeds, b, speed), features + (5 if speed_entry else 4), mass, moved)
        mark(now, obstacles, b, False)
        mark(before, previous, b, False)


def observe(params: Params, state: State, obstacles: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """Robot observations (B, D) and, if asked, obstacle observations (B, K, 8 + k), float32.

    Robot, `params.observation`:
    - "paper" (eq. 1), D = 8: [xr/W, yr/H, xg/W, yg/H, L_front, L_back, L_right, L_left];
      with `params.lidar_noise` p each beam reading is replaced, with probability p, by a uniform
      valid reading d / R, d in 1..R.
    - "diagonals" (beyond the paper), D = 12: those 8, then 1.0 where a dynamic obstacle stands on
      the cell up-right, up-left, down-right, down-left of the robot (`DIAGONALS`), else 0.0: the
      cells from which a walker can step into the robot's next cell unseen by the beams.
    - "local", D = C (2R+1)^2 + F: the egocentric window (`split_local`, `local_channels`):
      static-or-off-grid, walkers now, walkers one step earlier (`state.previous`), optionally the
      goal field; then `local_features`: goal offset (xg-xr)/W, (yg-yr)/H, xr/W, yr/H, optionally
      k/16, optionally (`observe_forecast`) the walker forecast: for the cells right, left, up,
      down of the robot and its own, 1 - exp(-E), E the expected number of the walkers the window
      shows (its walker layer, noise and all) that stand on the cell at some sub-step 0..k of the
      coming step (`forecast1_*`), then 0..2k (`forecast2_*`): each walker's sub-moves uniform over
      right, left, up, down, a move into a static or off-grid cell of the window leaves it in
      place, one out of the window leaves the forecast, other walkers and the robot ignored; k is
      the environment's speed. `params.map_noise` flips each on-grid free cell of the walker layers with its probability.
    Obstacle i: [x/W, y/H, L_front, L_back, L_right, L_left, (xr-x)/W, (yr-y)/H, u_1..u_k], where
    u are the episode's uniform noise for this obstacle's k sub-moves of the coming step (what a
    scripted stochastic behaviour consumes; it never depends on the robot); 0 beyond the
    environment's own k (`state.speed`), and an absent walker (`core.ABSENT`) reads all zeros. Every LiDAR sees static
    obstacles, dynamic obstacles and the border, not the robot (obstacles get its relative position).
    The robot's sensor noise has streams of its own: it never changes the obstacles' numbers.
    """
    batch = state.batch_size
    robot_obs = np.empty((batch, robot_obs_dim(params)), dtype=np.float32)
    shape = (batch, params.n_obstacles, obstacle_obs_dim(params)) if obstacles else (batch, 0, 0)
    obstacle_obs = np.empty(shape, dtype=np.float32)
    mode = _ROBOT_MODES[params.observation]
    if mode or obstacles:
        _observe_kernel(
            state.walls, state.goal, state.robot, state.obstacles, state.key, state.t, state.speed,
            params.lidar_range, params.speed, robot_obs, obstacle_obs, obstacles, mode, params.lidar_noise,
        )  # fmt: skip
    if not mode:
        _local_kernel(
            state.walls, state.goal, state.robot, state.obstacles, state.previous, state.goal_distance,
            state.key, state.t, state.speed, params.window_radius, params.speed, params.observe_goal_field,
            params.observe_speed, params.observe_forecast, params.map_noise, robot_obs,
        )  # fmt: skip
    return robot_obs, (obstacle_obs if obstacles else None)


# The global state (PettingZoo's `state()`, TorchRL's "state"): what the whole world holds, in a
# fixed size whatever the walker count (docs/env-spec.md section 10).
STATE_CHANNELS = ("static", "goal", "robot", "walkers")
STATE_FEATURES = ("t", "speed")


def state_dim(params: Params) -> int:
    """Length of the global state: 4 W H + 2."""
    return len(STATE_CHANNELS) * params.width * params.height + len(STATE_FEATURES)


def global_state(params: Params, state: State) -> np.ndarray:
    """(B, 4 W H + 2) float32 in [0, 1]: the channels `STATE_CHANNELS` of the (W, H) grid, each in
    x-major order (entry c W H + x H + y is channel c at cell (x, y)): 1.0 on a static obstacle,
    the goal, the robot, a present walker; then t / max_steps and the environment's k / 16."""
    batch, w, h = state.walls.shape
    out = np.zeros((batch, len(STATE_CHANNELS) * w * h + len(STATE_FEATURES)), dtype=np.float32)
    grid = out[:, : len(STATE_CHANNELS) * w * h].reshape(batch, len(STATE_CHANNELS), w, h)
    rows = np.arange(batch)
    grid[:, 0] = state.walls
    grid[rows, 1, state.goal[:, 0], state.goal[:, 1]] = 1.0
    grid[rows, 2, state.robot[:, 0], state.robot[:, 1]] = 1.0
    env, walker = np.nonzero(state.obstacles[..., 0] >= 0)  # absent walkers (core.ABSENT) are nowhere
    cells = state.obstacles[env, walker]
    grid[env, 3, cells[:, 0], cells[:, 1]] = 1.0
    out[:, -2] = np.minimum(state.t / params.max_steps, 1.0)
    out[:, -1] = np.where(state.speed > 0, state.speed, params.speed) / MAX_SPEED
    return out
