"""The hindsight-optimal oracle: the fewest-step collision-free path given the seed's future.

The scripted obstacle behaviours draw their randomness from (episode key, t) and ignore the robot,
so an episode's obstacle trajectories are fixed by its seed whatever the robot does. The oracle
replays them with the core (`core.observe` + the scenario's obstacle policy + `core.move_obstacles`,
t = 0 .. max_steps - 1) and records, per robot step t, every cell an obstacle occupies after any
sub-step 0..k: `occupied[t]`, a (W, H) bool layer. Under the core's rules the robot, at cell c
before step t, may move to a 4-neighbour c' that is on the grid and not a wall; if c' is the goal
the episode succeeds at once (obstacles do not move, they never enter the goal); otherwise it
survives iff `occupied[t][c']` is False. So the cells the robot can stand on after t steps are

    alive[0] = {start},   alive[t+1] = neighbours(alive[t]) & ~walls & ~occupied[t],

a vectorized sweep over time layers, and the fewest steps to success is the first t + 1 at which
neighbours(alive[t]) holds the goal. If no such t < max_steps exists the sweep is the proof that
no policy succeeds on this seed; the oracle then follows a longest-surviving path (a timeout if
some cell stays alive to max_steps, else the latest possible collision).

Success of the oracle bounds every planner's success from above on the same seed, and its step
count bounds theirs from below. Robot-dependent obstacle behaviours (`chase`, learned ones) are
refused: their future depends on the robot and is no fixed trajectory.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marl_nav import core
from marl_nav.policies.obstacles import RandomWalk, Stationary, obstacle_policy
from marl_nav.policies.planner import Planner
from marl_nav.policies.reach import advance, move_table

# Behaviours whose sub-moves are functions of (episode key, t, own position) only.
ROBOT_INDEPENDENT = (RandomWalk, Stationary)
# Collision readings under which the robot never affects the obstacles ("enter" lets it block them).
SEED_FIXED_READINGS = ("swept", "end")


@dataclass
class Solution:
    """What the oracle found for one seed."""

    steps: int | None  # fewest steps to the goal, None when no path exists within max_steps
    actions: list[int]  # the optimal path's actions, or a longest-surviving path's when steps is None
    path: list[tuple[int, int]]  # robot cells, start first (len(actions) + 1); a collision ends on the cell hit
    outcome: core.Outcome  # what replaying `actions` ends in: SUCCESS, TIMEOUT or COLLISION_DYNAMIC
    obstacles: np.ndarray | None = None  # (len(actions), K, 2) obstacle cells before each of those steps


def robot_independent_policy(scenario, planner: str = "oracle", policy=None):
    """The scenario's obstacle policy (or `policy`), refused with a one-line error when it depends on the robot."""
    policy = obstacle_policy(policy or scenario.obstacle_policy)
    if not isinstance(policy, ROBOT_INDEPENDENT):
        allowed = ", ".join(sorted(cls.name for cls in ROBOT_INDEPENDENT))
        raise ValueError(
            f"{planner}: obstacle policy {getattr(policy, 'name', policy)!r} depends on the robot, so the "
            f"walkers' future is no function of the seed and their cells; allowed: {allowed}"
        )
    return policy


def seed_fixed_reading(scenario, planner: str = "oracle") -> None:
    """A one-line error when the scenario's collision reading lets the robot change the walkers' future."""
    if scenario.collision not in SEED_FIXED_READINGS:
        raise ValueError(
            f"{planner}: collision reading {scenario.collision!r} lets the robot block the obstacles, so the seed "
            f"fixes no obstacle trajectory; allowed: {', '.join(SEED_FIXED_READINGS)}"
        )


def checked_cells(params, trajectory: np.ndarray) -> np.ndarray:
    """(B, J, K, 2): the walker cells of a step's trajectory (B, k+1, K, 2) at the sub-steps the
    scenario's collision reading checks: all k+1 ("swept") or 0 and k ("end")."""
    if params.collision == "swept":
        return trajectory
    return np.ascontiguousarray(trajectory[:, [0, params.speed]])


def solve_all(scenario, seeds, obstacle_policy_=None, chunk: int = 512) -> list[Solution]:
    """The oracle's solution for each seed: batched sweeps over time layers, `chunk` seeds at a time.

    The obstacles are advanced with the core one robot step at a time, for the whole batch, and
    only as long as some seed is still unsolved (so a 28-step optimum costs 28 layers, not
    max_steps). `obstacle_policy_` overrides the scenario's obstacle policy. Memory: about
    chunk * (max_steps + 1) * W * H bytes (50 MB at the defaults on 15 x 15).
    """
    from marl_nav.scenario import load_scenario

    scenario = load_scenario(scenario)
    seed_fixed_reading(scenario)
    policy = robot_independent_policy(scenario, policy=obstacle_policy_)
    seeds = np.atleast_1d(np.asarray(seeds, dtype=np.int64))
    if chunk < 1:
        raise ValueError(f"oracle: chunk must be >= 1, got {chunk!r}")
    return [s for i in range(0, len(seeds), chunk) for s in _solve_batch(scenario, policy, seeds[i : i + chunk])]


def _solve_batch(scenario, policy, seeds: np.ndarray) -> list[Solution]:
    params = scenario.params()
    initial = scenario.initial_state(seeds)
    sim = initial.copy()
    tracks = [initial.obstacles.copy()]  # obstacle cells at t = 0, 1, ... (what each step starts from)
    batch, horizon = len(seeds), params.max_steps
    rows = np.arange(batch)
    _, width, height = initial.walls.shape
    tables = move_table(initial.walls, params.actions)  # (B, A, W * H), the core's move rule
    goals = initial.goal[:, 0] * height + initial.goal[:, 1]
    alive = [np.zeros((batch, width * height), dtype=np.uint16)]  # per layer, one bit: "can stand here"
    alive[0][rows, initial.robot[:, 0] * height + initial.robot[:, 1]] = 1
    pending = np.ones(batch, dtype=np.uint16)  # seeds neither solved nor dead
    reached = np.zeros(batch, dtype=np.uint16)
    steps = np.full(batch, -1, dtype=np.int64)  # fewest steps to the goal, -1 while unknown / none
    last = np.zeros(batch, dtype=np.int64)  # latest layer with a live cell
    for t in range(horizon):
        _, obstacle_obs = core.observe(params, sim)
        trajectory = core.move_obstacles(params, sim, policy(obstacle_obs), active=pending > 0)  # (B, k+1, K, 2)
        sim.t += 1  # the noise of the next step is indexed by the next t, as in core.step
        tracks.append(sim.obstacles.copy())
        # every cell an obstacle holds at a sub-step of step t the collision reading checks
        alive.append(np.empty_like(alive[0]))
        cells = checked_cells(params, trajectory)
        running = advance(alive[t], tables, goals, rows, height, cells, False, pending, alive[t + 1], reached)
        steps[reached > 0] = t + 1  # entering the goal ends the step before the obstacles move
        last[pending > 0] = t + 1
        if not running:
            break
    tracks = np.stack(tracks)  # (T', B, K, 2)
    layers = np.stack(alive).reshape(len(alive), batch, width, height) > 0
    solutions = []
    for b in rows:
        goal = (int(initial.goal[b, 0]), int(initial.goal[b, 1]))
        solution = _solution(layers[:, b], tables[b], params, initial.walls[b], goal, steps[b], last[b], horizon)
        solution.obstacles = tracks[: len(solution.actions), b]
        solutions.append(solution)
    return solutions


def _solution(
    alive: np.ndarray, table: np.ndarray, params, walls: np.ndarray, goal, steps: int, last: int, horizon: int
) -> Solution:
    """Read one seed's path off its alive layers (T'+1, W, H), T' <= horizon (max_steps) the layers
    swept; `table` (A, W * H) is its move table."""
    deltas = core.action_deltas(params.actions)
    if steps > 0:
        cells = _backtrack(alive, table, deltas, steps - 1, goal)
        return Solution(int(steps), _actions(cells, deltas), cells, core.Outcome.SUCCESS)
    end = tuple(int(v) for v in np.argwhere(alive[last])[0])
    cells = _backtrack(alive, table, deltas, last - 1, end) if last > 0 else [end]
    outcome = core.Outcome.TIMEOUT if last == horizon else core.Outcome.COLLISION_DYNAMIC
    if outcome == core.Outcome.COLLISION_DYNAMIC:
        # every action from the last live cell collides; prefer a legal move (it meets an obstacle)
        x, y = cells[-1]
        legal = np.flatnonzero(table[:, x * alive.shape[2] + y] >= 0)
        action = int(legal[0]) if len(legal) else 0
        if not len(legal):  # walled in: the core keeps the robot in place and ends in a static or off-grid collision
            outcome = core.robot_move(params, walls, goal, (x, y), action)[1]
        cells.append((x + int(deltas[action, 0]), y + int(deltas[action, 1])))
    return Solution(None, _actions(cells, deltas), cells, outcome)


def _backtrack(alive: np.ndarray, table: np.ndarray, deltas: np.ndarray, t: int, end) -> list[tuple[int, int]]:
    """Cells from the start to `end`, where `end` is one move from alive[t] (a step t -> t + 1)."""
    width, height = alive.shape[1:]
    cells = [tuple(end)]
    for s in range(t, -1, -1):
        x, y = cells[-1]
        for a, (dx, dy) in enumerate(deltas):  # a predecessor: a live cell at layer s whose action a leads here
            px, py = x - int(dx), y - int(dy)
            on_grid = 0 <= px < width and 0 <= py < height
            if on_grid and alive[s, px, py] and table[a, px * height + py] == x * height + y:
                cells.append((px, py))
                break
        else:  # pragma: no cover - alive layers are built from moves, so one always exists
            raise AssertionError("oracle: broken reachability layers")
    return cells[::-1]


def _actions(cells: list[tuple[int, int]], deltas: np.ndarray) -> list[int]:
    index = {tuple(int(v) for v in d): a for a, d in enumerate(deltas)}
    return [index[(b[0] - a[0], b[1] - a[1])] for a, b in zip(cells, cells[1:], strict=False)]


def solve(scenario, seed: int, obstacle_policy_=None) -> tuple[int | None, list[tuple[int, int]]]:
    """(fewest steps to the goal or None if no collision-free path exists within max_steps, path cells).

    `scenario` is a loaded `marl_nav.Scenario` (or a name/path, loaded with the defaults). The path
    is the optimal one when steps is not None, else a longest-surviving one.
    """
    solution = solve_all(scenario, [seed], obstacle_policy_)[0]
    return solution.steps, solution.path


class OraclePlanner(Planner):
    """Replays the hindsight-optimal path of the episode's seed (senses the seed, nothing else)."""

    name = "oracle"

    def __init__(self):
        self.solution: Solution | None = None

    def reset(self, scenario, state, seed: int) -> None:
        self.solution = solve_all(scenario, [seed])[0]
        if tuple(self.solution.path[0]) != tuple(int(v) for v in state.robot[0]):
            raise ValueError("oracle: the episode's start differs from the scenario's for this seed")
        self.t = 0

    def act(self, observation, state) -> int:
        if self.t >= len(self.solution.actions):
            raise RuntimeError("oracle: asked to act past the end of its path; was reset() called for this episode?")
        if not np.array_equal(state.obstacles[0], self.solution.obstacles[self.t]):
            # e.g. an env built with another obstacle_policy than the scenario's: the plan is void
            raise RuntimeError(
                f"oracle: at step {self.t} the obstacles are not where the solved episode has them; "
                "the env's obstacle policy must be the scenario's (see docs/baselines.md)"
            )
        action = self.solution.actions[self.t]
        self.t += 1
        return action
