"""What learned obstacles learn for: objectives, each a reward of one step, registered by name.

An objective maps a `Transition` (one robot step of B environments: the cells before and after,
the obstacles' trajectory through their sub-moves, the outcome) to the obstacles' rewards,
(B, K) float32, one per obstacle (a team objective gives every obstacle the same value). The
obstacles' learning environments (`marl_nav.obstacle_env`, `marl_nav.rl.ObstacleEnv`) call it
after every step; the rules of the step itself are the core's and do not change.

| name | reward of obstacle i for one step | observes |
|---|---|---|
| `adversary` | team: `hit` (1.0) if the step ends in a dynamic collision, plus `closer` (0.1) per cell the walkers' mean Manhattan distance to the robot shrank | its observation |
| `yield` | own: `progress` (0.1) per cell its Manhattan distance to its waypoint shrank, `near` (-1.0) if it came within distance 1 of the robot's new cell at any sub-step | its observation and its waypoint offset |

Waypoints are the core's (`marl_nav.core.waypoints`: a new random free cell every 20 robot steps,
drawn from the episode key, so a seed fixes them). An objective with `observes_waypoint` appends
the waypoint offset ((wx - x) / W, (wy - y) / H) to each obstacle's observation in the learning
environments, after the core's 8 + k values; a policy trained on it reads it wherever it runs.

Adding an objective is a function and one decorator:

```python
import numpy as np

from marl_nav import core
from marl_nav.objectives import Transition, register


@register("blocker")
def blocker(tr: Transition) -> np.ndarray:
    \"\"\"Team reward 1 when the robot times out.\"\"\"
    return tr.team(tr.outcome == core.Outcome.TIMEOUT)
```
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from marl_nav import core
from marl_nav.core.waypoints import waypoint_cells


@dataclass
class Transition:
    """One robot step of B environments, as an objective sees it (every array has the batch axis first)."""

    params: core.Params
    walls: np.ndarray  # (B, W, H) bool
    goal: np.ndarray  # (B, 2) int64
    key: np.ndarray  # (B,) uint64, the episode keys
    t: np.ndarray  # (B,) int64, the step's index (state.t before it)
    robot_before: np.ndarray  # (B, 2) int64
    robot: np.ndarray  # (B, 2) int64, after the step
    obstacles_before: np.ndarray  # (B, K, 2) int64
    obstacles: np.ndarray  # (B, K, 2) int64, after the step
    trajectory: np.ndarray  # (B, k+1, K, 2) int64, the obstacles' cells after sub-moves 0..k
    outcome: np.ndarray  # (B,) int8, a core.Outcome per environment

    @staticmethod
    def snapshot(state: core.State) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What a transition needs from before the step: copies of the robot, obstacles and t."""
        return state.robot.copy(), state.obstacles.copy(), state.t.copy()

    @classmethod
    def of(cls, params: core.Params, before, state: core.State, result: core.StepResult) -> Transition:
        """The transition from `before` (a `snapshot` taken before `core.step`) to `state` after it."""
        robot_before, obstacles_before, t = before
        return cls(
            params, state.walls, state.goal, state.key, t, robot_before, state.robot.copy(), obstacles_before,
            state.obstacles.copy(), result.trajectory, result.outcome,
        )  # fmt: skip

    @property
    def shape(self) -> tuple[int, int]:
        """(B, K): the shape of the rewards."""
        return self.obstacles.shape[:2]

    def team(self, values) -> np.ndarray:
        """(B,) values, one per environment, given to every obstacle: (B, K) float32."""
        values = np.asarray(values, dtype=np.float32).reshape(-1, 1)
        return np.ascontiguousarray(np.broadcast_to(values, self.shape))

    def waypoints(self) -> np.ndarray:
        """(B, K, 2): the obstacles' waypoints during this step (`core.waypoints` at its t)."""
        return waypoint_cells(self.walls, self.goal, self.key, self.t, self.obstacles.shape[1])


def manhattan(cells: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """|dx| + |dy| between cells (..., 2) and targets broadcast against them (..., 2)."""
    return np.abs(cells - targets).sum(-1)


@dataclass(frozen=True)
class Objective:
    """A registered objective: its reward function and what its obstacles observe."""

    name: str
    reward: Callable[[Transition], np.ndarray]  # Transition -> (B, K) float32
    observes_waypoint: bool = False  # the obstacles' observation ends with their waypoint offset

    @property
    def extra_obs_dim(self) -> int:
        """Values appended to the core's 8 + k of each obstacle observation."""
        return 2 if self.observes_waypoint else 0

    def extra_observation(self, state: core.State) -> np.ndarray:
        """(B, K, extra_obs_dim) float32, appended to `core.observe`'s obstacle observations."""
        if self.observes_waypoint:
            return core.waypoint_offsets(state)
        return np.zeros((*state.obstacles.shape[:2], 0), dtype=np.float32)

    def __call__(self, tr: Transition) -> np.ndarray:
        rewards = np.asarray(self.reward(tr), dtype=np.float32)
        if rewards.shape != tr.shape:
            raise ValueError(f"objective {self.name!r} returned rewards of shape {rewards.shape}; expected {tr.shape}")
        return rewards


OBJECTIVES: dict[str, Objective] = {}


def register(name: str, observes_waypoint: bool = False):
    """Decorator: register `fn(tr: Transition) -> (B, K) rewards` as objective `name`."""

    def add(fn: Callable[[Transition], np.ndarray]):
        OBJECTIVES[name] = Objective(name, fn, observes_waypoint)
        return fn

    return add


def objective(name: str | Objective) -> Objective:
    """A registered objective by name (or the given one); an unknown name is a one-line ValueError."""
    if isinstance(name, Objective):
        return name
    try:
        return OBJECTIVES[name]
    except KeyError:
        raise ValueError(f"unknown objective {name!r}; allowed: {', '.join(sorted(OBJECTIVES))}") from None


@register("adversary")
def adversary(tr: Transition, hit: float = 1.0, closer: float = 0.1) -> np.ndarray:
    """Team reward: `hit` when the step ends in a dynamic collision (the robot met a walker), plus
    `closer` per cell by which the walkers' mean Manhattan distance to the robot shrank in the step
    (before: the cells before the step; after: the final cells)."""
    before = manhattan(tr.obstacles_before, tr.robot_before[:, None]).mean(-1)
    after = manhattan(tr.obstacles, tr.robot[:, None]).mean(-1)
    collided = tr.outcome == core.Outcome.COLLISION_DYNAMIC
    return tr.team(hit * collided + closer * (before - after))


@register("yield", observes_waypoint=True)
def yield_way(tr: Transition, progress: float = 0.1, near: float = -1.0) -> np.ndarray:
    """Own reward of each walker: `progress` per cell by which its Manhattan distance to its
    waypoint shrank in the step, plus `near` if at any sub-step 0..k it stood within Manhattan
    distance 1 of the robot's new cell (the cells the collision rule checks, and their neighbours)."""
    goal = tr.waypoints()  # (B, K, 2), held through the step
    gained = manhattan(tr.obstacles_before, goal) - manhattan(tr.obstacles, goal)
    closest = manhattan(tr.trajectory, tr.robot[:, None, None]).min(1)  # (B, K) over sub-steps
    return progress * gained + near * (closest <= 1)
