"""Scenario files: a TOML document with the map drawn in ASCII and the world's parameters.

```toml
# Scenario A: what it tests (a header comment)
name = "A"
description = "Sparse: a few walls, three random walkers."
max_steps = 200
lidar_range = 3
actions = 4              # robot action set: 4 (paper), 5 (+ wait), 8 (+ diagonals), 9 (both)
collision = "swept"      # dynamic-collision reading: "swept" (paper), "end" or "enter"
observation = "paper"    # robot observation: "paper" (eq. 1), "diagonals", "local" (a window)

# top-level keys (the map too) come before the first [table]: TOML puts later keys in that table
map = '''
..............G
...............
S..............
'''

[obstacles]
policy = "random_walk"   # obstacle behaviour, a name from marl_nav.policies.OBSTACLE_POLICIES
speed = 1                # k sub-moves per robot step; [lo, hi]: k drawn per episode (variable speed)
# speed_weights = [5, 1]  # optional, with a range: the draw's weight of each speed lo..hi (default uniform)
positions = [[5, 1]]     # optional: more dynamic obstacles' start cells, besides the map's 'o'

[rewards]                # paper eq. 3
goal = 10.0
collision = -5.0
closer = 0.2
farther = -0.2
unchanged = -0.1

[generator]              # optional: a new random layout each episode (see `train.toml`);
                         # then the map has no 'o' and [obstacles] no positions
wall_density = [0.05, 0.20]
n_obstacles = 6          # walkers placed; [lo, hi]: a count drawn per episode
clearance = 1
random_start_goal = false        # true: start and goal drawn per episode (the map's S and G are not used)
min_start_goal_distance = 14     # with random_start_goal: their least Manhattan distance
maze_share = 0.0         # share of episodes whose layout is a depth-first maze instead (0..1)
maze_openings = 3        # walls a maze episode opens beyond the maze's spanning tree
rows_share = 0.0         # share of episodes whose layout is wall rows with gaps instead (0..1, maze_share + rows_share <= 1)
```

Every per-episode draw (start and goal, walker count, speed, maze, wall rows or neither) is a pure function of the episode
seed, each from a stream of its own (docs/scenarios.md, "Randomized tasks").

Map symbols: `.` free, `#` static obstacle, `S` start, `G` goal, `o` a dynamic obstacle's start.
The top line of the map is y = H - 1 (y points up), the first column is x = 0.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from functools import cached_property
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from marl_nav.core import (
    ABSENT,
    ACTION_SETS,
    COLLISION_READINGS,
    OBSERVATIONS,
    Params,
    Rewards,
    State,
    concat_states,
    make_state,
    seed_to_key,
)
from marl_nav.core.moves import distances_to
from marl_nav.core.rng import key_uniform

SCENARIO_DIR = Path(str(resources.files("marl_nav.scenarios")))  # package data: the shipped TOML files
SYMBOLS = {".": "free", "#": "static obstacle", "S": "start", "G": "goal", "o": "dynamic obstacle"}
MAX_SPEED = 16
MAX_SIDE = 256
GENERATOR_ATTEMPTS = 1000  # layouts a generator may draw before giving up (see Scenario._generate)
# Salts of the per-episode task draws (`task_uniform`): streams of their own, unlike the wall
# layout's generator, the obstacle noise and the sensor noise, so turning one draw on changes no
# other number of an episode.
START_SALT = 0x3C6EF372FE94F82B
GOAL_SALT = 0xA54FF53A5F1D36F1
COUNT_SALT = 0x510E527FADE682D1
SPEED_SALT = 0x9B05688C2B3E6C1F
MAZE_SALT = 0x1F83D9ABFB41BD6B


class ScenarioError(ValueError):
    """A scenario file or override is malformed; the message names the file, field and what is allowed."""


@dataclass(frozen=True)
class Generator:
    """Random layout drawn anew every episode from the episode seed."""

    wall_density: tuple[float, float] = (
        0.0,
        0.0,
    )  # fraction of free cells made static obstacles, drawn uniformly in [lo, hi]
    n_obstacles: int = 0  # dynamic obstacles placed on free cells (with a range: its largest)
    clearance: int = 1  # cells within this Chebyshev distance of start and goal stay free
    n_obstacles_range: tuple[int, int] | None = None  # (lo, hi): the walker count drawn per episode
    random_start_goal: bool = False  # start and goal drawn per episode from the map's free cells
    min_start_goal_distance: int = 14  # with random_start_goal: their least Manhattan distance
    maze_share: float = 0.0  # share of episodes (a salted draw) whose layout is a maze (`maze_walls`)
    maze_openings: int = 3  # walls a maze episode removes beyond its spanning tree
    rows_share: float = 0.0  # share of episodes (the same salted draw, after the mazes) of wall rows (`row_walls`)


@dataclass(frozen=True)
class Scenario:
    """A loaded, validated scenario. Arrays are indexed [x, y]."""

    name: str
    description: str
    source: str  # file it came from (or "<memory>")
    walls: np.ndarray  # (W, H) bool
    start: tuple[int, int]
    goal: tuple[int, int]
    obstacles: tuple[tuple[int, int], ...]  # dynamic obstacles' start cells (fixed layouts)
    obstacle_policy: str = "random_walk"
    speed: int = 1  # k; with a speed range its largest
    speed_range: tuple[int, int] | None = None  # (lo, hi): k drawn per episode (State.speed)
    speed_weights: tuple[float, ...] | None = None  # with a range: weights of lo..hi (None: uniform)
    max_steps: int = 200
    lidar_range: int = 3
    diagonals: bool = False  # beyond the paper: the robot also senses walkers on its 4 diagonal cells
    actions: int = 4  # robot action set (core.ACTION_SETS): 4 paper, 5 + wait, 8 + diagonals, 9 both
    collision: str = "swept"  # dynamic-collision reading (core.COLLISION_READINGS): swept, end, enter
    observation: str = "paper"  # robot observation (core.OBSERVATIONS): paper, diagonals, local
    sensing_radius: int | None = None  # R of the local window (None: lidar_range)
    observe_speed: bool = False  # local observation: append k / 16
    observe_goal_field: bool = False  # local observation: a channel of static distances to the goal
    observe_forecast: bool = False  # local observation: the walker forecast of the robot's next cells
    lidar_noise: float = 0.0  # probability a robot beam reading is replaced by a uniform valid one
    map_noise: float = 0.0  # probability a free cell of the local window's walker layers flips
    rewards: Rewards = field(default_factory=Rewards)
    generator: Generator | None = None

    @property
    def width(self) -> int:
        return self.walls.shape[0]

    @property
    def height(self) -> int:
        return self.walls.shape[1]

    @property
    def n_obstacles(self) -> int:
        return self.generator.n_obstacles if self.generator else len(self.obstacles)

    def params(self) -> Params:
        """The core's `Params` of this scenario (one shared, frozen instance)."""
        return self._params

    @cached_property
    def _params(self) -> Params:
        # built once (Params is frozen, so sharing it is safe): initial_state needs it on every reset
        return Params(
            width=self.width,
            height=self.height,
            n_obstacles=self.n_obstacles,
            speed=self.speed,
            max_steps=self.max_steps,
            lidar_range=self.lidar_range,
            diagonals=self.diagonals,
            rewards=self.rewards,
            actions=self.actions,
            collision=self.collision,
            observation=self.observation,
            sensing_radius=self.sensing_radius or 0,
            observe_speed=self.observe_speed,
            observe_goal_field=self.observe_goal_field,
            observe_forecast=self.observe_forecast,
            lidar_noise=float(self.lidar_noise),
            map_noise=float(self.map_noise),
        )

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A copy with top-level values replaced (`OVERRIDES`: speed, max_steps, lidar_range, actions, ...).

        `speed` and `n_obstacles` take a number or a range [lo, hi] (drawn per episode);
        `n_obstacles`, `random_start_goal` and `min_start_goal_distance` set the [generator]'s fields.
        """
        if not overrides:
            return self
        allowed = OVERRIDES
        given = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
        where = f"{self.source} with override {given}"
        for key in overrides:
            if key not in allowed:
                raise ScenarioError(f"{where}: override {key!r} is unknown; allowed: {', '.join(sorted(allowed))}")
        if "speed" in overrides:
            overrides["speed"], overrides["speed_range"] = _number_or_range(where, "speed", overrides["speed"])
            overrides.setdefault("speed_weights", None)  # another speed drops the old range's weights
        if overrides.get("speed_weights") is not None:
            overrides["speed_weights"] = _speed_weights(where, "speed_weights", overrides["speed_weights"])
        task = {k: overrides.pop(k) for k in GENERATOR_OVERRIDES if k in overrides}
        if task:
            if self.generator is None:
                raise ScenarioError(
                    f"{where}: override {next(iter(task))!r} sets a [generator] field; scenario {self.name!r} has a"
                    " fixed layout (use one with a [generator] table, e.g. 'train')"
                )
            if "n_obstacles" in task:
                task["n_obstacles"], task["n_obstacles_range"] = _number_or_range(
                    where, "n_obstacles", task["n_obstacles"]
                )
            overrides["generator"] = replace(self.generator, **task)
        for key, value in overrides.items():
            if key == "rewards":
                if isinstance(value, dict):
                    overrides[key] = _rewards(where, value)
                elif isinstance(value, Rewards):
                    _rewards(where, {f.name: float(getattr(value, f.name)) for f in fields(Rewards)})  # finite
                else:
                    raise ScenarioError(
                        f"{where}: override 'rewards': must be a Rewards or a dict of {', '.join(f.name for f in fields(Rewards))}"
                    )
        # `diagonals` is the older name of observation "diagonals": an override of one sets the other
        if "observation" in overrides and "diagonals" not in overrides:
            overrides["diagonals"] = overrides["observation"] == "diagonals"
        elif overrides.get("diagonals") is True and "observation" not in overrides:
            overrides["observation"] = "diagonals"
        elif overrides.get("diagonals") is False and "observation" not in overrides and self.observation == "diagonals":
            overrides["observation"] = "paper"
        new = replace(self, **overrides)
        _check_values(new, where)
        return new

    def initial_state(self, seeds: np.ndarray | list[int] | int) -> State:
        """The t = 0 state of one environment per seed (a generator draws its layout from the seed)."""
        keys = seed_to_key(seeds)
        params = self.params()
        if self.generator is None:
            batch = len(keys)
            walls, goal, start, obstacles, distance, speed = self._layout
            # fresh (B, ...) copies of the cached layout, already of make_state's dtypes and shapes
            # (make_state would copy them once more and search the distances again: this runs on
            # every reset; a copy costs half a repeat, and a batch of one is every PettingZoo reset)
            copies = np.ndarray.copy if batch == 1 else (lambda a: a.repeat(batch, axis=0))
            state = State(
                walls=copies(walls),
                goal=copies(goal),
                robot=copies(start),
                obstacles=copies(obstacles),
                key=keys,
                t=np.zeros(batch, dtype=np.int64),
                previous=copies(obstacles),
                goal_distance=copies(distance),
                speed=copies(speed),
            )
        else:
            state = concat_states([self._generate(params, key) for key in keys])
        if self.speed_range is not None:
            state.speed[:] = draw_in_range(keys, SPEED_SALT, self.speed_range, self.speed_weights)
        return state

    @cached_property
    def _layout(self) -> tuple[np.ndarray, ...]:
        """The fixed layout as batch-of-one arrays: walls, goal, start, obstacles, goal distances, speed.

        Built once: converting the tuples on every reset was most of the auto-reset cost.
        """
        state = make_state(self.params(), self.walls[None], [self.goal], [self.start], self.obstacles, [0])
        speed = np.full(1, self.speed, dtype=np.int64)
        return state.walls, state.goal, state.robot, state.obstacles, state.goal_distance, speed

    @cached_property
    def _start_goal_candidates(self) -> tuple[np.ndarray, np.ndarray]:
        """`start_goal_candidates` of the map, searched once (every reset draws from them)."""
        return start_goal_candidates(self.walls, self.generator.min_start_goal_distance)

    def _generate(self, params: Params, key: np.uint64) -> State:
        gen = self.generator
        rng = np.random.default_rng(int(key))
        start, goal = self.start, self.goal
        if gen.random_start_goal:
            start, goal = draw_start_goal(self.walls, gen.min_start_goal_distance, key, self._start_goal_candidates)
        count = gen.n_obstacles
        if gen.n_obstacles_range is not None:
            count = int(draw_in_range(np.array([key], dtype=np.uint64), COUNT_SALT, gen.n_obstacles_range)[0])
        keep = np.zeros_like(self.walls)
        c = gen.clearance
        for x, y in (start, goal):
            keep[max(0, x - c) : x + c + 1, max(0, y - c) : y + c + 1] = True
        # Whether this episode is a maze (u < maze_share) or wall rows (the next rows_share of u): a salted
        # stream of its own, so the others keep their layouts.
        u = task_uniform(np.array([key], dtype=np.uint64), MAZE_SALT)[0] if gen.maze_share or gen.rows_share else 1.0
        maze = u < gen.maze_share
        rows = not maze and u < gen.maze_share + gen.rows_share
        # Rejection sampling: a layout whose goal is unreachable around the walls, or with too few
        # free cells for the obstacles, is drawn again. Bounded, so a density that (almost) never
        # leaves a path fails with a message instead of looping forever.
        for _ in range(GENERATOR_ATTEMPTS):
            if maze:
                walls = self.walls | (maze_walls(self.walls.shape, rng, gen.maze_openings) & ~keep)
            elif rows:  # wall rows with gaps, and random walls at half the drawn density
                lines = row_walls(self.walls.shape, rng)
                density = rng.uniform(*gen.wall_density) / 2
                walls = self.walls | ((lines | (rng.random(self.walls.shape) < density)) & ~keep)
            else:
                density = rng.uniform(*gen.wall_density)
                walls = self.walls | ((rng.random(self.walls.shape) < density) & ~keep)
            free = np.argwhere(~walls)
            free = free[~((free == start).all(1) | (free == goal).all(1))]
            if len(free) >= count and reachable(walls, start, goal):
                break
        else:
            raise ScenarioError(
                f"{self.source}: field 'generator.wall_density': {GENERATOR_ATTEMPTS} layouts drawn for seed key {int(key)} "
                f"left no path from start to goal (or too few free cells for {gen.n_obstacles} obstacles); lower the density"
            )
        pick = rng.choice(len(free), size=count, replace=False)
        cells = np.full((gen.n_obstacles, 2), ABSENT, dtype=np.int64)  # walkers beyond the count are absent
        cells[:count] = free[pick]
        return make_state(params, walls[None], [goal], [start], cells[None], [key])

    def ascii(self) -> str:
        """The map as drawn in a scenario file (top line y = H - 1)."""
        grid = np.where(self.walls, "#", ".").astype("<U1")
        for x, y in self.obstacles:
            grid[x, y] = "o"
        grid[self.start] = "S"
        grid[self.goal] = "G"
        return "\n".join("".join(grid[:, y]) for y in range(self.height - 1, -1, -1))


def task_uniform(keys: np.ndarray, salt: int) -> np.ndarray:
    """(B,) float64 uniforms in [0, 1) of the episode keys, one stream per salt (`core.rng.key_uniform`)."""
    return key_uniform(keys, salt)


def draw_in_range(keys: np.ndarray, salt: int, bounds: tuple[int, int], weights=None) -> np.ndarray:
    """(B,) int64: lo + floor(u (hi - lo + 1)) with u = `task_uniform(keys, salt)`, uniform over lo..hi;
    with `weights` (one per value of lo..hi), the value whose cumulative share first exceeds u."""
    lo, hi = bounds
    u = task_uniform(keys, salt)
    if weights is None:
        return lo + np.minimum((u * (hi - lo + 1)).astype(np.int64), hi - lo)
    cumulative = np.cumsum(np.asarray(weights, dtype=np.float64))
    return lo + np.minimum(np.searchsorted(cumulative / cumulative[-1], u, side="right"), hi - lo)


def maze_walls(shape: tuple[int, int], rng: np.random.Generator, openings: int) -> np.ndarray:
    """(W, H) bool walls of a depth-first maze: the cells of even x and y are rooms, every other
    cell a wall; a randomized depth-first search from a random room knocks down the wall between
    each room and the next it visits (a spanning tree: one path between any two rooms), then
    `openings` more walls between two rooms are knocked down (loops). A pure function of `rng`."""
    width, height = shape
    walls = np.ones(shape, dtype=bool)
    rooms = ((width + 1) // 2, (height + 1) // 2)
    visited = np.zeros(rooms, dtype=bool)
    first = (int(rng.integers(rooms[0])), int(rng.integers(rooms[1])))
    visited[first] = True
    walls[2 * first[0], 2 * first[1]] = False
    stack = [first]
    while stack:
        i, j = stack[-1]
        nexts = [
            (i + di, j + dj)
            for di, dj in ((1, 0), (-1, 0), (0, 1), (0, -1))
            if 0 <= i + di < rooms[0] and 0 <= j + dj < rooms[1] and not visited[i + di, j + dj]
        ]
        if not nexts:
            stack.pop()
            continue
        ni, nj = nexts[int(rng.integers(len(nexts)))]
        visited[ni, nj] = True
        walls[2 * ni, 2 * nj] = walls[i + ni, j + nj] = False  # the room and the wall between
        stack.append((ni, nj))
    # the walls between two rooms: odd x with even y (rooms left and right) or even x with odd y
    x, y = np.nonzero(walls)
    between = ((x % 2 == 1) & (y % 2 == 0) & (x + 1 < width)) | ((x % 2 == 0) & (y % 2 == 1) & (y + 1 < height))
    x, y = x[between], y[between]
    pick = rng.choice(len(x), size=min(int(openings), len(x)), replace=False)
    walls[x[pick], y[pick]] = False
    return walls


ROW_ATTEMPTS = 100  # draws of the lines' positions before taking fewer lines


def row_walls(shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """(W, H) bool walls of 2 or 3 full lines across the grid, each with 1-3 gaps of 1 or 2 cells.

    A fair coin picks rows (fixed y, along x) or columns (fixed x, along y); the lines lie off the
    two outermost lines on each side and at least 3 apart (2 free lines between two walls), drawn
    again up to `ROW_ATTEMPTS` times, then one line fewer; each gap starts uniformly along its
    line, so it may reach the grid's edge (map C's right gap), and gaps may overlap. A pure
    function of `rng`."""
    width, height = shape
    columns = bool(rng.random() < 0.5)
    across, along = (width, height) if columns else (height, width)  # lines are indexed across
    count = int(rng.integers(2, 4))
    positions = np.arange(2, across - 2)
    lines = positions[:0]
    while count > 0 and len(positions) >= count:
        for _ in range(ROW_ATTEMPTS):
            drawn = np.sort(rng.choice(positions, size=count, replace=False))
            if (np.diff(drawn) >= 3).all():
                lines = drawn
                break
        if len(lines):
            break
        count -= 1
    walls = np.zeros((across, along), dtype=bool)
    for line in lines:
        walls[line] = True
        for _ in range(int(rng.integers(1, 4))):
            size = int(rng.integers(1, 3))
            start = int(rng.integers(0, along - size + 1))
            walls[line, start : start + size] = False
    return walls if columns else walls.T


def start_goal_candidates(walls: np.ndarray, distance: int) -> tuple[np.ndarray, np.ndarray]:
    """The cells a random start and goal are drawn from: (free cells (N, 2) in x-major order,
    (N, N) bool "Manhattan distance at least `distance`")."""
    free = np.argwhere(~walls)  # x-major: (0, 0), (0, 1), ..., (1, 0), ...
    far = np.abs(free[:, None] - free[None]).sum(-1) >= distance
    return free, far


def draw_start_goal(walls: np.ndarray, distance: int, key, candidates=None) -> tuple[tuple[int, int], tuple[int, int]]:
    """The episode's start and goal (the rule of docs/scenarios.md, "Randomized tasks").

    Start: candidate floor(u_s N_s) of the N_s free cells (x-major order) that have some free cell
    at Manhattan distance >= `distance`; goal: candidate floor(u_g N_g) of the N_g free cells at
    least that far from the start. u_s, u_g = `task_uniform(key, START_SALT / GOAL_SALT)`.
    """
    free, far = candidates or start_goal_candidates(walls, distance)  # `candidates`: cached by the caller
    keys = np.array([key], dtype=np.uint64)
    starts = free[far.any(1)]
    start = starts[min(int(task_uniform(keys, START_SALT)[0] * len(starts)), len(starts) - 1)]
    goals = free[np.abs(free - start).sum(-1) >= distance]
    goal = goals[min(int(task_uniform(keys, GOAL_SALT)[0] * len(goals)), len(goals) - 1)]
    return (int(start[0]), int(start[1])), (int(goal[0]), int(goal[1]))


def reachable(walls: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> bool:
    """The goal can be reached from the start by 4-connected moves around the static obstacles."""
    return shortest_path_length(walls, start, goal) is not None


def shortest_path_length(walls: np.ndarray, start: tuple[int, int], goal: tuple[int, int]) -> int | None:
    """Fewest 4-connected moves from start to goal around the static obstacles (None: no path).

    Breadth-first search over the free cells (the core's compiled search, from the goal: the
    moves are symmetric); dynamic obstacles are ignored, so this is a lower bound on any
    episode's successful step count. A start on a wall may still step off it, a goal on a wall
    is never reached (as a search from the start finds).
    """
    walls = np.asarray(walls, dtype=bool)
    start, goal = tuple(int(v) for v in start), tuple(int(v) for v in goal)
    w, h = walls.shape
    if start == goal:
        return 0
    if not (0 <= goal[0] < w and 0 <= goal[1] < h) or walls[goal]:
        return None
    dist = distances_to(walls[None], [goal], 4)[0]
    if not walls[start]:
        return int(dist[start]) if dist[start] >= 0 else None
    x, y = start
    around = [dist[c] for c in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)) if 0 <= c[0] < w and 0 <= c[1] < h]
    reached = [d for d in around if d >= 0]
    return int(min(reached)) + 1 if reached else None


# ---------------------------------------------------------------------------------------------
# Loading and validation


_TOP = {
    "name": str,
    "description": str,
    "max_steps": int,
    "lidar_range": int,
    "diagonals": bool,
    "actions": int,
    "collision": str,
    "observation": str,
    "sensing_radius": int,
    "observe_speed": bool,
    "observe_goal_field": bool,
    "observe_forecast": bool,
    "lidar_noise": float,
    "map_noise": float,
    "map": str,
}
# The top-level fields of the robot's world beyond the map (`Scenario.with_overrides` may replace them).
WORLD_FIELDS = (
    "max_steps",
    "lidar_range",
    "diagonals",
    "actions",
    "collision",
    "observation",
    "sensing_radius",
    "observe_speed",
    "observe_goal_field",
    "observe_forecast",
    "lidar_noise",
    "map_noise",
)
# The randomized-task fields of the [generator] table an override may set (by their own names).
GENERATOR_OVERRIDES = (
    "n_obstacles",
    "random_start_goal",
    "min_start_goal_distance",
    "maze_share",
    "maze_openings",
    "rows_share",
)
# What `Scenario.with_overrides` (and so every env's **overrides) may replace.
OVERRIDES = frozenset({"speed", "speed_weights", "obstacle_policy", "rewards", *WORLD_FIELDS, *GENERATOR_OVERRIDES})
_TABLES = {"obstacles", "rewards", "generator"}
_OBSTACLES = {"policy": str, "speed": (int, list), "speed_weights": list, "positions": list}
_GENERATOR = {
    "wall_density": (list, float, int),
    "n_obstacles": (int, list),
    "clearance": int,
    "random_start_goal": bool,
    "min_start_goal_distance": int,
    "maze_share": (float, int),
    "maze_openings": int,
    "rows_share": (float, int),
}


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios, as `load_scenario` takes them: the paper's maps and `train`,
    then the unseen suite's maps as `unseen/<name>`."""
    top = sorted(p.stem for p in SCENARIO_DIR.glob("*.toml"))
    return top + sorted(p.relative_to(SCENARIO_DIR).with_suffix("").as_posix() for p in SCENARIO_DIR.glob("*/*.toml"))


def load_scenario(scenario: str | Path | Scenario, **overrides: Any) -> Scenario:
    """A Scenario from a shipped name ("A"), a path to a TOML file, or a Scenario (returned as is)."""
    if isinstance(scenario, Scenario):
        return scenario.with_overrides(**overrides)
    path = Path(scenario)
    if not path.suffix and not path.exists():
        path = SCENARIO_DIR / f"{scenario}.toml"
        if not path.exists():
            raise ScenarioError(
                f"{scenario}: no such scenario; shipped: {', '.join(list_scenarios())} (or give a path to a .toml file)"
            )
    if not path.is_file():
        what = "is a directory" if path.is_dir() else "file not found"
        raise ScenarioError(
            f"{path}: {what}; give a shipped name ({', '.join(list_scenarios())}) or a path to a scenario .toml file"
        )
    try:
        text = path.read_text(encoding="utf-8-sig")  # a byte-order mark (some editors write one) is dropped
    except (OSError, UnicodeDecodeError) as err:
        raise ScenarioError(f"{path}: cannot read: {err}") from None
    return parse_scenario(text, source=str(path)).with_overrides(**overrides)


def parse_scenario(text: str, source: str = "<memory>") -> Scenario:
    """Parse and validate scenario TOML text; `source` names it in error messages."""
    text = text.removeprefix("\ufeff")  # a UTF-8 byte-order mark, decoded
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ScenarioError(f"{source}: not valid TOML: {err}") from None
    for key, value in doc.items():
        if key in _TABLES:
            if not isinstance(value, dict):
                raise ScenarioError(f"{source}: field {key!r}: must be a table [{key}]")
        elif key not in _TOP:
            allowed = ", ".join(sorted([*_TOP, *_TABLES]))
            raise ScenarioError(f"{source}: unknown field {key!r}; allowed: {allowed}")
    for key in ("name", "map"):
        if key not in doc:
            hint = "".join(
                f"; found '{t}.{key}': move it above the first [table]" for t in _TABLES if key in doc.get(t, {})
            )
            raise ScenarioError(f"{source}: field {key!r} is required ({_type_name(_TOP[key])}){hint}")
    _check_types(source, "", {k: v for k, v in doc.items() if k in _TOP}, _TOP)
    obstacles_table = doc.get("obstacles", {})
    _check_types(source, "obstacles.", obstacles_table, _OBSTACLES)
    generator_table = doc.get("generator")
    if generator_table is not None:
        _check_types(source, "generator.", generator_table, _GENERATOR)

    walls, start, goal, obstacles = _parse_map(source, doc["map"])
    width, height = walls.shape
    for i, pos in enumerate(obstacles_table.get("positions", [])):
        field_ = f"{source}: field 'obstacles.positions[{i}]'"
        if not (isinstance(pos, list) and len(pos) == 2 and all(type(v) is int for v in pos)):
            raise ScenarioError(f"{field_}: must be [x, y] integers, got {pos!r}")
        x, y = pos
        if not (0 <= x < width and 0 <= y < height):
            raise ScenarioError(
                f"{field_}: ({x}, {y}) is off the {width} x {height} grid; allowed x in 0..{width - 1}, y in 0..{height - 1}"
            )
        if walls[x, y]:
            raise ScenarioError(
                f"{field_}: ({x}, {y}) is on a static obstacle '#'; a dynamic obstacle starts on a free cell"
            )
        if (x, y) in (start, goal) or (x, y) in obstacles:
            raise ScenarioError(
                f"{field_}: ({x}, {y}) is taken by the start, the goal or another obstacle; each dynamic obstacle starts on its own free cell"
            )
        obstacles.append((x, y))

    speed, speed_range = _number_or_range(source, "obstacles.speed", obstacles_table.get("speed", 1))
    scenario = Scenario(
        name=doc["name"],
        description=doc.get("description", ""),
        source=source,
        walls=walls,
        start=start,
        goal=goal,
        obstacles=tuple(obstacles),
        obstacle_policy=_policy_spec(source, obstacles_table.get("policy", "random_walk")),
        speed=speed,
        speed_range=speed_range,
        speed_weights=_speed_weights(source, "obstacles.speed_weights", obstacles_table.get("speed_weights")),
        max_steps=doc.get("max_steps", 200),
        lidar_range=doc.get("lidar_range", 3),
        **_world(doc),
        rewards=_rewards(source, doc.get("rewards", {})),
        generator=_generator(source, generator_table) if generator_table is not None else None,
    )
    _check_layout(scenario)
    _check_values(scenario)
    return scenario


def _policy_spec(source: str, spec: str) -> str:
    """A policy path in a scenario file is relative to the file's folder (when the file is there)."""
    from marl_nav.policies.obstacles import resolve_policy_spec

    return resolve_policy_spec(spec, Path(source).parent if source != "<memory>" else None)


def _world(doc: dict) -> dict:
    """The robot-world fields a scenario file sets (numbers of float fields as floats), with
    `diagonals = true` read as the alias of `observation = "diagonals"`."""
    out = {k: doc[k] for k in WORLD_FIELDS if k in doc and k not in ("max_steps", "lidar_range")}
    for k in ("lidar_noise", "map_noise"):
        if k in out:
            out[k] = float(out[k])
    if out.get("diagonals") is True and "observation" not in out:
        out["observation"] = "diagonals"
    if out.get("observation") == "diagonals" and "diagonals" not in out:
        out["diagonals"] = True
    return out


def _type_name(kind) -> str:
    kinds = kind if isinstance(kind, tuple) else (kind,)
    names = {str: "a string", int: "an integer", float: "a number", list: "a list", bool: "true/false"}
    return " or ".join(names[k] for k in kinds)


def _misplaced(key: str) -> str:
    """A hint for a top-level key written after a [table] header (TOML then puts it in the table)."""
    return f" ('{key}' is a top-level field: move it above the first [table])" if key in _TOP else ""


def _check_types(source: str, prefix: str, table: dict, schema: dict) -> None:
    for key, value in table.items():
        if key not in schema:
            raise ScenarioError(
                f"{source}: unknown field '{prefix}{key}'; allowed: {', '.join(prefix + k for k in schema)}{_misplaced(key) if prefix else ''}"
            )
        kind = schema[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        ok = any(type(value) is k or (k is float and type(value) is int) for k in kinds)
        if not ok:
            raise ScenarioError(f"{source}: field '{prefix}{key}': must be {_type_name(kind)}, got {value!r}")


def _rewards(source: str, table: dict) -> Rewards:
    names = [f.name for f in fields(Rewards)]
    for key, value in table.items():
        if key not in names:
            raise ScenarioError(
                f"{source}: unknown field 'rewards.{key}'; allowed: {', '.join('rewards.' + n for n in names)}{_misplaced(key)}"
            )
        if type(value) not in (int, float):
            raise ScenarioError(f"{source}: field 'rewards.{key}': must be a number, got {value!r}")
        if not math.isfinite(value):
            raise ScenarioError(f"{source}: field 'rewards.{key}': must be a finite number, got {value!r}")
    return Rewards(**{k: float(v) for k, v in table.items()})


def _generator(source: str, table: dict) -> Generator:
    density = table.get("wall_density", 0.0)
    if isinstance(density, list):
        if len(density) != 2 or any(type(v) not in (int, float) for v in density):
            raise ScenarioError(
                f"{source}: field 'generator.wall_density': must be a number or [lo, hi], got {density!r}"
            )
        lo, hi = float(density[0]), float(density[1])
    else:
        lo = hi = float(density)
    if not 0.0 <= lo <= hi < 1.0:
        raise ScenarioError(
            f"{source}: field 'generator.wall_density': must satisfy 0 <= lo <= hi < 1, got {density!r}"
        )
    count, count_range = _number_or_range(source, "generator.n_obstacles", table.get("n_obstacles", 0))
    return Generator(
        wall_density=(lo, hi),
        n_obstacles=count,
        clearance=table.get("clearance", 1),
        n_obstacles_range=count_range,
        random_start_goal=table.get("random_start_goal", False),
        min_start_goal_distance=table.get("min_start_goal_distance", 14),
        maze_share=table.get("maze_share", 0.0),
        maze_openings=table.get("maze_openings", 3),
        rows_share=table.get("rows_share", 0.0),
    )


def _number_or_range(source: str, name: str, value) -> tuple[Any, tuple[int, int] | None]:
    """A field that takes an integer or a range [lo, hi] of integers drawn per episode:
    (the integer or hi, (lo, hi) or None). A range lo == hi is that one number. Range checks
    (1..16 for a speed) are `_check_values`'."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2 or not all(_is_int(v) for v in value) or value[0] > value[1]:
            raise ScenarioError(
                f"{source}: field {name!r}: must be an integer or a range [lo, hi] of integers with lo <= hi, got {list(value)!r}"
            )
        lo, hi = int(value[0]), int(value[1])
        return hi, ((lo, hi) if lo < hi else None)
    return value, None


def _parse_map(source: str, text: str):
    lines = [line.strip() for line in text.strip("\n").splitlines()]
    lines = [line for line in lines if line]
    if not lines:
        raise ScenarioError(f"{source}: field 'map': is empty; draw the grid with {_symbols()}")
    width, height = len(lines[0]), len(lines)
    if not (2 <= width <= MAX_SIDE and 2 <= height <= MAX_SIDE):
        raise ScenarioError(f"{source}: field 'map': grid must be 2..{MAX_SIDE} cells a side, got {width} x {height}")
    walls = np.zeros((width, height), dtype=bool)
    starts, goals, obstacles = [], [], []
    for row, line in enumerate(lines):
        y = height - 1 - row
        if len(line) != width:
            raise ScenarioError(
                f"{source}: map line {row + 1}: has {len(line)} cells, line 1 has {width}; every line must have the same length"
            )
        for x, ch in enumerate(line):
            if ch not in SYMBOLS:
                raise ScenarioError(
                    f"{source}: map line {row + 1}, column {x + 1}: unknown symbol {ch!r}; allowed: {_symbols()}"
                )
            if ch == "#":
                walls[x, y] = True
            elif ch == "S":
                starts.append((x, y))
            elif ch == "G":
                goals.append((x, y))
            elif ch == "o":
                obstacles.append((x, y))
    for label, cells in (("start 'S'", starts), ("goal 'G'", goals)):
        if len(cells) != 1:
            where = "" if not cells else " at " + ", ".join(map(str, cells))
            raise ScenarioError(f"{source}: field 'map': needs exactly one {label}, found {len(cells)}{where}")
    return walls, starts[0], goals[0], obstacles


def _symbols() -> str:
    return ", ".join(f"'{s}' {meaning}" for s, meaning in SYMBOLS.items())


def _check_layout(s: Scenario) -> None:
    seen = set()
    for i, (x, y) in enumerate(s.obstacles):
        where = f"dynamic obstacle {i} at ({x}, {y})"
        if not (0 <= x < s.width and 0 <= y < s.height):
            raise ScenarioError(
                f"{s.source}: field 'obstacles.positions': {where} is off the {s.width} x {s.height} grid; allowed x in 0..{s.width - 1}, y in 0..{s.height - 1}"
            )
        if s.walls[x, y]:
            raise ScenarioError(
                f"{s.source}: field 'obstacles.positions': {where} is on a static obstacle; a dynamic obstacle starts on a free cell"
            )
        if (x, y) in (s.start, s.goal) or (x, y) in seen:
            raise ScenarioError(
                f"{s.source}: field 'obstacles.positions': {where} shares its cell with the start, goal or another obstacle; each starts on its own free cell"
            )
        seen.add((x, y))
    if s.generator is not None and s.obstacles:
        raise ScenarioError(
            f"{s.source}: field 'generator': a generated scenario places its own obstacles; remove 'o' and obstacles.positions"
        )
    if not reachable(s.walls, s.start, s.goal):
        raise ScenarioError(
            f"{s.source}: field 'map': the goal {s.goal} cannot be reached from the start {s.start} around the static obstacles; leave a path of free cells (4-connected moves)"
        )


def _check_policy(s: Scenario, src: str) -> None:
    """A learned policy or a mixture: it loads, and fits the scenario's speed and obstacle count."""
    from marl_nav.policies import obstacle_policy

    try:
        policy = obstacle_policy(s.obstacle_policy)
        if hasattr(policy, "check"):
            policy.check(s.speed, s.n_obstacles)
    except (ValueError, FileNotFoundError) as err:
        raise ScenarioError(f"{src}: field 'obstacles.policy': {err}") from None


def _check_observation(s: Scenario, src: str, side: int) -> None:
    """The robot's observation and sensor-noise fields (docs/env-spec.md section 10)."""
    if s.observation not in OBSERVATIONS:
        raise ScenarioError(
            f"{src}: field 'observation': must be one of {', '.join(map(repr, OBSERVATIONS))}, got {s.observation!r}"
        )
    if s.diagonals and s.observation != "diagonals":
        raise ScenarioError(
            f"{src}: field 'diagonals': true is the older name of observation = \"diagonals\"; "
            f"it cannot go with observation = {s.observation!r}"
        )
    local = s.observation == "local"
    for name in ("observe_speed", "observe_goal_field", "observe_forecast"):
        value = getattr(s, name)
        if not isinstance(value, bool):
            raise ScenarioError(f"{src}: field {name!r}: must be true/false, got {value!r}")
        if value and not local:
            raise ScenarioError(f'{src}: field {name!r}: applies to observation = "local" only, not {s.observation!r}')
    if s.sensing_radius is not None:
        if not (_is_int(s.sensing_radius) and 1 <= s.sensing_radius <= side):
            raise ScenarioError(
                f"{src}: field 'sensing_radius': must be an integer in 1..{side}, got {s.sensing_radius!r}"
            )
        if not local:
            raise ScenarioError(
                f"{src}: field 'sensing_radius': the local window's R applies to observation = \"local\" only, not {s.observation!r}"
            )
    for name, applies in (("lidar_noise", not local), ("map_noise", local)):
        value = getattr(s, name)
        if not _is_probability(value):
            raise ScenarioError(f"{src}: field {name!r}: must be a probability in [0, 1], got {value!r}")
        if value and not applies:
            what = (
                'the beams of observation "paper" or "diagonals"'
                if name == "lidar_noise"
                else 'the window of observation "local"'
            )
            raise ScenarioError(f"{src}: field {name!r}: applies to {what} only, not observation = {s.observation!r}")


def _count_range(s: Scenario) -> tuple[int, int] | None:
    return s.generator.n_obstacles_range if s.generator is not None else None


def _check_start_goal(s: Scenario, src: str) -> None:
    """The random start and goal fields: some pair of free cells is that far apart."""
    g = s.generator
    if not isinstance(g.random_start_goal, bool):
        raise ScenarioError(
            f"{src}: field 'generator.random_start_goal': must be true/false, got {g.random_start_goal!r}"
        )
    d, most = g.min_start_goal_distance, s.width + s.height - 2
    # the default (14) may exceed a small map's span: it is checked once it is used or set
    checked = g.random_start_goal or d != Generator.min_start_goal_distance
    if not _is_int(d) or (checked and not 1 <= d <= most):
        raise ScenarioError(
            f"{src}: field 'generator.min_start_goal_distance': must be an integer in 1..{most} (Manhattan cells), got {d!r}"
        )
    if g.random_start_goal and not start_goal_candidates(s.walls, d)[1].any():
        raise ScenarioError(
            f"{src}: field 'generator.min_start_goal_distance': no two free cells of the map are {d} cells apart; lower it"
        )


def _is_int(value) -> bool:
    return isinstance(value, (int, np.integer)) and not isinstance(value, bool)


def _is_probability(value) -> bool:
    """A number (not a bool) in [0, 1]."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and 0.0 <= value <= 1.0


def _speed_weights(source: str, field_: str, value) -> tuple[float, ...] | None:
    """A list of weights >= 0 (numbers, not all 0), or None."""
    if value is None:
        return None
    ok = isinstance(value, (list, tuple)) and all(
        isinstance(w, (int, float)) and not isinstance(w, bool) and math.isfinite(w) and w >= 0 for w in value
    )
    if not ok or not any(w > 0 for w in value):
        raise ScenarioError(f"{source}: field '{field_}': must be a list of numbers >= 0, not all 0, got {value!r}")
    return tuple(float(w) for w in value)


def _check_values(s: Scenario, where: str | None = None) -> None:
    """Range checks; `where` names the file (and any overrides) in messages."""
    from marl_nav.policies import OBSTACLE_POLICIES

    src = where or s.source
    if not (_is_int(s.speed) and 1 <= s.speed <= MAX_SPEED):
        raise ScenarioError(f"{src}: field 'obstacles.speed': must be an integer in 1..{MAX_SPEED}, got {s.speed!r}")
    if s.speed_range is not None and not 1 <= s.speed_range[0] < s.speed_range[1] == s.speed:
        raise ScenarioError(
            f"{src}: field 'obstacles.speed': a range [lo, hi] must have 1 <= lo < hi <= {MAX_SPEED}, got {list(s.speed_range)!r}"
        )
    if s.speed_weights is not None:
        values = None if s.speed_range is None else s.speed_range[1] - s.speed_range[0] + 1
        if len(s.speed_weights) != values:
            want = (
                "a speed range [lo, hi]"
                if values is None
                else f"{values} weights, one per speed {s.speed_range[0]}..{s.speed_range[1]}"
            )
            raise ScenarioError(
                f"{src}: field 'obstacles.speed_weights': needs {want}, got {len(s.speed_weights)} weights"
            )
    if not (_is_int(s.max_steps) and s.max_steps >= 1):
        raise ScenarioError(f"{src}: field 'max_steps': must be an integer >= 1, got {s.max_steps!r}")
    side = max(s.width, s.height)
    if not (_is_int(s.lidar_range) and 1 <= s.lidar_range <= side):
        raise ScenarioError(f"{src}: field 'lidar_range': must be an integer in 1..{side}, got {s.lidar_range!r}")
    if not isinstance(s.diagonals, bool):
        raise ScenarioError(f"{src}: field 'diagonals': must be true/false, got {s.diagonals!r}")
    _check_observation(s, src, side)
    if not (_is_int(s.actions) and s.actions in ACTION_SETS):
        raise ScenarioError(
            f"{src}: field 'actions': must be 4 (paper: right, left, up, down), 5 (+ wait), 8 (+ the 4 diagonals)"
            f" or 9 (+ both), got {s.actions!r}"
        )
    if s.collision not in COLLISION_READINGS:
        raise ScenarioError(
            f"{src}: field 'collision': must be one of {', '.join(map(repr, COLLISION_READINGS))}, got {s.collision!r}"
        )
    if s.obstacle_policy not in OBSTACLE_POLICIES:
        drawn = [n for n, r in (("obstacles.speed", s.speed_range), ("generator.n_obstacles", _count_range(s))) if r]
        if drawn:
            raise ScenarioError(
                f"{src}: field {drawn[0]!r}: a range needs a scripted obstacle policy ({', '.join(sorted(OBSTACLE_POLICIES))});"
                f" {s.obstacle_policy!r} was trained for one speed and walker count"
            )
        _check_policy(s, src)
    if s.generator is not None:
        g = s.generator
        free = int((~s.walls).sum()) - 2
        if not (_is_int(g.n_obstacles) and 0 <= g.n_obstacles <= free // 2):
            raise ScenarioError(
                f"{src}: field 'generator.n_obstacles': must be in 0..{free // 2}, got {g.n_obstacles!r}"
            )
        if g.n_obstacles_range is not None and not 0 <= g.n_obstacles_range[0] < g.n_obstacles_range[1]:
            raise ScenarioError(
                f"{src}: field 'generator.n_obstacles': a range [lo, hi] must have 0 <= lo < hi <= {free // 2}, got {list(g.n_obstacles_range)!r}"
            )
        if not (_is_int(g.clearance) and 0 <= g.clearance <= side):
            raise ScenarioError(f"{src}: field 'generator.clearance': must be in 0..{side}, got {g.clearance!r}")
        if not _is_probability(g.maze_share):
            raise ScenarioError(f"{src}: field 'generator.maze_share': must be a share in [0, 1], got {g.maze_share!r}")
        if not _is_probability(g.rows_share) or g.maze_share + g.rows_share > 1:  # maze_share: checked above
            raise ScenarioError(
                f"{src}: field 'generator.rows_share': must be a share in [0, 1] with maze_share + rows_share <= 1,"
                f" got {g.rows_share!r} (maze_share {g.maze_share!r})"
            )
        if not (_is_int(g.maze_openings) and g.maze_openings >= 0):
            raise ScenarioError(
                f"{src}: field 'generator.maze_openings': must be an integer >= 0, got {g.maze_openings!r}"
            )
        _check_start_goal(s, src)
