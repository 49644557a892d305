"""The Dynamic Window Approach (Fox, Burgard and Thrun, 1997) fitted to the grid.

Each step the planner:
1. forms the dynamic window: the scenario's actions (the 4 unit moves; with `actions` 5 and 9
   wait, with 8 and 9 the diagonals) minus the static collisions of the core's move rule (off the
   grid, into a wall, a diagonal past a wall);
2. senses the dynamic obstacles within its sensing radius (default the LiDAR range R) and gives
   each a constant velocity: its displacement since the previous step, matched to the nearest
   cell sensed then (Manhattan distance at most k; an obstacle without a match gets velocity 0);
3. forward-simulates every move in the window over `horizon` steps by repeating it (the robot
   stops at a wall or on the goal) against the obstacles predicted at constant velocity (they stop
   at walls, the border and the goal; during a step an obstacle may pass any cell of a shortest
   grid path between its predicted cells, the bounding box of the two);
4. drops the moves predicted to collide during the first step (the grid's braking distance is one
   step: the robot may pick any move again next step) and maximizes
   G = alpha * heading + beta * clearance + gamma * velocity, each term in [0, 1]:
   heading = progress toward the goal over the horizon, (d(p_0) - d(p_H) + vH) / 2vH, with d the
   Euclidean distance (or the static-map path length in moves with `heading="geodesic"`) and v
   the most d can change in one step (1; sqrt 2 for the Euclidean distance with diagonal moves);
   clearance = min(cap, Manhattan distance to the nearest predicted obstacle cell along the
   simulated trajectory) / cap (1 when nothing is sensed);
   velocity = the Euclidean length actually travelled over the horizon / (v_max H), v_max the
   longest move (1, or sqrt 2 with diagonals): a stall at a wall, or waiting, lowers it.
   Ties go to the lower action index.
5. If every move in the window is predicted to collide, it takes the move whose new cell lies
   farthest (Manhattan) from the nearest sensed obstacle's current cell, ties by G.

docs/baselines.md maps these pieces to the continuous DWA and explains the defaults.
It uses from the core state: the static map, the goal, its own cell and the sensed obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from marl_nav import core
from marl_nav.policies.astar import sensed_obstacles, sensing_radius
from marl_nav.policies.planner import Planner
from marl_nav.policies.reach import RobotMoves

HEADINGS = ("euclidean", "geodesic")


@dataclass(frozen=True)
class DWAConfig:
    """Weights, horizon and sensing of the grid DWA (defaults: docs/baselines.md)."""

    alpha: float = 0.8  # weight of heading (progress to the goal)
    beta: float = 0.1  # weight of clearance to the nearest predicted obstacle
    gamma: float = 0.1  # weight of velocity (cells travelled / horizon)
    horizon: int = 3  # robot steps each move is repeated for (the LiDAR range: prediction past it is blind)
    clearance_cap: float = 3.0  # cells; a clearance this large or larger scores 1
    heading: str = "euclidean"  # distance the heading term measures progress in: euclidean | geodesic
    sensing_radius: float | None = None  # cells (Euclidean); None: the scenario's LiDAR range R
    full_knowledge: bool = False  # sense every dynamic obstacle wherever it is

    def __post_init__(self):
        for name in ("alpha", "beta", "gamma"):
            if getattr(self, name) < 0:
                raise ValueError(f"DWAConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if int(self.horizon) != self.horizon or self.horizon < 1:
            raise ValueError(f"DWAConfig.horizon must be an integer >= 1, got {self.horizon!r}")
        if self.clearance_cap <= 0:
            raise ValueError(f"DWAConfig.clearance_cap must be > 0, got {self.clearance_cap!r}")
        if self.heading not in HEADINGS:
            raise ValueError(f"DWAConfig.heading must be one of {', '.join(HEADINGS)}, got {self.heading!r}")


@dataclass
class Evaluation:
    """One move of the dynamic window, forward-simulated."""

    action: int
    collides: bool  # predicted collision during the first step (inadmissible)
    heading: float
    clearance: float
    velocity: float
    score: float  # G


class DWAPlanner(Planner):
    """Grid DWA: score the admissible moves by heading, clearance and velocity over a short horizon."""

    name = "dwa"

    def __init__(self, config: DWAConfig | None = None, **kwargs):
        if config is not None and kwargs:
            raise ValueError("give either a DWAConfig or keyword settings, not both")
        if config is None:
            unknown = set(kwargs) - {f.name for f in fields(DWAConfig)}
            if unknown:
                allowed = ", ".join(f.name for f in fields(DWAConfig))
                raise ValueError(f"dwa: unknown setting(s) {', '.join(sorted(unknown))}; allowed: {allowed}")
            config = DWAConfig(**kwargs)
        self.config = config
        self.last_evaluations: list[Evaluation] = []  # the last step's scores (for inspection and tests)

    def reset(self, scenario, state, seed: int) -> None:
        self.radius = sensing_radius(scenario, self.config.sensing_radius, self.config.full_knowledge)
        self.speed = int(state.speed[0]) or scenario.speed  # this episode's k (a speed range draws it)
        self.walls = state.walls[0].copy()
        self.goal = (int(state.goal[0, 0]), int(state.goal[0, 1]))
        self.moves = RobotMoves.on(self.walls, scenario.actions)
        # the longest move (1 cell, sqrt 2 with diagonals): velocity and heading are fractions of it
        self.top_speed = float(np.sqrt(2.0)) if self.moves.diagonal else 1.0
        if self.config.heading == "geodesic":
            dist = self.moves.distances(self.goal).astype(float)
            self.distance = np.where(dist < 0, np.inf, dist)
            self.top_progress = 1.0  # a move changes the path length by at most one move
        else:
            xs, ys = np.indices(self.walls.shape)
            self.distance = np.hypot(xs - self.goal[0], ys - self.goal[1])
            self.top_progress = self.top_speed
        self.previous = np.empty((0, 2), dtype=np.int64)  # obstacle cells sensed at the last step

    def velocities(self, sensed: np.ndarray) -> np.ndarray:
        """(M, 2) per-step displacement of each sensed obstacle since the previous step (0 if unmatched)."""
        v = np.zeros_like(sensed)
        if len(self.previous) and len(sensed):
            gaps = np.abs(sensed[:, None, :] - self.previous[None, :, :]).sum(-1)  # (M, M') Manhattan
            nearest = gaps.argmin(1)
            matched = gaps[np.arange(len(sensed)), nearest] <= self.speed
            v[matched] = sensed[matched] - self.previous[nearest[matched]]
        return v

    def predict(self, sensed: np.ndarray, velocity: np.ndarray) -> list[np.ndarray]:
        """Per horizon step i = 1..H, the (N_i, 2) cells the obstacles may pass during that step."""
        w, h = self.walls.shape
        cells = [(int(x), int(y)) for x, y in sensed]
        moves = [(int(dx), int(dy)) for dx, dy in velocity]
        swept = []
        for _ in range(self.config.horizon):
            step_cells, targets = [], []
            for (x, y), (dx, dy) in zip(cells, moves, strict=True):
                tx, ty = x + dx, y + dy
                if not (0 <= tx < w and 0 <= ty < h) or self.walls[tx, ty] or (tx, ty) == self.goal:
                    tx, ty = x, y  # stops at walls, the border and the goal
                targets.append((tx, ty))
                step_cells.extend(
                    (cx, cy) for cx in range(min(x, tx), max(x, tx) + 1) for cy in range(min(y, ty), max(y, ty) + 1)
                )
            swept.append(np.array(step_cells, dtype=np.int64).reshape(-1, 2))
            cells = targets
        return swept

    def evaluate(self, robot, action: int, swept: list[np.ndarray]) -> Evaluation:
        """Forward-simulate repeating `action` over the horizon and score it."""
        cfg, moves = self.config, self.moves
        x, y = int(robot[0]), int(robot[1])
        start_distance = self.distance[x, y]
        travelled, clearance, collides = 0.0, float("inf"), False
        stopped = at_goal = False
        for i in range(cfg.horizon):
            if at_goal:
                travelled += self.top_speed  # the goal ends the episode: no stall, nothing left to hit
                continue
            target = -1 if stopped else int(moves.table[action, moves.flat((x, y))])
            if target >= 0:
                nx, ny = target // moves.height, target % moves.height
                travelled += float(np.hypot(nx - x, ny - y))  # 0 for wait
                x, y = nx, ny
            else:
                stopped = True  # a wall, the border or a corner ahead: it stays put from here
            if (x, y) == self.goal:
                at_goal = True
                continue
            if len(swept[i]):
                gap = float(np.abs(swept[i] - (x, y)).sum(1).min())
                clearance = min(clearance, gap)
                if i == 0 and gap == 0:
                    collides = True
        progress = start_distance - self.distance[x, y]
        reach = cfg.horizon * self.top_progress
        heading = (progress + reach) / (2 * reach) if np.isfinite(progress) else 0.0
        clearance_score = min(clearance, cfg.clearance_cap) / cfg.clearance_cap
        velocity = travelled / (cfg.horizon * self.top_speed)
        score = cfg.alpha * heading + cfg.beta * clearance_score + cfg.gamma * velocity
        return Evaluation(action, collides, float(heading), float(clearance_score), float(velocity), float(score))

    def act(self, observation, state) -> int:
        robot = state.robot[0]
        sensed = sensed_obstacles(state, self.radius)
        swept = self.predict(sensed, self.velocities(sensed))
        self.previous = sensed.copy()
        moves = self.moves.legal(robot)
        if not moves:
            self.last_evaluations = []
            return int(core.Action.RIGHT)  # walled in on all sides: every move collides
        self.last_evaluations = [self.evaluate(robot, a, swept) for a, _ in moves]
        admissible = [e for e in self.last_evaluations if not e.collides]
        if admissible:
            return max(admissible, key=lambda e: (e.score, -e.action)).action
        # every move is predicted to collide: keep as far as possible from where the obstacles are now
        cells = dict(moves)

        def distance_now(e: Evaluation) -> int:
            return int(np.abs(sensed - cells[e.action]).sum(1).min())

        return max(self.last_evaluations, key=lambda e: (distance_now(e), e.score, -e.action)).action
