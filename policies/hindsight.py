"""The `hindsight` planner: the full-information causal reference.

It senses every walker's cell and knows the obstacle policy's model (the scenario's scripted
behaviour, e.g. `random_walk`: each sub-move uniform over right, left, up, down, a blocked move
stays), but not the seed's future: the noise the walkers will actually draw. Each step it plans by
hindsight optimization (Chong, Givan and Chang 2000; Yoon et al. 2008): it

1. samples M futures of the walkers from their current cells (M = `samples`, default 64): M copies
   of the state whose episode keys come from the planner's own random stream (seeded from the
   episode seed, so an episode replays exactly), advanced with the core's rules
   (`core.observe` -> the obstacle policy -> `core.move_obstacles`: sub-moves, index order,
   blocking) for up to H steps;
2. in each future, runs the oracle's time-layer reachability sweep (`marl_nav.policies.reach`)
   after each of its candidate actions; one sweep carries, per cell, a bitmask of the first
   actions after which the robot can stand there, so every action costs one sweep per future;
3. takes the action after which the goal is reachable within H steps in the most futures;
   ties: the fewest steps to the goal summed over those futures, then the most steps survived
   summed over all futures (this decides when no action reaches the goal in any future), then
   the action order.

In each sampled future the sweep knows that future whole: it is the oracle of that future. The
score therefore over-estimates how often an action succeeds (the robot will not know which future
comes), but it is causal: the real future is never used, and the plan is redone every step.

**Horizon cap.** H = min(max_steps - t, d + `slack`), with d the static shortest path from the
robot to the goal (robot moves on the static map) and t the steps taken. A future in which the
goal can only be reached by a detour longer than `slack` extra steps counts as a failure; with
`slack=None`, H = max_steps - t (no cap). The sweep of a future ends as soon as each of its
actions has reached the goal or died, so the cap only bounds the rare futures in which some
action survives without reaching the goal (docs/baselines.md measures its effect).

It plays every action set (`actions` 4, 5, 8, 9: the candidates are the set's actions, moved by
the core's move rule, wait and the no-corner-cutting rule included) and the collision readings
"swept" and "end" (the sweep checks the sub-steps the reading checks). Refused with a one-line
error: the "enter" reading, under which the robot's cell blocks the walkers, so their futures
depend on the robot's whole path (a sweep would have to carry the walkers' cells per robot path),
and obstacle behaviours that depend on the robot (`chase`, learned ones), as for the oracle.
It uses from the core state: the static map, the goal, its own cell, every walker's cell and t.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from marl_nav import core
from marl_nav.policies.oracle import checked_cells, robot_independent_policy, seed_fixed_reading
from marl_nav.policies.planner import Planner
from marl_nav.policies.reach import RobotMoves, advance

_SALT = 0x48494E44  # the planner's own stream: default_rng([episode seed, _SALT])


@dataclass(frozen=True)
class HindsightConfig:
    """Settings of the hindsight planner."""

    samples: int = 64  # M sampled futures of the walkers per step
    slack: int | None = 24  # horizon cap: H = min(max_steps - t, d + slack); None: no cap

    def __post_init__(self):
        if not (isinstance(self.samples, int) and self.samples >= 1):
            raise ValueError(f"hindsight: samples must be an integer >= 1, got {self.samples!r}")
        if self.slack is not None and not (isinstance(self.slack, int) and self.slack >= 0):
            raise ValueError(f"hindsight: slack must be an integer >= 0 or None, got {self.slack!r}")


@dataclass
class Scores:
    """The last step's tallies per action (for inspection and tests), over the M futures."""

    wins: np.ndarray  # (A,) futures in which the goal was reached within H after this action
    steps: np.ndarray  # (A,) steps to the goal, summed over those futures
    survived: np.ndarray  # (A,) steps survived, summed over all futures (H when not dead)
    horizon: int  # H


class HindsightPlanner(Planner):
    """Each step: sample M walker futures, sweep each, take the action that reaches the goal in most."""

    name = "hindsight"

    def __init__(self, samples: int = 64, slack: int | None = 24):
        self.config = HindsightConfig(samples=samples, slack=slack)
        self.last_scores: Scores | None = None

    def reset(self, scenario, state, seed: int) -> None:
        seed_fixed_reading(scenario, "hindsight")
        self.policy = robot_independent_policy(scenario, "hindsight")
        self.params = scenario.params()
        self.moves = RobotMoves.on(state.walls[0], scenario.actions)
        self.height = self.moves.height
        self.tables = self.moves.table[None]  # (1, A, W * H): every future plays on the one map
        self.goals = np.array([self.moves.flat(state.goal[0])], dtype=np.int64)
        self.distance = self.moves.distances(state.goal[0])
        self.rng = np.random.default_rng([int(seed), _SALT])
        self.last_scores = None

    def horizon(self, state) -> int:
        """H for the robot's current cell and step (module docstring, horizon cap)."""
        remaining = self.params.max_steps - int(state.t[0])
        d = int(self.distance[state.robot[0, 0], state.robot[0, 1]])
        if self.config.slack is None or d < 0:
            return remaining
        return max(1, min(remaining, d + self.config.slack))

    def act(self, observation, state) -> int:
        m, (n_actions, cells) = self.config.samples, self.tables.shape[1:]
        horizon = self.horizon(state)
        futures = state.index(np.zeros(m, dtype=np.int64))  # M copies of the state ...
        futures.key[:] = self.rng.integers(0, 2**64, size=m, dtype=np.uint64)  # ... each with its own noise
        everything = (1 << n_actions) - 1
        alive = np.zeros((m, cells), dtype=np.uint16)
        alive[:, state.robot[0, 0] * self.height + state.robot[0, 1]] = everything
        nxt = np.empty_like(alive)
        pending = np.full(m, everything, dtype=np.uint16)
        reached = np.zeros(m, dtype=np.uint16)
        layout = np.zeros(m, dtype=np.int64)
        bit = np.arange(n_actions, dtype=np.uint16)
        wins = np.zeros(n_actions, dtype=np.int64)
        steps = np.zeros(n_actions, dtype=np.int64)
        survived = np.full(n_actions, horizon * m, dtype=np.int64)
        for layer in range(horizon):
            before = pending.copy()
            _, obstacle_obs = core.observe(self.params, futures)
            trajectory = core.move_obstacles(self.params, futures, self.policy(obstacle_obs), active=before > 0)
            futures.t += 1
            checked = checked_cells(self.params, trajectory)  # the sub-steps the collision reading checks
            running = advance(
                alive, self.tables, self.goals, layout, self.height, checked, layer == 0, pending, nxt, reached
            )
            hits = ((reached[:, None] >> bit) & 1).sum(0, dtype=np.int64)
            dead = (((before & ~reached & ~pending)[:, None] >> bit) & 1).sum(0, dtype=np.int64)
            wins += hits
            steps += (layer + 1) * hits
            survived -= (horizon - layer) * dead  # died on step layer + 1: survived `layer` steps
            alive, nxt = nxt, alive
            if not running:
                break
        self.last_scores = Scores(wins, steps, survived, horizon)
        return int(max(range(n_actions), key=lambda a: (wins[a], -steps[a], survived[a], -a)))
