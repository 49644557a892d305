"""One robot step of B environments: the rules of the world, in one place.

Step order:
1. The robot moves one cell by its action (`Params.actions`: 4 paper moves, 5 with wait, 8 with
   the diagonals, 9 with both). A move off the grid or onto a static obstacle is a collision and
   the robot stays; so is a diagonal move past a static obstacle on either side cell (no corner
   cutting, `robot_move`). Wait keeps the robot on its cell.
2. If it stands on the goal, the episode ends in success before any obstacle moves.
3. Otherwise every dynamic obstacle makes k sub-moves (the environment's own k, `State.speed`;
   of the (B, K, `Params.speed`) sub-moves given, the later ones are not made; an absent walker
   at `core.ABSENT`, off the grid, is blocked in every one); within a sub-move the obstacles
   move one at a time in index order. A sub-move into a static obstacle, off the grid, onto the
   goal or onto another obstacle's cell is blocked (that obstacle stays for that sub-move).
   Obstacles ignore the robot, except under the "enter" reading, where the robot's cell (after
   its move) blocks them too.
4. Termination: the static collisions of (1); a dynamic collision when a dynamic obstacle holds
   the robot's new cell at the sub-steps the collision reading (`Params.collision`) checks:
   "swept" (paper, default) every sub-step 0..k (walking into it, being run over, a swap, an
   obstacle passing through at k > 1); "end" sub-steps 0 and k only; "enter" sub-step 0 only.
   Truncation when t reaches max_steps without termination.
5. Observations are built afterwards from the final positions (`marl_nav.core.observe`).

The kernels are compiled with numba and loop over the batch; the Python functions around them
are the API.
"""

from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_nav.core.constants import ACTION_SETS, COLLISION_READINGS, SUBMOVE_DELTAS, Outcome, describe_actions
from marl_nav.core.moves import DELTAS, robot_move_jit
from marl_nav.core.world import Params, State

_RUNNING, _SUCCESS = np.int8(Outcome.RUNNING), np.int8(Outcome.SUCCESS)
_STATIC, _OFF_GRID = np.int8(Outcome.COLLISION_STATIC), np.int8(Outcome.COLLISION_OFF_GRID)
_DYNAMIC, _TIMEOUT = np.int8(Outcome.COLLISION_DYNAMIC), np.int8(Outcome.TIMEOUT)
_GOAL, _COLLISION, _CLOSER, _FARTHER, _UNCHANGED = range(5)  # indices into Rewards.as_array()
_SWEPT, _END, _ENTER = (COLLISION_READINGS.index(r) for r in ("swept", "end", "enter"))  # kernel codes
_BAD_ACTION, _BAD_SUBMOVE = 1, 2  # what the step kernel returns when it refuses its input


@dataclass
class StepResult:
    """What one step returns besides the new state (which it writes in place)."""

    reward: np.ndarray  # (B,) float32
    terminated: np.ndarray  # (B,) bool, success or collision
    truncated: np.ndarray  # (B,) bool, max_steps reached without termination
    outcome: np.ndarray  # (B,) int8 Outcome
    trajectory: np.ndarray  # (B, k+1, K, 2) obstacle cells after sub-moves 0..k (0: before any)


@njit(cache=True, inline="always")  # inlined into the batch loops: a call per env cost more than its body
def _record(trajectory, s, pos):
    for i in range(pos.shape[0]):  # element by element: numba's slice copy is slower at these sizes
        trajectory[s, i, 0], trajectory[s, i, 1] = pos[i, 0], pos[i, 1]


@njit(cache=True, inline="always")
def _copy_cells(dst, src):
    for i in range(src.shape[0]):
        dst[i, 0], dst[i, 1] = src[i, 0], src[i, 1]


@njit(cache=True, inline="always")
def move_walkers(walls, gx, gy, bx, by, pos, submoves, active, speed, trajectory):
    """Rule (3) for one environment, compiled (the step kernels and the hindsight planner's
    sweep inline it): sub-moves (K, k) of its obstacles `pos` (K, 2), in place; fills trajectory
    (k+1, K, 2). (bx, by) is a cell that blocks them besides the rules' (the robot's under "enter";
    (-1, -1): none). Only the first `speed` sub-moves are made (this environment's k); the cells
    stay put for the others, so sub-step k reads what sub-step `speed` reached."""
    w, h = walls.shape
    n, k = submoves.shape
    _record(trajectory, 0, pos)
    for j in range(k):
        if active and j < speed:
            for i in range(n):
                m = submoves[i, j]
                tx, ty = pos[i, 0] + SUBMOVE_DELTAS[m, 0], pos[i, 1] + SUBMOVE_DELTAS[m, 1]
                if tx < 0 or tx >= w or ty < 0 or ty >= h or walls[tx, ty] or (tx == gx and ty == gy):
                    continue
                if tx == bx and ty == by:
                    continue
                blocked = False
                for other in range(n):  # includes itself: a stay targets its own cell, same result
                    if pos[other, 0] == tx and pos[other, 1] == ty:
                        blocked = True
                        break
                if not blocked:
                    pos[i, 0], pos[i, 1] = tx, ty
        _record(trajectory, j + 1, pos)


@njit(cache=True, inline="always")
def env_speed(speed, b, k):
    """Environment b's walker speed: `speed[b]`, or the batch's k where it is 0 (State.speed)."""
    return speed[b] if speed[b] > 0 else k


@njit(cache=True)
def _move_kernel(walls, goal, robot, obstacles, previous, speed, submoves, active, robot_blocks, trajectory):
    k = submoves.shape[2]
    for b in range(walls.shape[0]):
        bx, by = (robot[b, 0], robot[b, 1]) if robot_blocks else (-1, -1)
        _copy_cells(previous[b], obstacles[b])
        move_walkers(
            walls[b], goal[b, 0], goal[b, 1], bx, by, obstacles[b], submoves[b], active[b], env_speed(speed, b, k),
            trajectory[b],
        )  # fmt: skip


@njit(cache=True)
def _step_kernel(
    walls,
    goal,
    robot,
    obstacles,
    previous,
    t,
    speed,
    action,
    submoves,
    deltas,
    reading,
    max_steps,
    rewards,
    out_reward,
    out_outcome,
    out_terminated,
    out_truncated,
    trajectory,
):
    # the tables are indexed without bounds checks: refuse bad values before anything changes
    if _out_of_range(action, deltas.shape[0]):
        return _BAD_ACTION
    if _out_of_range(submoves, SUBMOVE_DELTAS.shape[0]):
        return _BAD_SUBMOVE
    n, k = submoves.shape[1], submoves.shape[2]
    # checked sub-steps: swept 0, 1, .., k; end 0 and k; enter 0
    last = 0 if reading == _ENTER else k
    stride = k if reading == _END else 1
    for b in range(walls.shape[0]):
        ox, oy = robot[b, 0], robot[b, 1]
        gx, gy = goal[b, 0], goal[b, 1]
        nx, ny, outcome = robot_move_jit(walls, b, gx, gy, ox, oy, deltas[action[b], 0], deltas[action[b], 1])
        # (2) on the goal the obstacles do not move; (3) otherwise they make their k sub-moves,
        # under "enter" around the robot's new cell
        bx, by = (nx, ny) if reading == _ENTER else (-1, -1)
        _copy_cells(previous[b], obstacles[b])  # the walkers' cells at the start of this step
        move_walkers(
            walls[b], gx, gy, bx, by, obstacles[b], submoves[b], outcome != _SUCCESS, env_speed(speed, b, k),
            trajectory[b],
        )  # fmt: skip
        if outcome == _RUNNING:
            for s in range(0, last + 1, stride):  # the sub-steps the reading checks
                for i in range(n):
                    if trajectory[b, s, i, 0] == nx and trajectory[b, s, i, 1] == ny:
                        outcome = _DYNAMIC
        robot[b, 0], robot[b, 1] = nx, ny
        t[b] += 1
        if outcome == _SUCCESS:
            out_reward[b] = rewards[_GOAL]
        elif outcome != _RUNNING:
            out_reward[b] = rewards[_COLLISION]
        else:
            d_old = (ox - gx) ** 2 + (oy - gy) ** 2  # squared distances compare exactly
            d_new = (nx - gx) ** 2 + (ny - gy) ** 2
            if d_new < d_old:
                out_reward[b] = rewards[_CLOSER]
            elif d_new > d_old:
                out_reward[b] = rewards[_FARTHER]
            else:
                out_reward[b] = rewards[_UNCHANGED]
            if t[b] >= max_steps:
                outcome = _TIMEOUT
        out_outcome[b] = outcome
        out_terminated[b] = outcome != _RUNNING and outcome != _TIMEOUT
        out_truncated[b] = outcome == _TIMEOUT
    return 0


def move_obstacles(params: Params, state: State, submoves: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
    """Apply the obstacles' sub-moves (B, K, k) in the rules' order; writes `state.obstacles`.

    Environments with `active` False keep their obstacles still. Under the "enter" collision
    reading `state.robot` (the robot's cell after its move) blocks them too. `state.previous`
    takes the cells before the move. Returns the cells
    after each sub-move, (B, k+1, K, 2), entry 0 being the cells before any obstacle moved.
    """
    batch = state.batch_size
    if active is None:
        active = np.ones(batch, dtype=bool)
    trajectory = np.empty((batch, params.speed + 1, params.n_obstacles, 2), dtype=np.int64)
    _move_kernel(
        state.walls,
        state.goal,
        state.robot,
        state.obstacles,
        state.previous,
        state.speed,
        _submoves(params, batch, submoves),
        active,
        params.collision == "enter",
        trajectory,
    )
    return trajectory


def step(params: Params, state: State, action: np.ndarray, submoves: np.ndarray) -> StepResult:
    """Advance B environments by one robot step, in place.

    action: (B,) robot actions in 0..n-1 of the action set n = `params.actions`; submoves: (B, K, k)
    obstacle sub-moves in 0..4. Every environment must be running (callers reset finished ones).
    """
    batch = state.batch_size
    n = params.actions
    action = np.ascontiguousarray(action, dtype=np.int64).reshape(batch)
    submoves = np.ascontiguousarray(submoves, dtype=np.int64).reshape(batch, params.n_obstacles, params.speed)
    reward = np.empty(batch, dtype=np.float32)
    outcome = np.empty(batch, dtype=np.int8)
    terminated = np.empty(batch, dtype=np.bool_)
    truncated = np.empty(batch, dtype=np.bool_)
    trajectory = np.empty((batch, params.speed + 1, params.n_obstacles, 2), dtype=np.int64)
    # one compiled call checks the ranges, steps and classifies the outcome: at B = 1 each extra
    # call or numpy operation costs about as much as the step itself
    refused = _step_kernel(
        state.walls,
        state.goal,
        state.robot,
        state.obstacles,
        state.previous,
        state.t,
        state.speed,
        action,
        submoves,
        DELTAS[n],
        _READING_CODES[params.collision],
        params.max_steps,
        params.reward_table,
        reward,
        outcome,
        terminated,
        truncated,
        trajectory,
    )
    if refused:  # nothing was changed; name the first bad value
        _in_range(action, _ROBOT_ACTIONS[n])
        _in_range(submoves, _SUBMOVES)
    return StepResult(reward, terminated, truncated, outcome, trajectory)


def _submoves(params: Params, batch: int, submoves) -> np.ndarray:
    submoves = np.ascontiguousarray(submoves, dtype=np.int64).reshape(batch, params.n_obstacles, params.speed)
    return _in_range(submoves, _SUBMOVES)


_ROBOT_ACTIONS = {n: ("robot action", describe_actions(n), n) for n in ACTION_SETS}
_READING_CODES = {reading: code for code, reading in enumerate(COLLISION_READINGS)}
_SUBMOVES = ("obstacle sub-move", "0 right, 1 left, 2 up, 3 down, 4 stay", len(SUBMOVE_DELTAS))


@njit(cache=True)
def _out_of_range(values, n):
    """Any value of the C-contiguous `values` outside 0..n-1 (one compiled pass, no early exit:
    on a few values it beats numpy's min and max by their call overhead, on many it vectorizes)."""
    flat = values.reshape(-1)
    lo, hi = 0, n - 1
    for i in range(flat.shape[0]):
        lo = min(lo, flat[i])
        hi = max(hi, flat[i])
    return lo < 0 or hi >= n


def _in_range(values: np.ndarray, kind: tuple[str, str, int]) -> np.ndarray:
    # the kernels index the delta tables without bounds checks: a bad value would read stray memory
    what, allowed, n = kind
    if _out_of_range(values, n):
        bad = values[(values < 0) | (values >= n)][0]
        raise ValueError(f"{what} {bad} is invalid; allowed: {allowed}")
    return values


def in_grid(params: Params, xy: np.ndarray) -> np.ndarray:
    """(...,) bool: the cells (..., 2) lie on the grid."""
    x, y = xy[..., 0], xy[..., 1]
    return (x >= 0) & (x < params.width) & (y >= 0) & (y < params.height)
