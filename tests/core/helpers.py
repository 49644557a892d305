"""Hand-built worlds for the exact-rule tests: a tiny map drawn in ASCII becomes a core State.

Symbols: `.` free, `#` static obstacle, `R` robot, `G` goal, `0`-`9` dynamic obstacle of that
index. The top line is y = H - 1 (y points up), the first column is x = 0, as in scenario files.
"""

import numpy as np

from marl_nav import core

# A reward table whose values differ from the paper's defaults (and are exact in float32), so a
# test that sees them knows the values came from the table and not from literals in the code.
ODD_REWARDS = core.Rewards(goal=7.5, collision=-3.25, closer=0.375, farther=-0.625, unchanged=-0.0625)


def world(
    picture: str,
    speed: int = 1,
    max_steps: int = 200,
    lidar_range: int = 3,
    rewards=None,
    key: int = 0,
    actions: int = 4,
    collision: str = "swept",
):
    """(Params, State with B = 1) of the drawn map."""
    lines = [line.strip() for line in picture.strip().splitlines()]
    width, height = len(lines[0]), len(lines)
    assert all(len(line) == width for line in lines), "ragged test map"
    walls = np.zeros((width, height), dtype=bool)
    robot = goal = None
    obstacles = {}
    for row, line in enumerate(lines):
        y = height - 1 - row
        for x, ch in enumerate(line):
            if ch == "#":
                walls[x, y] = True
            elif ch == "R":
                robot = (x, y)
            elif ch == "G":
                goal = (x, y)
            elif ch.isdigit():
                obstacles[int(ch)] = (x, y)
            else:
                assert ch == ".", f"unknown test map symbol {ch!r}"
    assert robot is not None and goal is not None, "a test map needs R and G"
    assert sorted(obstacles) == list(range(len(obstacles))), "obstacles must be numbered 0..K-1"
    params = core.Params(
        width=width,
        height=height,
        n_obstacles=len(obstacles),
        speed=speed,
        max_steps=max_steps,
        lidar_range=lidar_range,
        rewards=rewards or core.Rewards(),
        actions=actions,
        collision=collision,
    )
    cells = [obstacles[i] for i in range(len(obstacles))]
    state = core.make_state(
        params, walls[None], [goal], [robot], np.array(cells, dtype=np.int64).reshape(1, -1, 2), [key]
    )
    return params, state


def submoves(params, *moves):
    """(1, K, k) sub-moves; one argument per obstacle: a SubMove, or a sequence of k of them."""
    rows = [[int(m)] * params.speed if np.ndim(m) == 0 else [int(v) for v in m] for m in moves]
    return np.array(rows, dtype=np.int64).reshape(1, params.n_obstacles, params.speed)


def stay(params):
    """(1, K, k) sub-moves that keep every obstacle in place."""
    return np.full((1, params.n_obstacles, params.speed), int(core.SubMove.STAY), dtype=np.int64)


def step1(params, state, action, moves=None):
    """One step of the single environment; returns the StepResult."""
    moves = stay(params) if moves is None else moves
    return core.step(params, state, np.array([int(action)]), moves)


def cells(state):
    """Obstacle cells of environment 0 as a list of (x, y) tuples."""
    return [tuple(int(v) for v in c) for c in state.obstacles[0]]


def robot(state):
    return tuple(int(v) for v in state.robot[0])
