"""Playing episodes on the core: one at a time for `reset`/`act` planners, batched for `act_batch` ones.

Two loops drive the core directly (no PettingZoo on the hot path):
- `run_planner_episodes`: one episode at a time, for planners with `reset` / `act` (A*, DWA,
  oracle, random); a lean loop over `marl_nav.core`.
- `run_batched_episodes`: all episodes of a cell stepped together, for planners with
  `act_batch(obs (B, 8)) -> (B,)` (the DQN); finished environments drop out of the batch.

Minimum clearance: the Manhattan distance, in cells, from the robot's cell to the nearest dynamic
obstacle, minimized over the episode at every instant the collision rule checks (the start, and
within each step the robot's new cell against the obstacles before and after each of their k
sub-moves). It is 0 exactly when the robot met a dynamic obstacle; 1 means one was adjacent.
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from marl_nav import core
from marl_nav.policies import obstacle_policy
from marl_nav.scenario import Scenario
from marl_nav.threads import single_threaded_torch


@dataclass
class Episodes:
    """Per-episode results of one planner on a list of seeds (arrays of equal length n)."""

    seeds: np.ndarray  # (n,) int64
    outcome: np.ndarray  # (n,) int8 core.Outcome
    steps: np.ndarray  # (n,) int64 robot steps taken
    min_clearance: np.ndarray  # (n,) float64, cells (inf without dynamic obstacles, nan if not tracked)
    plan_seconds: float = 0.0  # time spent in the planner (reset + act), all episodes
    paths: list[np.ndarray] | None = None  # per episode (steps + 1, 2) robot cells, when recorded
    tracks: list[np.ndarray] | None = None  # per episode (steps * k + 1, K, 2) obstacle cells

    @staticmethod
    def concat(parts: Sequence[Episodes]) -> Episodes:
        return Episodes(
            seeds=np.concatenate([p.seeds for p in parts]),
            outcome=np.concatenate([p.outcome for p in parts]),
            steps=np.concatenate([p.steps for p in parts]),
            min_clearance=np.concatenate([p.min_clearance for p in parts]),
            plan_seconds=float(sum(p.plan_seconds for p in parts)),
        )


def _clearance(robot: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(B,) Manhattan distance from robot (B, 2) to the nearest of cells (B, ..., 2)."""
    if cells.size == 0:
        return np.full(len(robot), np.inf)
    shape = (len(robot),) + (1,) * (cells.ndim - 2) + (2,)
    dist = np.abs(cells - robot.reshape(shape)).sum(-1)
    dist = np.where(cells[..., 0] >= 0, dist, np.iinfo(np.int64).max)  # absent walkers (core.ABSENT) are nowhere
    return np.where(
        dist.reshape(len(robot), -1).min(1) == np.iinfo(np.int64).max, np.inf, dist.reshape(len(robot), -1).min(1)
    )


def _prepare(scenario: Scenario, seeds: Iterable[int]):
    """What both loops start from: params, the obstacle policy, the seeds and empty result arrays."""
    seeds = np.asarray(list(seeds), dtype=np.int64)
    outcome = np.zeros(len(seeds), dtype=np.int8)
    steps = np.zeros(len(seeds), dtype=np.int64)
    return scenario.params(), obstacle_policy(scenario.obstacle_policy), seeds, outcome, steps


def run_planner_episodes(scenario: Scenario, planner, seeds: Iterable[int], record: bool = False) -> Episodes:
    """Play one episode per seed with a `reset`/`act` planner on the core (one at a time).

    The scenario's obstacle policy drives the obstacles. With `record`, keeps each episode's
    robot path and the obstacles' cells after every sub-move (for trajectory figures and GIFs).
    """
    params, drive, seeds, outcome, steps = _prepare(scenario, seeds)
    clearance = np.zeros(len(seeds))
    paths, tracks = ([], []) if record else (None, None)
    planning = 0.0
    action = np.zeros(1, dtype=np.int64)
    clock = time.perf_counter
    for e, seed in enumerate(seeds):
        state = scenario.initial_state([int(seed)])
        start = clock()
        planner.reset(scenario, state, int(seed))
        planning += clock() - start
        nearest = _clearance(state.robot, state.obstacles)[0]
        if record:
            path, track = [state.robot[0].copy()], [state.obstacles[0].copy()]
        while True:
            robot_obs, obstacle_obs = core.observe(params, state)
            submoves = drive(obstacle_obs, state)
            start = clock()
            action[0] = planner.act(robot_obs[0], state)
            planning += clock() - start
            result = core.step(params, state, action, submoves)
            nearest = min(nearest, _clearance(state.robot, result.trajectory)[0])
            if record:
                path.append(state.robot[0].copy())
                track.extend(result.trajectory[0, 1:])
            if result.outcome[0] != core.Outcome.RUNNING:
                break
        outcome[e], steps[e], clearance[e] = result.outcome[0], state.t[0], nearest
        if record:
            paths.append(np.array(path))
            tracks.append(np.array(track))
    return Episodes(seeds, outcome, steps, clearance, planning, paths, tracks)


def run_batched_episodes(scenario: Scenario, planner, seeds: Iterable[int], clearance: bool = True) -> Episodes:
    """Play all seeds at once with a planner that has `act_batch(obs (B, 8)) -> (B,)` actions.

    Every environment starts together; each step observes, drives the obstacles and acts for the
    whole running batch in one call each, and finished environments leave the batch. Torch runs
    single-threaded meanwhile (`single_threaded_torch`). Without `clearance` the minimum
    clearance is not tracked (nan): the training's snapshot selection reads only outcomes and steps.
    """
    with single_threaded_torch():
        return _run_batched(scenario, planner, seeds, clearance)


def _run_batched(scenario: Scenario, planner, seeds: Iterable[int], track_clearance: bool = True) -> Episodes:
    params, drive, seeds, outcome, steps = _prepare(scenario, seeds)
    n = len(seeds)
    state = scenario.initial_state(seeds)
    if n and hasattr(planner, "reset"):  # a batched planner checks the scenario there (the DQN: its action count)
        planner.reset(scenario, state, int(seeds[0]))
    clearance = _clearance(state.robot, state.obstacles) if track_clearance else np.full(n, np.nan)
    alive = np.arange(n)
    planning = 0.0
    while alive.size:
        robot_obs, obstacle_obs = core.observe(params, state)
        submoves = drive(obstacle_obs, state)
        start = time.perf_counter()
        actions = np.asarray(planner.act_batch(robot_obs), dtype=np.int64).reshape(-1)
        planning += time.perf_counter() - start
        result = core.step(params, state, actions, submoves)
        if track_clearance:
            clearance[alive] = np.minimum(clearance[alive], _clearance(state.robot, result.trajectory))
        done = result.outcome != core.Outcome.RUNNING
        if done.any():
            outcome[alive[done]] = result.outcome[done]
            steps[alive[done]] = state.t[done]
            alive = alive[~done]
            state = state.index(~done)
    return Episodes(seeds, outcome, steps, clearance, planning)


def run_episodes(scenario: Scenario, planner, seeds: Iterable[int]) -> Episodes:
    """Batched when the planner can act on a batch, else one episode at a time."""
    if hasattr(planner, "act_batch"):
        return run_batched_episodes(scenario, planner, seeds)
    return run_planner_episodes(scenario, planner, seeds)
