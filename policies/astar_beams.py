"""The `astar-beams` planner: A* replanning that senses walkers only as the robot's beams resolve them.

The best a planner does with paper eq. 1's information: it knows the whole static map (as `astar`
does), but of the dynamic obstacles only what the robot's own observation tells. Each step it
decodes the observation (the entries are those of `marl_nav.core.observe`):
1. each of the 4 beams [front +y, back -y, right +x, left -x] reads L = min(d, R) / R, d the
   cells to the first occupied cell (static obstacle, walker or the border; a reading of 1 means
   nothing within R - 1: a first hit at exactly R reads 1 as well, the same as nothing). A reading
   d / R < 1 whose cell, d cells along the beam, is on the grid and not a static obstacle
   (which the planner knows) is a walker there. A walker behind the first hit, off the beams or
   at exactly R is not sensed.
2. with diagonal sensing (`diagonals = true`, entries 8..11), a walker on each of the 4 diagonal
   cells marked 1.0 there (`marl_nav.core.DIAGONALS`) is sensed too.
Then it plans as `astar` does with those walkers: their cells and every cell they can reach during
the coming step are blocked, A* on the static map, the fallback when no path exists
(`marl_nav.policies.astar`).

Because it reads the observation, it senses what a learned policy of the same observation senses,
sensor noise included. It uses from the core state: the static map, the goal and its own cell.
"""

from __future__ import annotations

import numpy as np

from marl_nav.core import BEAMS, DIAGONALS, ROBOT_OBS_DIM
from marl_nav.policies.astar import AStarPlanner

_BEAMS_AT = 4  # index of L_front in the robot's observation (paper eq. 1)


def beam_walkers(observation: np.ndarray, walls: np.ndarray, robot, lidar_range: int, diagonals: bool) -> np.ndarray:
    """(M, 2) walker cells that the robot's observation resolves (module docstring, rules 1 and 2).

    observation: the robot's observation (8,), or (12,) with diagonal sensing; walls: (W, H) the
    static map; robot: its cell; lidar_range: R.
    """
    obs = np.asarray(observation, dtype=np.float64).reshape(-1)
    need = ROBOT_OBS_DIM + (len(DIAGONALS) if diagonals else 0)
    if obs.size < need:
        raise ValueError(f"astar-beams: the robot's observation has {obs.size} values; eq. 1's beams need {need}")
    w, h = walls.shape
    x, y = int(robot[0]), int(robot[1])
    seen = []
    for beam, (dx, dy) in enumerate(BEAMS.tolist()):
        d = int(round(obs[_BEAMS_AT + beam] * lidar_range))
        if d < lidar_range:  # a hit at d < R (a reading of 1 is nothing, or a hit at exactly R)
            cx, cy = x + d * dx, y + d * dy
            if 0 <= cx < w and 0 <= cy < h and not walls[cx, cy]:
                seen.append((cx, cy))
    if diagonals:
        for j, (dx, dy) in enumerate(DIAGONALS):
            if obs[ROBOT_OBS_DIM + j] > 0.5:
                seen.append((x + dx, y + dy))
    return np.array(seen, dtype=np.int64).reshape(-1, 2)


class AStarBeamsPlanner(AStarPlanner):
    """A* on the static map, replanned each step around the walkers the robot's beams resolve."""

    name = "astar-beams"

    def __init__(self):
        super().__init__()  # no sensing radius or full knowledge: the beams are the sensor

    def reset(self, scenario, state, seed: int) -> None:
        super().reset(scenario, state, seed)
        self.lidar_range = scenario.lidar_range
        self.diagonals = bool(scenario.diagonals)

    def sense(self, observation, state) -> np.ndarray:
        if observation is None:
            raise ValueError("astar-beams: act needs the robot's observation (it senses walkers through the beams)")
        return beam_walkers(observation, self.walls, state.robot[0], self.lidar_range, self.diagonals)
