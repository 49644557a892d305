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

**Sensing radius.** With `radius=R` (`--planner-arg hindsight:radius=3`) it senses only the
walkers within the (2R+1) x (2R+1) window around the robot (Chebyshev distance <= R, the local
observation's window). With `unseen="absent"` (the default) the others are left out of every
sampled future, as if there were none; with `unseen="uniform"` each sampled future places each of
them on a cell drawn uniformly from the free cells outside the window (not a wall, not the goal,
which walkers never enter): it knows how many walkers there are, not where the unseen ones are.
It still knows the static map and the walkers' law of motion. These are the references for a
navigator that sees walkers only in that window (docs/results.md, the speed targets).

It plays every action set (`actions` 4, 5, 8, 9: the candidates are the set's actions, moved by
the core's move rule, wait and the no-corner-cutting rule included) and the collision readings
"swept" and "end" (the sweep checks the sub-steps the reading checks). Refused with a one-line
error: the "enter" reading, under which the robot's cell blocks the walkers, so their futures
depend on the robot's whole path (a sweep would have to carry the walkers' cells per robot path),
and obstacle behaviours that depend on the robot (`chase`, learned ones), as for the oracle.
It uses from the core state: the static map, the goal, its own cell, every walker's cell and t.

**Speed.** For the scripted behaviours `random_walk` and `stationary` the whole step (M futures,
up to H layers each) runs as one compiled call (`_futures_kernel`) built from the same rules
(`core.dynamics.move_walkers`, `core.rng.noise_entry`, `obstacles.walk_move`,
`reach.advance_listed`: `advance_one` over a list of the alive cells) and skips the walkers' LiDAR, which those behaviours do not read; any other
robot-independent behaviour takes the batched path through `core.observe`, its own `__call__`
and `core.move_obstacles` (`_sweep`). Both give the same tallies
(tests/test_hindsight_compiled.py).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from marl_nav import core
from marl_nav.core.dynamics import env_speed, move_walkers
from marl_nav.core.rng import noise_entry
from marl_nav.policies.obstacles import RandomWalk, Stationary, walk_move
from marl_nav.policies.oracle import checked_cells, robot_independent_policy, seed_fixed_reading
from marl_nav.policies.planner import Planner
from marl_nav.policies.reach import RobotMoves, advance, advance_listed

_SALT = 0x48494E44  # the planner's own stream: default_rng([episode seed, _SALT])
UNSEEN = ("absent", "uniform")


@dataclass(frozen=True)
class HindsightConfig:
    """Settings of the hindsight planner."""

    samples: int = 64  # M sampled futures of the walkers per step
    slack: int | None = 24  # horizon cap: H = min(max_steps - t, d + slack); None: no cap
    radius: int | None = None  # walkers sensed: within this Chebyshev distance of the robot; None: all
    unseen: str = "absent"  # with a radius, the walkers not sensed: "absent", or "uniform" outside the window

    def __post_init__(self):
        if self.unseen not in UNSEEN:
            raise ValueError(f"hindsight: unseen must be one of {', '.join(UNSEEN)}, got {self.unseen!r}")
        if self.radius is not None and not (
            isinstance(self.radius, int) and not isinstance(self.radius, bool) and self.radius >= 1
        ):
            raise ValueError(f"hindsight: radius must be an integer >= 1 or None, got {self.radius!r}")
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
    futures: int  # M


class HindsightPlanner(Planner):
    """Each step: sample M walker futures, sweep each, take the action that reaches the goal in most."""

    name = "hindsight"

    def __init__(self, samples: int = 64, slack: int | None = 24, radius: int | None = None, unseen: str = "absent"):
        self.config = HindsightConfig(samples=samples, slack=slack, radius=radius, unseen=unseen)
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

    def far(self, state) -> np.ndarray:
        """(K,) bool: the walkers on the grid that the planner does not sense (none without `radius`)."""
        walkers = state.obstacles[0]
        if self.config.radius is None:
            return np.zeros(len(walkers), dtype=bool)
        return (walkers[:, 0] >= 0) & (np.abs(walkers - state.robot[0]).max(axis=1) > self.config.radius)

    def future_walkers(self, state, m: int) -> np.ndarray:
        """(M, K, 2) int64: the walkers' cells each sampled future starts from. The sensed ones as
        they are; with `unseen="uniform"` each unsensed one on a free cell outside the window,
        drawn per future from the planner's stream; else parked at `core.ABSENT`."""
        far = self.far(state)
        starts = np.repeat(state.obstacles[:1], m, axis=0)
        if not far.any():
            return starts
        if self.config.unseen == "uniform":
            r, (rx, ry), (gx, gy) = self.config.radius, state.robot[0], state.goal[0]
            xs, ys = np.nonzero(~state.walls[0])
            outside = (np.maximum(np.abs(xs - rx), np.abs(ys - ry)) > r) & ~((xs == gx) & (ys == gy))
            if outside.any():
                cells = np.stack([xs[outside], ys[outside]], axis=1)
                starts[:, far] = cells[self.rng.integers(0, len(cells), size=(m, int(far.sum())))]
                return starts
        starts[:, far] = core.ABSENT  # "absent", or no free cell outside the window
        return starts

    def act(self, observation, state) -> int:
        m, n_actions = self.config.samples, self.tables.shape[1]
        horizon = self.horizon(state)
        keys = self.rng.integers(0, 2**64, size=m, dtype=np.uint64)  # each future's own noise
        starts = self.future_walkers(state, m)
        if type(self.policy) in _COMPILED:
            wins, steps, survived = self._sweep_compiled(state, keys, horizon, starts)
        else:
            wins, steps, survived = self._sweep(state, keys, horizon, starts)
        self.last_scores = Scores(wins, steps, survived, horizon, m)
        return int(max(range(n_actions), key=lambda a: (wins[a], -steps[a], survived[a], -a)))

    def _sweep_compiled(self, state, keys: np.ndarray, horizon: int, starts: np.ndarray):
        """`_sweep` in one compiled call, for the scripted behaviours it knows (`_COMPILED`): the
        same rules (`core.dynamics.move_walkers`, `core.rng.noise_entry`, `walk_move`,
        `reach.advance_listed`), future by future, without building the walkers' observations."""
        n_actions = self.tables.shape[1]
        k = self.params.speed
        instants = np.arange(k + 1) if self.params.collision == "swept" else np.array([0, k])
        wins = np.zeros(n_actions, dtype=np.int64)
        steps = np.zeros(n_actions, dtype=np.int64)
        survived = np.full(n_actions, horizon * len(keys), dtype=np.int64)
        _futures_kernel(
            state.walls[0], state.goal[0, 0], state.goal[0, 1], starts, keys, int(state.t[0]),
            int(env_speed(state.speed, 0, k)), k, _COMPILED[type(self.policy)], instants, self.tables[0],
            int(self.goals[0]), self.height, self.moves.flat(state.robot[0]), horizon, wins, steps, survived,
        )  # fmt: skip
        return wins, steps, survived

    def _sweep(self, state, keys: np.ndarray, horizon: int, starts: np.ndarray):
        """(wins, steps, survived) per action over the futures of `keys` (walkers from `starts`,
        (M, K, 2), `future_walkers`), with the core's batched calls and the obstacle policy's own
        `__call__` (any robot-independent behaviour)."""
        m, (n_actions, cells) = len(keys), self.tables.shape[1:]
        futures = state.index(np.zeros(m, dtype=np.int64))  # M copies of the state ...
        futures.key[:] = keys  # ... each with its own noise
        moved = (starts != state.obstacles[:1]).any(-1)  # the unsensed walkers `future_walkers` moved
        futures.obstacles[:] = starts
        futures.previous[moved] = starts[moved]  # the sensed ones keep where they were last step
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
        return wins, steps, survived


_COMPILED = {RandomWalk: 0, Stationary: 1}  # behaviours `_futures_kernel` draws itself (exact types)


@njit(cache=True)
def _futures_kernel(
    walls, gx, gy, obstacles, keys, t0, speed, k, behaviour, instants, table, goal, height, start, horizon,
    wins, steps, survived,
):  # fmt: skip
    """`HindsightPlanner._sweep` for RandomWalk (behaviour 0) or Stationary (1), one future after
    the other. Per future and layer: the walkers' sub-moves from the future's noise (what
    `core.observe` gives the behaviour), `move_walkers`, then `advance_listed` on the checked
    `instants` of the trajectory; a future stops once none of its bits is pending (the batched
    sweep stops when none of all futures' is: the later layers change no tally). Adds to wins,
    steps and subtracts from survived, (A,) each."""
    n_actions, cells = table.shape
    n = obstacles.shape[1]  # obstacles: (M, K, 2), the walkers' cells each future starts from
    everything = (1 << n_actions) - 1
    present = 0  # walkers on the grid (the noise lanes; absent ones never move)
    for i in range(n):
        if obstacles[0, i, 0] >= 0:
            present += 1
    pos = np.empty((n, 2), dtype=np.int64)
    submoves = np.full((n, k), 4, dtype=np.int64)  # Stationary: always stay
    trajectory = np.empty((k + 1, n, 2), dtype=np.int64)
    alive = np.zeros(cells, dtype=np.uint16)  # all 0 between futures: advance_listed clears what it read
    nxt = np.zeros(cells, dtype=np.uint16)
    listed = np.empty(cells, dtype=np.int64)
    touched = np.empty(cells, dtype=np.int64)
    occupied = np.zeros(cells, dtype=np.bool_)
    for f in range(keys.shape[0]):
        for i in range(n):
            pos[i, 0], pos[i, 1] = obstacles[f, i, 0], obstacles[f, i, 1]
        alive[start] = everything
        listed[0], count = start, 1
        pending = np.int64(everything)
        for layer in range(horizon):
            if behaviour == 0:
                for i in range(n):
                    for j in range(k):
                        submoves[i, j] = walk_move(noise_entry(keys[f], t0 + layer, present, speed, i, j))
            move_walkers(walls, gx, gy, -1, -1, pos, submoves, True, speed, trajectory)
            before = pending
            hit, pending, count = advance_listed(
                alive, listed, count, nxt, touched, table, goal, height, trajectory, instants, layer == 0, pending,
                occupied,
            )  # fmt: skip
            dead = before & ~hit & ~pending
            for a in range(n_actions):
                if (hit >> a) & 1:
                    wins[a] += 1
                    steps[a] += layer + 1
                if (dead >> a) & 1:
                    survived[a] -= horizon - layer  # died on step layer + 1: survived `layer` steps
            alive, nxt = nxt, alive
            listed, touched = touched, listed
            if pending == 0:
                break
        for r in range(count):  # a future ended with cells alive: clear them for the next one
            alive[listed[r]] = 0
