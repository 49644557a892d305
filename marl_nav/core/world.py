"""The explicit, batched state of a set of environments and the constants they share."""

from dataclasses import dataclass, field, fields

import numpy as np
from numba import njit

from marl_nav.core.constants import ACTION_SETS, COLLISION_READINGS, OBSERVATIONS
from marl_nav.core.moves import goal_distances


@dataclass(frozen=True)
class Rewards:
    """Reward table (paper eq. 3); every value comes from the scenario file."""

    goal: float = 10.0  # the robot reached the goal
    collision: float = -5.0  # static obstacle, dynamic obstacle or off the grid
    closer: float = 0.2  # Euclidean distance to the goal decreased
    farther: float = -0.2  # it increased
    unchanged: float = -0.1  # it stayed the same

    def as_array(self) -> np.ndarray:
        return np.array([self.goal, self.collision, self.closer, self.farther, self.unchanged], dtype=np.float32)


@dataclass(frozen=True)
class Params:
    """What every environment of a batch shares."""

    width: int  # W, cells along x
    height: int  # H, cells along y
    n_obstacles: int  # K dynamic obstacles (a walker-count range: its largest; the others are absent)
    speed: int = 1  # k obstacle sub-moves per robot step (a speed range: its largest; State.speed per env)
    max_steps: int = 200  # truncation horizon, robot steps
    lidar_range: int = 3  # R, cells
    diagonals: bool = False  # beyond the paper: the robot also senses walkers on its 4 diagonal cells
    rewards: Rewards = field(default_factory=Rewards)
    actions: int = 4  # robot action set: 4 (paper), 5 (+ wait), 8 (+ diagonals), 9 (+ both); ACTION_SETS
    collision: str = "swept"  # dynamic-collision reading: "swept" (paper), "end" or "enter"; env-spec section 7
    observation: str = "paper"  # robot observation: "paper" (eq. 1), "diagonals" (+ 4 cells), "local" (a window)
    sensing_radius: int = 0  # R of the local window, cells (side 2R + 1); 0: lidar_range
    observe_speed: bool = False  # local observation: one more entry, k / 16
    observe_goal_field: bool = False  # local observation: one more channel, the static distance to the goal
    observe_forecast: bool = False  # local observation: 10 more entries, the walker forecast (FORECAST_FEATURES)
    lidar_noise: float = 0.0  # probability that a robot beam reading is replaced by a uniform valid one
    map_noise: float = 0.0  # probability that a cell of the local window's walker layers is flipped

    @property
    def window_radius(self) -> int:
        """R of the local observation window: `sensing_radius`, or `lidar_range` when that is 0."""
        return self.sensing_radius or self.lidar_range

    @property
    def reward_table(self) -> np.ndarray:
        """`rewards.as_array()`, built once (read-only): the step kernel reads it on every step."""
        return self._reward_table

    def __post_init__(self):
        table = self.rewards.as_array()
        table.flags.writeable = False
        object.__setattr__(self, "_reward_table", table)
        # `diagonals = True` is the older name of observation "diagonals": keep the two in step
        if self.diagonals and self.observation == "paper":
            object.__setattr__(self, "observation", "diagonals")
        if self.observation == "diagonals":
            object.__setattr__(self, "diagonals", True)
        if self.observation not in OBSERVATIONS or (self.diagonals and self.observation != "diagonals"):
            raise ValueError(
                f"Params.observation {self.observation!r} (diagonals={self.diagonals}) is invalid; "
                f"allowed: {', '.join(OBSERVATIONS)} (diagonals=True only with 'diagonals')"
            )
        # the kernels index tables with these unchecked: refuse bad values before any kernel runs
        if self.actions not in ACTION_SETS:
            raise ValueError(f"Params.actions {self.actions!r} is invalid; allowed: {', '.join(map(str, ACTION_SETS))}")
        if self.collision not in COLLISION_READINGS:
            raise ValueError(
                f"Params.collision {self.collision!r} is invalid; allowed: {', '.join(COLLISION_READINGS)}"
            )


@dataclass
class State:
    """The full state of B environments. Positions are (x, y) cells, x right, y up."""

    walls: np.ndarray  # (B, W, H) bool, static obstacles
    goal: np.ndarray  # (B, 2) int64
    robot: np.ndarray  # (B, 2) int64
    obstacles: np.ndarray  # (B, K, 2) int64, dynamic obstacles
    key: np.ndarray  # (B,) uint64, episode key of the obstacle noise
    t: np.ndarray  # (B,) int64, robot steps taken this episode
    # Built by `make_state` / `Scenario.initial_state`; a State built field by field without them
    # gets previous = obstacles and the distances of the paper's 4 moves.
    previous: np.ndarray = None  # (B, K, 2) int64, the obstacles' cells at the start of the last step (at reset: now)
    goal_distance: np.ndarray = None  # (B, W, H) int32, static robot moves to the goal (-1: wall or no path)
    # The walkers' speed k of each environment (a scenario with a speed range draws it per
    # episode); 0 means `Params.speed`, which a State built field by field gets.
    speed: np.ndarray = None  # (B,) int64, in 1..Params.speed (or 0)

    def __post_init__(self):
        if self.speed is None:
            self.speed = np.zeros(len(self.robot), dtype=np.int64)
        if self.previous is None:
            self.previous = self.obstacles.copy()
        if self.goal_distance is None:
            params = Params(width=self.walls.shape[1], height=self.walls.shape[2], n_obstacles=self.obstacles.shape[1])
            self.goal_distance = goal_distances(params, self.walls, self.goal)

    @property
    def batch_size(self) -> int:
        return len(self.robot)

    def copy(self) -> "State":
        return State(**{f.name: getattr(self, f.name).copy() for f in fields(self)})

    def index(self, i) -> "State":
        """The sub-batch selected by an index, slice or mask (copies); an integer gives a batch of one."""
        if isinstance(i, (int, np.integer)):
            i = [i]  # a bare integer would drop the batch axis and leave a malformed State
        return State(**{f.name: np.ascontiguousarray(getattr(self, f.name)[i]) for f in fields(self)})


def make_state(params: Params, walls, goal, robot, obstacles, key, speed=None) -> State:
    """A State at t = 0 from per-environment arrays (a leading batch axis on each).

    `speed` (B,): each environment's walker speed k (default `params.speed`). A walker cell of
    (-1, -1) is an absent walker (`ABSENT`): a scenario with a walker-count range parks the
    walkers it does not place there, off the grid, where no rule sees them."""
    walls = np.array(walls, dtype=bool)
    batch = len(walls)
    goal = np.array(goal, dtype=np.int64).reshape(batch, 2)
    obstacles = np.array(obstacles, dtype=np.int64).reshape(batch, params.n_obstacles, 2)
    return State(
        walls=walls,
        goal=goal,
        robot=np.array(robot, dtype=np.int64).reshape(batch, 2),
        obstacles=obstacles,
        key=np.array(key, dtype=np.uint64).reshape(batch),
        t=np.zeros(batch, dtype=np.int64),
        previous=obstacles.copy(),
        goal_distance=goal_distances(params, walls, goal),
        speed=np.broadcast_to(np.asarray(params.speed if speed is None else speed, dtype=np.int64), (batch,)).copy(),
    )


def concat_states(states: list[State]) -> State:
    """Stack several states along the batch axis."""
    return State(**{f.name: np.concatenate([getattr(s, f.name) for s in states]) for f in fields(State)})


def assign(state: State, mask: np.ndarray, new: State) -> None:
    """In place: the environments selected by `mask` (B,) bool take the values of `new` (one row per True)."""
    mask = np.asarray(mask)
    if mask.dtype != np.bool_ or mask.shape != (state.batch_size,):
        raise ValueError(f"assign: mask must be ({state.batch_size},) bool, got {mask.shape} {mask.dtype}")
    rows = np.flatnonzero(mask)  # once: a boolean mask is scanned again by every field's assignment
    for name in _FIELDS:
        target, value = getattr(state, name), getattr(new, name)
        value = np.ascontiguousarray(value, dtype=target.dtype)
        regular = target.flags.c_contiguous and value.shape == (len(rows), *target.shape[1:])
        if regular and value.nbytes >= _COMPILED_COPY:
            # row by row in one compiled loop: ~2x numpy's fancy-index copy of whole rows
            _copy_rows(target.reshape(len(target), -1), rows, value.reshape(len(rows), -1))
        else:  # small copies (a call and a row view cost more), and anything irregular: numpy's rules (and errors)
            target[rows] = value


_COMPILED_COPY = 4096  # bytes: below, a compiled call costs more than numpy's copy
_FIELDS = tuple(f.name for f in fields(State))


@njit(cache=True)
def _copy_rows(target, rows, value):
    """target[rows[r]] = value[r] for 2-D arrays of equal width."""
    for r in range(rows.shape[0]):
        row = rows[r]
        for c in range(target.shape[1]):
            target[row, c] = value[r, c]
